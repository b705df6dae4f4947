//! Part similarity as the method defines it (paper §3.2): bounding-box
//! sizes compared, then the surfaces registered and their distance measured.
//!
//! * [`size_difference`]: `|la - lb| / max(la, lb)` for the longest
//!   bounding-box sides `la`, `lb` of the two parts (in their own frames).
//! * [`surface_distance`]: both parts are sampled ([`DEFAULT_SAMPLES`]
//!   area-weighted points each) and centred on their area-weighted surface
//!   centroids; the principal axes of their surfaces (exact area-weighted
//!   second moments, symmetric eigen-decomposition) give 24 candidate
//!   rotations (every proper signed permutation of the axes, which covers
//!   the sign and order ambiguities of PCA); the candidates with the lowest
//!   mean nearest-sample distance are refined by symmetric point-to-point
//!   ICP (nearest samples from a k-d tree, both directions, a fixed
//!   iteration cap and a convergence tolerance). For the best registration
//!   the result is the mean of the two one-way mean distances from each
//!   part's samples to the other's surface (exact closest points on the
//!   mesh, so sampling noise does not bias it), divided by the bounding-box
//!   diagonal of the larger part. 0 means the same shape.
//!
//! Both are symmetric bit for bit: a pair is always computed in the order
//! of its content hashes. Cost per pair is a fixed number of k-d tree
//! queries over fixed-size samples: linear in mesh size only for the
//! one-off preparation of each mesh, which [`SimilarityCache`] keeps.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Point3, Rotation3, SymmetricEigen, Vector3};

use super::error::MeshError;
use super::mesh::{Aabb, TriMesh};
use super::spatial::PointIndex;
use super::surface::{SurfaceModel, DEFAULT_SAMPLES, DEFAULT_SEED};

/// Tuning of the registration. The defaults are what the project uses;
/// changing them changes similarity values (and so generated graphs).
#[derive(Debug, Clone, PartialEq)]
pub struct SimilarityParams {
    pub samples: usize,
    pub seed: u64,
    /// Samples used to rank the 24 candidates and for their coarse ICP
    /// (a prefix of the samples, itself a uniform sample).
    pub coarse_samples: usize,
    /// Candidate alignments refined by coarse ICP; the best of them is then
    /// refined with every sample.
    pub refined: usize,
    pub icp_max_iterations: usize,
    /// ICP stops when the mean correspondence distance improves by less
    /// than this fraction of the larger part's diagonal.
    pub icp_tolerance: f64,
}

impl Default for SimilarityParams {
    fn default() -> Self {
        SimilarityParams {
            samples: DEFAULT_SAMPLES,
            seed: DEFAULT_SEED,
            coarse_samples: 256,
            refined: 4,
            icp_max_iterations: 30,
            icp_tolerance: 1e-5,
        }
    }
}

/// Relative difference of the longest bounding-box sides, in [0, 1].
pub fn size_difference(a: &TriMesh, b: &TriMesh) -> f64 {
    extent_difference(&a.bounds(), &b.bounds())
}

fn extent_difference(a: &Aabb, b: &Aabb) -> f64 {
    let (la, lb) = (a.extent(), b.extent());
    let larger = la.max(lb);
    if larger > 0.0 {
        (la - lb).abs() / larger
    } else {
        0.0
    }
}

/// The registered surface distance of two parts (see the module docs).
pub fn surface_distance(a: &TriMesh, b: &TriMesh) -> Result<f64, MeshError> {
    let params = SimilarityParams::default();
    let pa = Prepared::new(a, &params)?;
    let pb = Prepared::new(b, &params)?;
    Ok(distance_prepared(&pa, &pb, &params))
}

/// What registration needs of one part, computed once per mesh.
struct Prepared {
    model: SurfaceModel,
    centroid: Point3<f64>,
    /// Samples minus the centroid.
    centred: Vec<Point3<f64>>,
    index: PointIndex,
    /// The first `coarse_samples` of `centred`, indexed.
    coarse: PointIndex,
    /// Principal axes as columns, largest variance first.
    axes: Matrix3<f64>,
    diagonal: f64,
}

impl Prepared {
    fn new(mesh: &TriMesh, params: &SimilarityParams) -> Result<Prepared, MeshError> {
        let model = SurfaceModel::with_samples(mesh, params.samples, params.seed)?;
        let centroid = mesh.surface_centroid().ok_or_else(|| MeshError::ZeroArea {
            name: "mesh".into(),
        })?;
        let centred: Vec<Point3<f64>> = model
            .samples()
            .iter()
            .map(|p| Point3::from(p - centroid))
            .collect();
        let coarse = centred[..params.coarse_samples.clamp(1, centred.len())].to_vec();
        Ok(Prepared {
            axes: principal_axes(mesh, &centroid),
            index: PointIndex::new(centred.clone()),
            coarse: PointIndex::new(coarse),
            centred,
            diagonal: mesh.bounds().diagonal(),
            centroid,
            model,
        })
    }
}

/// Eigenvectors of the area-weighted second moment of the surface about
/// `centroid`, sorted by decreasing eigenvalue.
fn principal_axes(mesh: &TriMesh, centroid: &Point3<f64>) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for i in 0..mesh.triangles.len() {
        let area = mesh.triangle_area(i);
        if area <= 0.0 {
            continue;
        }
        let v = mesh.corners(i).map(|p| p - centroid);
        let s = v[0] + v[1] + v[2];
        // ∫ x xᵀ dA over a triangle = A/12 (Σ vᵢvᵢᵀ + s sᵀ).
        m += (v[0] * v[0].transpose()
            + v[1] * v[1].transpose()
            + v[2] * v[2].transpose()
            + s * s.transpose())
            * (area / 12.0);
    }
    let eig = SymmetricEigen::new(m);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| {
        eig.eigenvalues[j]
            .total_cmp(&eig.eigenvalues[i])
            .then(i.cmp(&j))
    });
    Matrix3::from_columns(&order.map(|k| eig.eigenvectors.column(k).into_owned()))
}

/// The 48 signed permutation matrices. Half of them, combined with the two
/// parts' eigenvector bases (whose handedness is arbitrary), give the 24
/// proper rotations that are the candidates.
fn signed_permutations() -> Vec<Matrix3<f64>> {
    let perms = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    let mut out = Vec::with_capacity(48);
    for p in perms {
        for signs in 0..8u32 {
            let mut m = Matrix3::zeros();
            for (row, &col) in p.iter().enumerate() {
                m[(row, col)] = if signs & (1 << row) != 0 { -1.0 } else { 1.0 };
            }
            out.push(m);
        }
    }
    out
}

/// A rigid motion of b's centred samples into a's centred frame.
#[derive(Clone, Copy)]
struct Motion {
    r: Matrix3<f64>,
    t: Vector3<f64>,
}

impl Motion {
    fn apply(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.r * p.coords + self.t)
    }
}

fn mean_nearest(points: &[Point3<f64>], motion: &Motion, target: &PointIndex) -> f64 {
    let sum: f64 = points
        .iter()
        .map(|p| target.nearest(&motion.apply(p)).map_or(0.0, |(_, d)| d))
        .sum();
    sum / points.len().max(1) as f64
}

/// Best rigid motion taking `from[i]` onto `to[i]` (Kabsch); `None` when
/// the SVD fails.
fn kabsch(from: &[Point3<f64>], to: &[Point3<f64>]) -> Option<Motion> {
    let n = from.len().max(1) as f64;
    let cf = from.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let ct = to.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut h = Matrix3::zeros();
    for (f, t) in from.iter().zip(to) {
        h += (f.coords - cf) * (t.coords - ct).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let r = v * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    Some(Motion { r, t: ct - r * cf })
}

/// Symmetric point-to-point ICP from `start`, moving the points of
/// `b` onto those of `a`.
fn icp(
    a: &PointIndex,
    b: &[Point3<f64>],
    start: Motion,
    params: &SimilarityParams,
    scale: f64,
) -> Motion {
    let mut motion = start;
    let mut previous = f64::INFINITY;
    for _ in 0..params.icp_max_iterations {
        let moved: Vec<Point3<f64>> = b.iter().map(|p| motion.apply(p)).collect();
        let moved_index = PointIndex::new(moved.clone());
        let mut from = Vec::with_capacity(moved.len() + a.len());
        let mut to = Vec::with_capacity(from.capacity());
        let mut total = 0.0;
        for (k, p) in moved.iter().enumerate() {
            if let Some((i, d)) = a.nearest(p) {
                from.push(b[k]);
                to.push(a.points()[i]);
                total += d;
            }
        }
        for q in a.points() {
            if let Some((i, d)) = moved_index.nearest(q) {
                from.push(b[i]);
                to.push(*q);
                total += d;
            }
        }
        let error = total / from.len().max(1) as f64;
        if previous - error < params.icp_tolerance * scale {
            break;
        }
        previous = error;
        match kabsch(&from, &to) {
            Some(m) => motion = m,
            None => break,
        }
    }
    // Keep the rotation exactly orthonormal.
    Motion {
        r: Rotation3::from_matrix(&motion.r).into_inner(),
        t: motion.t,
    }
}

/// Mean of the two one-way mean sample-to-surface distances under
/// `motion`, over the larger diagonal.
fn registered_distance(a: &Prepared, b: &Prepared, motion: &Motion, scale: f64) -> f64 {
    let inverse_r = motion.r.transpose();
    let a_to_b: f64 = a
        .centred
        .iter()
        .map(|p| {
            let local = Point3::from(inverse_r * (p.coords - motion.t)) + b.centroid.coords;
            b.model.distance_to_surface(&local)
        })
        .sum::<f64>()
        / a.centred.len().max(1) as f64;
    let b_to_a: f64 = b
        .centred
        .iter()
        .map(|p| {
            let local = motion.apply(p) + a.centroid.coords;
            a.model.distance_to_surface(&local)
        })
        .sum::<f64>()
        / b.centred.len().max(1) as f64;
    0.5 * (a_to_b + b_to_a) / scale
}

fn distance_prepared(a: &Prepared, b: &Prepared, params: &SimilarityParams) -> f64 {
    let (a, b) = if a.model.hash() <= b.model.hash() {
        (a, b)
    } else {
        (b, a)
    };
    if a.model.hash() == b.model.hash() {
        return 0.0;
    }
    let scale = a.diagonal.max(b.diagonal);
    if scale.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0.0;
    }
    let coarse_b = b.coarse.points();
    let mut candidates: Vec<(f64, usize, Motion)> = signed_permutations()
        .into_iter()
        .map(|s| Motion {
            r: a.axes * s * b.axes.transpose(),
            t: Vector3::zeros(),
        })
        .filter(|m| m.r.determinant() > 0.0)
        .enumerate()
        .map(|(k, m)| (mean_nearest(coarse_b, &m, &a.coarse), k, m))
        .collect();
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut coarse: Vec<(f64, usize, Motion)> = candidates
        .iter()
        .take(params.refined.max(1))
        .map(|&(_, k, start)| {
            let m = icp(&a.coarse, coarse_b, start, params, scale);
            (mean_nearest(coarse_b, &m, &a.coarse), k, m)
        })
        .collect();
    coarse.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let Some(&(_, _, best)) = coarse.first() else {
        return 0.0;
    };
    let fine = icp(&a.index, &b.centred, best, params, scale);
    registered_distance(a, b, &fine, scale)
}

/// Similarity of part pairs, each mesh prepared once and each pair
/// (unordered, keyed by content hashes) computed once.
#[derive(Default)]
pub struct SimilarityCache {
    params: SimilarityParams,
    prepared: BTreeMap<String, Prepared>,
    pairs: BTreeMap<(String, String), f64>,
}

impl SimilarityCache {
    pub fn new() -> SimilarityCache {
        SimilarityCache::default()
    }

    pub fn with_params(params: SimilarityParams) -> SimilarityCache {
        SimilarityCache {
            params,
            ..SimilarityCache::default()
        }
    }

    /// Pairs computed so far.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Prepares `mesh` once (sampling, principal axes, closest-point
    /// structure) and returns its content hash, the key for
    /// [`SimilarityCache::distance`].
    pub fn prepare(&mut self, mesh: &TriMesh) -> Result<String, MeshError> {
        let hash = mesh.content_hash();
        self.prepare_hashed(mesh, &hash)?;
        Ok(hash)
    }

    /// [`SimilarityCache::prepare`] for a mesh whose content hash is known.
    fn prepare_hashed(&mut self, mesh: &TriMesh, hash: &str) -> Result<(), MeshError> {
        if !self.prepared.contains_key(hash) {
            let p = Prepared::new(mesh, &self.params)?;
            self.prepared.insert(hash.to_string(), p);
        }
        Ok(())
    }

    /// The surface distance of two prepared meshes, by content hash; `None`
    /// when either was not prepared.
    pub fn distance(&mut self, ha: &str, hb: &str) -> Option<f64> {
        let key = if ha <= hb {
            (ha.to_string(), hb.to_string())
        } else {
            (hb.to_string(), ha.to_string())
        };
        if let Some(&d) = self.pairs.get(&key) {
            return Some(d);
        }
        let d = distance_prepared(self.prepared.get(ha)?, self.prepared.get(hb)?, &self.params);
        self.pairs.insert(key, d);
        Some(d)
    }

    /// [`surface_distance`], computed once per unordered pair of meshes.
    pub fn surface_distance(&mut self, a: &TriMesh, b: &TriMesh) -> Result<f64, MeshError> {
        let (ha, hb) = (self.prepare(a)?, self.prepare(b)?);
        // Both are prepared, so the distance exists.
        Ok(self.distance(&ha, &hb).unwrap_or(f64::INFINITY))
    }

    /// The method's test: longest sides within `size` of each other and
    /// surfaces within `surface` after registration (both fractions).
    pub fn similar(
        &mut self,
        a: &TriMesh,
        b: &TriMesh,
        size: f64,
        surface: f64,
    ) -> Result<bool, MeshError> {
        if size_difference(a, b) > size {
            return Ok(false);
        }
        Ok(self.surface_distance(a, b)? <= surface)
    }

    /// [`SimilarityCache::similar`] of two prepared parts, which know their
    /// bounds and content hashes: a lookup does not walk or hash the meshes.
    pub fn similar_surfaces(
        &mut self,
        a: &SurfaceModel,
        b: &SurfaceModel,
        size: f64,
        surface: f64,
    ) -> Result<bool, MeshError> {
        if extent_difference(a.bounds(), b.bounds()) > size {
            return Ok(false);
        }
        self.prepare_hashed(a.mesh(), a.hash())?;
        self.prepare_hashed(b.mesh(), b.hash())?;
        // Both are prepared, so the distance exists.
        Ok(self.distance(a.hash(), b.hash()).unwrap_or(f64::INFINITY) <= surface)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::primitives::{box_mesh, cylinder_mesh, sphere_mesh};
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn size_difference_of_boxes() {
        let a = box_mesh(0.3, 0.012, 0.1).unwrap();
        let b = box_mesh(0.012, 0.25, 0.1).unwrap();
        assert!((size_difference(&a, &b) - 0.05 / 0.3).abs() < 1e-12);
        assert_eq!(size_difference(&a, &a), 0.0);
        assert_eq!(size_difference(&a, &b), size_difference(&b, &a));
    }

    #[test]
    fn moved_copy_registers_to_nearly_zero() {
        let a = box_mesh(0.3, 0.05, 0.1).unwrap();
        let pose = Isometry3::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, 1.2, -0.4));
        let b = a.transformed(&pose);
        let d = surface_distance(&a, &b).unwrap();
        assert!(d < 1e-3, "{d}");
        assert_eq!(surface_distance(&a, &a).unwrap(), 0.0);
    }

    #[test]
    fn different_shapes_are_far_and_symmetric() {
        let bx = box_mesh(0.3, 0.012, 0.1).unwrap();
        let cyl = cylinder_mesh(0.05, 0.3).unwrap();
        let d1 = surface_distance(&bx, &cyl).unwrap();
        let d2 = surface_distance(&cyl, &bx).unwrap();
        assert_eq!(d1, d2);
        assert!(d1 > 0.05, "{d1}");
        // A box a little longer than another is close; a sphere is not.
        let longer = box_mesh(0.32, 0.012, 0.1).unwrap();
        let near = surface_distance(&bx, &longer).unwrap();
        assert!(near < 0.02, "{near}");
        let ball = sphere_mesh(0.15).unwrap();
        assert!(surface_distance(&bx, &ball).unwrap() > near);
    }

    #[test]
    fn cache_computes_each_pair_once() {
        let a = box_mesh(0.1, 0.2, 0.3).unwrap();
        let b = box_mesh(0.1, 0.2, 0.31).unwrap();
        let mut cache = SimilarityCache::new();
        let d1 = cache.surface_distance(&a, &b).unwrap();
        let d2 = cache.surface_distance(&b, &a).unwrap();
        assert_eq!(d1, d2);
        assert_eq!(cache.len(), 1);
        assert_eq!(d1, surface_distance(&a, &b).unwrap());
        assert!(cache.similar(&a, &b, 0.3, 0.05).unwrap());
        let c = box_mesh(0.1, 0.2, 0.6).unwrap();
        assert!(!cache.similar(&a, &c, 0.3, 0.05).unwrap());
        let (ha, hc) = (cache.prepare(&a).unwrap(), cache.prepare(&c).unwrap());
        assert_eq!(cache.distance(&hc, &ha), cache.distance(&ha, &hc));
        assert_eq!(cache.len(), 2);
        assert_eq!(cache.distance(&ha, "unknown"), None);
    }

    #[test]
    fn twenty_four_proper_candidates() {
        let s = signed_permutations();
        assert_eq!(s.len(), 48);
        assert_eq!(s.iter().filter(|m| m.determinant() > 0.0).count(), 24);
        // With a left-handed basis on one side, the other half is proper.
        let flip = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        assert_eq!(
            s.iter().filter(|m| (flip * *m).determinant() > 0.0).count(),
            24
        );
    }
}
