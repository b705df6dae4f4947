//! The elements of `range(FROM, TO, STEP)`: checked where the arguments
//! are constants and again when a rule runs, so both share this.

/// Longest list `range` makes: a full turn in 1° steps.
pub const MAX_RANGE: usize = 360;

/// Below this share of a step, `TO` counts as reached: `range(45deg,
/// 360deg, 45deg)` ends at 315° although 360° / 45° comes out of float
/// arithmetic.
const STEP_SLACK: f64 = 1e-9;

/// Why a range has no list.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RangeError {
    /// The step is zero, negative or not a number.
    Step,
    /// More than [`MAX_RANGE`] elements: how many.
    TooLong(f64),
}

/// `from`, `from + step`, … while below `to` (so `to` itself is left out);
/// empty when `to <= from`. Each element is `from + k * step`, not a running
/// sum, so that no rounding accumulates.
pub fn range_values(from: f64, to: f64, step: f64) -> Result<Vec<f64>, RangeError> {
    if !(step > 0.0 && step.is_finite()) {
        return Err(RangeError::Step);
    }
    let count = ((to - from) / step - STEP_SLACK).ceil().max(0.0);
    if count.is_nan() || count > MAX_RANGE as f64 {
        return Err(RangeError::TooLong(count));
    }
    Ok((0..count as usize)
        .map(|k| from + k as f64 * step)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_inclusive_to_exclusive() {
        let d = |x: f64| x.to_radians();
        let turns = range_values(d(45.0), d(360.0), d(45.0)).unwrap();
        let degrees: Vec<f64> = turns.iter().map(|a| a.to_degrees().round()).collect();
        assert_eq!(degrees, [45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0]);
        assert_eq!(range_values(0.0, 1.0, 0.3).unwrap().len(), 4);
        assert!(range_values(2.0, 1.0, 1.0).unwrap().is_empty());
    }

    #[test]
    fn rejects_bad_steps_and_long_lists() {
        assert_eq!(range_values(0.0, 1.0, 0.0), Err(RangeError::Step));
        assert_eq!(range_values(0.0, 1.0, -1.0), Err(RangeError::Step));
        assert_eq!(range_values(0.0, 1.0, f64::NAN), Err(RangeError::Step));
        assert_eq!(range_values(0.0, 360.0, 1.0).unwrap().len(), 360);
        assert_eq!(
            range_values(0.0, 361.0, 1.0),
            Err(RangeError::TooLong(361.0))
        );
        assert!(matches!(
            range_values(0.0, f64::INFINITY, 1.0),
            Err(RangeError::TooLong(_))
        ));
    }
}
