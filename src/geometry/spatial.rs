//! A k-d tree over points for nearest-neighbour and radius queries.

use nalgebra::Point3;

/// Buckets this small are scanned rather than split.
const LEAF: usize = 8;

/// A static k-d tree. Queries are exact; ties go to the smaller index, so
/// results do not depend on how the tree was built.
#[derive(Debug, Clone)]
pub struct PointIndex {
    points: Vec<Point3<f64>>,
    /// The same points as plain arrays: queries on them stay fast in
    /// unoptimised builds, where nalgebra's generic arithmetic is slow.
    xyz: Vec<[f64; 3]>,
    /// Point indices, permuted so that every subtree is a contiguous range
    /// whose median splits it.
    order: Vec<usize>,
    /// Split axis of the node whose median sits at this position of `order`.
    axis: Vec<u8>,
}

impl PointIndex {
    pub fn new(points: Vec<Point3<f64>>) -> PointIndex {
        let mut order: Vec<usize> = (0..points.len()).collect();
        let mut axis = vec![0u8; points.len()];
        let xyz: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        build(&xyz, &mut order, &mut axis, 0);
        PointIndex {
            points,
            xyz,
            order,
            axis,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn points(&self) -> &[Point3<f64>] {
        &self.points
    }

    /// The closest point to `p` and its distance; `None` when empty.
    pub fn nearest(&self, p: &Point3<f64>) -> Option<(usize, f64)> {
        let mut best = (usize::MAX, f64::INFINITY);
        self.nearest_in(0, self.order.len(), &[p.x, p.y, p.z], &mut best);
        (best.0 != usize::MAX).then(|| (best.0, best.1.sqrt()))
    }

    /// Indices of every point within distance `r` of `p` (inclusive),
    /// ascending.
    pub fn within(&self, p: &Point3<f64>, r: f64) -> Vec<usize> {
        let mut out = Vec::new();
        if r >= 0.0 {
            self.within_in(0, self.order.len(), &[p.x, p.y, p.z], r, r * r, &mut out);
        }
        out.sort_unstable();
        out
    }

    fn nearest_in(&self, lo: usize, hi: usize, p: &[f64; 3], best: &mut (usize, f64)) {
        if hi - lo <= LEAF {
            for &i in &self.order[lo..hi] {
                consider(best, i, dist2(&self.xyz[i], p));
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let i = self.order[mid];
        let a = self.axis[mid] as usize;
        consider(best, i, dist2(&self.xyz[i], p));
        let diff = p[a] - self.xyz[i][a];
        let (near, far) = if diff < 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.nearest_in(near.0, near.1, p, best);
        // `<=` so that an equally close point with a smaller index is found.
        if diff * diff <= best.1 {
            self.nearest_in(far.0, far.1, p, best);
        }
    }

    fn within_in(&self, lo: usize, hi: usize, p: &[f64; 3], r: f64, r2: f64, out: &mut Vec<usize>) {
        if hi - lo <= LEAF {
            out.extend(
                self.order[lo..hi]
                    .iter()
                    .copied()
                    .filter(|&i| dist2(&self.xyz[i], p) <= r2),
            );
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let i = self.order[mid];
        let a = self.axis[mid] as usize;
        if dist2(&self.xyz[i], p) <= r2 {
            out.push(i);
        }
        let diff = p[a] - self.xyz[i][a];
        if diff <= r {
            self.within_in(lo, mid, p, r, r2, out);
        }
        if diff >= -r {
            self.within_in(mid + 1, hi, p, r, r2, out);
        }
    }
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let (x, y, z) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    x * x + y * y + z * z
}

fn consider(best: &mut (usize, f64), i: usize, d2: f64) {
    if d2 < best.1 || (d2 == best.1 && i < best.0) {
        *best = (i, d2);
    }
}

fn build(points: &[[f64; 3]], order: &mut [usize], axis: &mut [u8], offset: usize) {
    let n = order.len();
    if n <= LEAF {
        return;
    }
    // Split the widest side, at the median.
    let mut lo = points[order[0]];
    let mut hi = lo;
    for &i in order.iter() {
        for k in 0..3 {
            lo[k] = lo[k].min(points[i][k]);
            hi[k] = hi[k].max(points[i][k]);
        }
    }
    let spread = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let a = if spread[0] >= spread[1] && spread[0] >= spread[2] {
        0
    } else if spread[1] >= spread[2] {
        1
    } else {
        2
    };
    let mid = n / 2;
    order.select_nth_unstable_by(mid, |&x, &y| {
        points[x][a].total_cmp(&points[y][a]).then(x.cmp(&y))
    });
    axis[offset + mid] = a as u8;
    let (left, rest) = order.split_at_mut(mid);
    build(points, left, axis, offset);
    build(points, &mut rest[1..], axis, offset + mid + 1);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::sampling::SplitMix64;

    fn random_points(n: usize, seed: u64) -> Vec<Point3<f64>> {
        let mut r = SplitMix64::new(seed);
        (0..n)
            .map(|_| Point3::new(r.next_f64(), r.next_f64(), r.next_f64() * 0.1))
            .collect()
    }

    #[test]
    fn matches_brute_force() {
        let pts = random_points(1000, 1);
        let index = PointIndex::new(pts.clone());
        for q in random_points(200, 2) {
            let (i, d) = index.nearest(&q).unwrap();
            let (bi, bd) = pts
                .iter()
                .enumerate()
                .map(|(k, p)| (k, (p - q).norm()))
                .fold(
                    (usize::MAX, f64::INFINITY),
                    |b, c| if c.1 < b.1 { c } else { b },
                );
            assert_eq!(i, bi);
            assert!((d - bd).abs() < 1e-15);
            let got = index.within(&q, 0.15);
            let want: Vec<usize> = (0..pts.len())
                .filter(|&k| (pts[k] - q).norm() <= 0.15)
                .collect();
            assert_eq!(got, want);
        }
    }

    #[test]
    fn ties_go_to_the_smallest_index() {
        let pts = vec![Point3::new(1.0, 0.0, 0.0); 30];
        let index = PointIndex::new(pts);
        assert_eq!(index.nearest(&Point3::origin()), Some((0, 1.0)));
        assert_eq!(index.within(&Point3::origin(), 1.0).len(), 30);
        assert!(index.within(&Point3::origin(), 0.999).is_empty());
    }

    #[test]
    fn empty_and_odd_inputs() {
        let index = PointIndex::new(Vec::new());
        assert!(index.is_empty());
        assert_eq!(index.nearest(&Point3::origin()), None);
        assert!(index.within(&Point3::origin(), 1.0).is_empty());
        let index = PointIndex::new(random_points(20, 3));
        assert!(index.within(&Point3::origin(), -1.0).is_empty());
        let _ = index.nearest(&Point3::new(f64::NAN, 0.0, 0.0));
    }
}
