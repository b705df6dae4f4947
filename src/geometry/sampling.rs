//! Seeded, machine-independent surface sampling.

use nalgebra::Point3;

use super::mesh::TriMesh;

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, fast, and the same numbers
/// on every platform, which the byte-identical outputs need.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> SplitMix64 {
        SplitMix64 { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `n` points on the surface of `mesh`, uniform by area: a triangle is
/// picked with probability proportional to its area, then a point in it
/// uniformly (square-root barycentric mapping). The same mesh, `n` and
/// `seed` give the same points on every machine. A mesh without area (or
/// with indices out of range) gives no points.
pub fn sample_surface(mesh: &TriMesh, n: usize, seed: u64) -> Vec<Point3<f64>> {
    let mut cumulative = Vec::with_capacity(mesh.triangles.len());
    let mut total = 0.0;
    for i in 0..mesh.triangles.len() {
        total += mesh.triangle_area(i);
        cumulative.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(seed);
    (0..n)
        .map(|_| {
            let target = rng.next_f64() * total;
            // First triangle whose running total passes the target; never a
            // zero-area one, since its total equals its predecessor's.
            let i = cumulative
                .partition_point(|&c| c <= target)
                .min(cumulative.len() - 1);
            let [a, b, c] = mesh.corners(i);
            let r1 = rng.next_f64().sqrt();
            let r2 = rng.next_f64();
            let (wa, wb, wc) = (1.0 - r1, r1 * (1.0 - r2), r1 * r2);
            Point3::from(a.coords * wa + b.coords * wb + c.coords * wc)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::box_mesh;

    #[test]
    fn splitmix_reference_values() {
        // First outputs for seed 0, as published with the algorithm.
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let x = SplitMix64::new(5).next_f64();
        assert!((0.0..1.0).contains(&x));
    }

    #[test]
    fn samples_lie_on_the_surface_in_proportion_to_area() {
        let m = box_mesh(1.0, 1.0, 0.01).unwrap();
        let pts = sample_surface(&m, 4000, 3);
        assert_eq!(pts.len(), 4000);
        let on_big_faces = pts
            .iter()
            .filter(|p| (p.z.abs() - 0.005).abs() < 1e-12)
            .count();
        for p in &pts {
            let on_face = (p.x.abs() - 0.5).abs() < 1e-12
                || (p.y.abs() - 0.5).abs() < 1e-12
                || (p.z.abs() - 0.005).abs() < 1e-12;
            assert!(on_face, "{p}");
        }
        // Big faces hold 2 / 2.04 of the area.
        let share = on_big_faces as f64 / 4000.0;
        assert!((share - 2.0 / 2.04).abs() < 0.02, "{share}");
    }

    #[test]
    fn deterministic_and_seed_dependent() {
        let m = box_mesh(1.0, 2.0, 3.0).unwrap();
        assert_eq!(sample_surface(&m, 50, 1), sample_surface(&m, 50, 1));
        assert_ne!(sample_surface(&m, 50, 1), sample_surface(&m, 50, 2));
    }

    #[test]
    fn zero_area_mesh_gives_nothing() {
        let m = TriMesh {
            vertices: vec![Point3::origin(); 3],
            triangles: vec![[0, 1, 2]],
        };
        assert!(sample_surface(&m, 10, 0).is_empty());
    }
}
