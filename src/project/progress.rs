//! How long work tells its caller how far it got: the command line draws a
//! bar, tests and libraries pass [`Silent`].

/// Receives the progress of one piece of long work.
pub trait Progress {
    /// The work starts; `what` says what it is.
    fn begin(&mut self, _what: &str) {}
    /// `done` of `total` units are finished.
    fn advance(&mut self, done: usize, total: usize);
    /// The work is over, finished or failed.
    fn end(&mut self) {}
}

/// Progress nobody watches.
pub struct Silent;

impl Progress for Silent {
    fn advance(&mut self, _done: usize, _total: usize) {}
}
