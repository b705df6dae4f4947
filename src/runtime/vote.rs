//! Temporal confirmation: a sliding-window majority vote over the classes
//! detected in the most recent frames.
//!
//! A class wins once it holds at least `min_agreement` of the *whole*
//! window (not just of the frames seen so far), so a fresh stream needs
//! that many frames before anything is confirmed.

use std::collections::VecDeque;

/// What the window says after a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VoteOutcome {
    /// This class holds the required share of the window.
    Winner(usize),
    /// The window is full and no frame in it had a confident detection.
    NoState,
    /// Neither: keep the current state.
    Undecided,
}

/// The sliding window and its per-class counts.
#[derive(Debug, Clone)]
pub struct SlidingVote {
    window: usize,
    needed: usize,
    frames: VecDeque<Option<usize>>,
    counts: Vec<usize>,
    empty: usize,
}

impl SlidingVote {
    /// A vote over `window` frames (at least 1) among `num_classes` classes,
    /// needing a share of `min_agreement` (clamped to (0, 1]).
    pub fn new(window: usize, min_agreement: f64, num_classes: usize) -> Self {
        let window = window.max(1);
        let share = if min_agreement.is_finite() {
            min_agreement.clamp(f64::MIN_POSITIVE, 1.0)
        } else {
            1.0
        };
        // The epsilon keeps 0.6 * 5 = 3.0000000000000004 from needing 4.
        let needed = ((share * window as f64) - 1e-9).ceil().max(1.0) as usize;
        SlidingVote {
            window,
            needed: needed.min(window),
            // The window fills one frame at a time; a huge one must not be
            // allocated up front.
            frames: VecDeque::with_capacity(window.min(1024)),
            counts: vec![0; num_classes],
            empty: 0,
        }
    }

    /// Frames in the window.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Votes a class needs to win.
    pub fn needed(&self) -> usize {
        self.needed
    }

    /// Forgets every frame, e.g. when a client restarts its stream.
    pub fn clear(&mut self) {
        self.frames.clear();
        self.counts.iter_mut().for_each(|c| *c = 0);
        self.empty = 0;
    }

    /// Adds one frame's detected class (or none) and returns the verdict.
    /// Classes outside the table count as no detection.
    pub fn push(&mut self, class: Option<usize>) -> VoteOutcome {
        let class = class.filter(|&c| c < self.counts.len());
        if self.frames.len() == self.window {
            match self.frames.pop_front().flatten() {
                Some(old) => self.counts[old] -= 1,
                None => self.empty -= 1,
            }
        }
        self.frames.push_back(class);
        match class {
            Some(c) => self.counts[c] += 1,
            None => self.empty += 1,
        }
        if self.frames.len() == self.window && self.empty == self.window {
            return VoteOutcome::NoState;
        }
        // Highest count wins; on a tie (possible only with agreement <= 0.5)
        // the class seen most recently does, which keeps the verdict stable.
        let mut best: Option<(usize, usize)> = None;
        for &c in self.frames.iter().rev().flatten() {
            let n = self.counts[c];
            if best.is_none_or(|(_, bn)| n > bn) {
                best = Some((c, n));
            }
        }
        match best {
            Some((c, n)) if n >= self.needed => VoteOutcome::Winner(c),
            _ => VoteOutcome::Undecided,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn needs_the_share_of_the_whole_window() {
        let mut v = SlidingVote::new(5, 0.6, 3);
        assert_eq!(v.needed(), 3);
        assert_eq!(v.push(Some(1)), VoteOutcome::Undecided);
        assert_eq!(v.push(Some(1)), VoteOutcome::Undecided);
        assert_eq!(v.push(Some(1)), VoteOutcome::Winner(1));
        assert_eq!(v.push(Some(2)), VoteOutcome::Winner(1));
        assert_eq!(v.push(Some(2)), VoteOutcome::Winner(1));
        // The oldest 1 leaves: 1,1,2,2,2.
        assert_eq!(v.push(Some(2)), VoteOutcome::Winner(2));
    }

    #[test]
    fn an_empty_full_window_means_no_state() {
        let mut v = SlidingVote::new(3, 0.6, 2);
        v.push(Some(0));
        assert_eq!(v.push(None), VoteOutcome::Undecided);
        assert_eq!(v.push(None), VoteOutcome::Undecided);
        assert_eq!(v.push(None), VoteOutcome::NoState);
        assert_eq!(v.push(Some(1)), VoteOutcome::Undecided);
    }

    #[test]
    fn out_of_range_classes_count_as_nothing() {
        let mut v = SlidingVote::new(1, 1.0, 2);
        assert_eq!(v.push(Some(7)), VoteOutcome::NoState);
        assert_eq!(v.push(Some(1)), VoteOutcome::Winner(1));
    }

    #[test]
    fn ties_go_to_the_most_recent_class() {
        let mut v = SlidingVote::new(4, 0.5, 2);
        v.push(Some(0));
        v.push(Some(0));
        v.push(Some(1));
        assert_eq!(v.push(Some(1)), VoteOutcome::Winner(1));
        v.clear();
        assert_eq!(v.push(Some(0)), VoteOutcome::Undecided);
    }
}
