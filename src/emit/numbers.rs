//! Numbers as artifacts write them: rounded so that the last bits of float
//! arithmetic (which may differ between machines) never reach a file.

use nalgebra::Isometry3;

/// Rounds to 1e-9 (a nanometre for lengths) and turns `-0` into `0`.
pub fn round(x: f64) -> f64 {
    let r = (x * 1e9).round() / 1e9;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// A pose as the 4x4 row-major matrix of docs/formats.md#conventions.
pub fn pose_matrix(pose: &Isometry3<f64>) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = round(m[(r, c)]);
        }
    }
    out
}
