//! The two numpy routines whose exact semantics the YOLO convention depends
//! on, including their behaviour on repeated abscissae (a precision-recall
//! curve repeats a recall value after every false positive).

/// `numpy.interp(x, xp, fp)` with the default `left`/`right`, for a
/// non-decreasing `xp` of length >= 2: numpy finds the last `j` with
/// `xp[j] <= x`, returns `fp[j]` on an exact hit and interpolates towards
/// `j + 1` otherwise.
pub fn interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    let n = xp.len();
    if x > xp[n - 1] {
        return fp[n - 1];
    }
    if x < xp[0] {
        return fp[0];
    }
    let j = xp.partition_point(|&v| v <= x) - 1;
    if j == n - 1 || xp[j] == x {
        return fp[j];
    }
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    slope * (x - xp[j]) + fp[j]
}

/// `numpy.trapezoid(y, x)`: `sum(diff(x) * (y[1:] + y[:-1]) / 2)`.
pub fn trapezoid(y: &[f64], x: &[f64]) -> f64 {
    x.windows(2)
        .zip(y.windows(2))
        .map(|(xs, ys)| (xs[1] - xs[0]) * (ys[1] + ys[0]) / 2.0)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interp_on_repeated_abscissae_takes_the_last_equal_point() {
        let xp = [0.0, 0.5, 0.5, 0.5, 1.0];
        let fp = [1.0, 0.9, 0.7, 0.6, 0.0];
        assert_eq!(interp(0.5, &xp, &fp), 0.6);
        assert_eq!(interp(0.25, &xp, &fp), 0.95);
        assert!((interp(0.75, &xp, &fp) - 0.3).abs() < 1e-15);
        assert_eq!(interp(1.0, &xp, &fp), 0.0);
        assert_eq!(interp(0.0, &[0.0, 0.0, 1.0], &[1.0, 0.5, 0.0]), 0.5);
    }

    #[test]
    fn trapezoid_of_a_line() {
        let x = [0.0, 0.5, 1.0];
        let y = [1.0, 0.5, 0.0];
        assert_eq!(trapezoid(&y, &x), 0.5);
    }
}
