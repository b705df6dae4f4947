//! What the figures share: the font, the [`Figure`] trait both backends
//! draw, and CSV quoting.

use plotters::coord::Shift;
use plotters::prelude::*;

/// Above this many states the axes carry no tick labels (the ids would
/// overlap); confusion.csv names every row and column.
pub const MAX_TICK_LABELS: usize = 40;

/// The family the bundled DejaVu Sans Mono is registered as: an SVG viewer
/// then draws the text in a monospace font too, close to the layout.
pub(super) const FONT: &str = "monospace";

/// A figure drawn the same way on either backend.
pub(super) trait Figure {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>;
}

/// The font at `size` px.
pub(super) fn font(size: f64) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// A CSV field, quoted when it holds a comma, quote or line break.
pub(super) fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
