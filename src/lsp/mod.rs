//! `asmc lsp`: a Language Server for `.asm` and `.rules` files over stdio.
//! It checks with the same loader, parser and resolver as `asmc check`
//! (editors' unsaved text read in place of the files), so an editor shows
//! exactly the diagnostics `asmc check` prints, and adds what an editor
//! needs on top: hovers, navigation, completion, an outline, semantic
//! tokens, formatting and quick fixes.

mod actions;
mod analysis;
mod complete;
mod diagnostics;
mod hover;
pub mod index;
mod navigate;
mod outline;
mod position;
mod server;
mod uri;

pub use analysis::Analysis;
pub use server::{run_stdio, serve, Error, DEBOUNCE};
