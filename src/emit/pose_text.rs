//! Poses as JSON text, written directly: the largest artifacts are mostly
//! poses (at 800 parts, 150 million numbers), and formatting each number
//! through serde took most of a build.

use super::numbers::pose_matrix;
use nalgebra::Isometry3;

/// The pose as the 4x4 row-major matrix of docs/formats.md#conventions, each entry rounded to
/// 1e-9 as [`super::round`] does and written as the decimal of that many
/// billionths (`0.0125`, `-3`, `0.000000001`), which parses back to exactly
/// the rounded value.
pub fn write_pose(out: &mut Vec<u8>, pose: &Isometry3<f64>) {
    let m = pose_matrix(pose);
    out.push(b'[');
    for (r, row) in m.iter().enumerate() {
        out.extend_from_slice(if r == 0 { b"[" } else { b",[" });
        for (c, &v) in row.iter().enumerate() {
            if c > 0 {
                out.push(b',');
            }
            write_billionths(out, v);
        }
        out.push(b']');
    }
    out.push(b']');
}

/// `v`, already rounded to 1e-9, as a decimal with at most nine places.
fn write_billionths(out: &mut Vec<u8>, v: f64) {
    const BILLION: u64 = 1_000_000_000;
    // Poses are mostly 0 and 1, and past 2^53 billionths (9,007 km) the
    // rounding is no longer to 1e-9: both take the general path.
    if v == 0.0 {
        out.push(b'0');
        return;
    }
    if v == 1.0 {
        out.push(b'1');
        return;
    }
    let scaled = (v * 1e9).round();
    if scaled.is_nan() || scaled.abs() >= 9.0e15 {
        super::json_layout::compact(out, &v);
        return;
    }
    if scaled < 0.0 {
        out.push(b'-');
    }
    let n = scaled.abs() as u64;
    write_u64(out, n / BILLION);
    let mut frac = n % BILLION;
    if frac == 0 {
        return;
    }
    let mut places = 9;
    while frac.is_multiple_of(10) {
        frac /= 10;
        places -= 1;
    }
    out.push(b'.');
    let mut digits = [b'0'; 9];
    for d in digits[..places].iter_mut().rev() {
        *d = b'0' + (frac % 10) as u8;
        frac /= 10;
    }
    out.extend_from_slice(&digits[..places]);
}

fn write_u64(out: &mut Vec<u8>, mut n: u64) {
    let mut digits = [0u8; 20];
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    out.extend_from_slice(&digits[i..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::emit::round;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn text(v: f64) -> String {
        let mut out = Vec::new();
        write_billionths(&mut out, round(v));
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn numbers_are_short_decimals_of_the_rounded_value() {
        for (v, s) in [
            (0.0, "0"),
            (-0.0, "0"),
            (1.0, "1"),
            (-1.0, "-1"),
            (0.0125, "0.0125"),
            (-12.5, "-12.5"),
            (1e-9, "0.000000001"),
            (-4e-10, "0"),
            (1234.000000001, "1234.000000001"),
            (0.1 + 0.2, "0.3"),
        ] {
            assert_eq!(text(v), s, "{v}");
        }
        assert_eq!(text(1e10), "10000000000");
        assert_eq!(text(2e7 + 0.5), "20000000.5");
    }

    #[test]
    fn every_entry_parses_back_to_the_rounded_value() {
        let mut x = 0.123_456_789_123_f64;
        for _ in 0..10_000 {
            x = (x * 7919.0 + 0.271_7).fract() * 200.0 - 100.0;
            let parsed: f64 = text(x).parse().unwrap();
            assert_eq!(parsed, round(x), "{x}");
        }
        let huge = 1e7 * 1.000_000_000_1;
        assert_eq!(text(huge).parse::<f64>().unwrap(), round(huge));
    }

    #[test]
    fn a_pose_is_the_rounded_matrix() {
        let pose = Isometry3::from_parts(
            Translation3::new(0.1, -0.25, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let mut out = Vec::new();
        write_pose(&mut out, &pose);
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text, "[[0,-1,0,0.1],[1,0,0,-0.25],[0,0,1,3],[0,0,0,1]]");
        let parsed: [[f64; 4]; 4] = serde_json::from_str(&text).unwrap();
        assert_eq!(parsed, pose_matrix(&pose));
    }
}
