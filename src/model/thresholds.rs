//! The thresholds of the geometry lints an assembly may set (`check { …
//! }`), with the defaults that apply without a setting. All lengths in
//! metres, shares as fractions.

use crate::geometry::collision::DEFAULT_TOLERANCE;

/// Parts larger than this (10 m) or smaller than this (1 mm) across are
/// taken for a `units` mistake.
pub const DEFAULT_LARGEST_PLAUSIBLE: f64 = 10.0;
pub const DEFAULT_SMALLEST_PLAUSIBLE: f64 = 0.001;

/// A mount farther than this from its part's surface is off it: 0.5 mm,
/// or 1% of the part's bounding-box diagonal for parts over 5 cm, so that
/// a triangulated curve or a chamfer does not count.
pub const DEFAULT_SURFACE_TOLERANCE: f64 = 0.0005;
pub const DEFAULT_SURFACE_SHARE: f64 = 0.01;

/// docs/language.md#check-settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LintThresholds {
    /// `asm::mount-off-surface`: the larger of `surface` and
    /// `surface_share` of the part's bounding-box diagonal.
    pub surface: f64,
    pub surface_share: f64,
    /// `asm::implausible-size`: the plausible extents of a part.
    pub smallest: f64,
    pub largest: f64,
    /// `asm::parts-interpenetrate`: the depth two assembled parts may
    /// share.
    pub interpenetration: f64,
}

impl Default for LintThresholds {
    fn default() -> Self {
        LintThresholds {
            surface: DEFAULT_SURFACE_TOLERANCE,
            surface_share: DEFAULT_SURFACE_SHARE,
            smallest: DEFAULT_SMALLEST_PLAUSIBLE,
            largest: DEFAULT_LARGEST_PLAUSIBLE,
            interpenetration: DEFAULT_TOLERANCE,
        }
    }
}
