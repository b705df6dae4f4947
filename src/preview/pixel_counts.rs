//! How many pixels of each object a camera sees, counted in the id buffer
//! of the built-in rasteriser: what the Blender renderer asks `asmc
//! visibility` before it spends seconds of Cycles on a viewpoint. A request
//! is one frame as the renderer is about to lay it out, in its conventions:
//! world poses as 4x4 matrices, the camera as `K` with pixel edges at
//! integers and `world_from_cam` in OpenCV axes (x right, y down, z
//! forward), parts by mesh file and distractors (hands) as inline
//! triangles.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};
use serde::Deserialize;

use super::raster::{render, DrawItem};
use super::view::{Intrinsics, View};
use super::{palette, PreviewError};
use crate::geometry::{load_mesh, MeshError, TriMesh};

/// A pose whose rotation part is further than this from orthonormal is
/// refused: the rasteriser draws rigid motions only.
const RIGID_TOLERANCE: f64 = 1e-6;

/// One frame to count.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRequest {
    pub width: u32,
    pub height: u32,
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    pub world_from_cam: [[f64; 4]; 4],
    pub objects: Vec<FrameObject>,
}

/// One object of a frame: a mesh file (cached by path) or inline triangles,
/// placed by `pose` (the identity when left out).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameObject {
    pub id: u32,
    #[serde(default)]
    pub mesh: Option<PathBuf>,
    #[serde(default)]
    pub vertices: Option<Vec<[f64; 3]>>,
    #[serde(default)]
    pub triangles: Option<Vec<[u32; 3]>>,
    #[serde(default)]
    pub pose: Option<[[f64; 4]; 4]>,
}

#[derive(Debug, thiserror::Error)]
pub enum CountError {
    #[error("object {id}: {message}")]
    Object { id: u32, message: String },
    #[error("object {id}: {source}")]
    Mesh {
        id: u32,
        #[source]
        source: MeshError,
    },
    #[error("camera: {0}")]
    Camera(String),
    #[error(transparent)]
    View(#[from] PreviewError),
}

/// Meshes read from files, kept for the requests that follow: a renderer
/// asks about the same parts thousands of times.
#[derive(Default)]
pub struct MeshCache {
    meshes: HashMap<PathBuf, TriMesh>,
}

impl MeshCache {
    fn get(&mut self, id: u32, path: &Path) -> Result<&TriMesh, CountError> {
        if !self.meshes.contains_key(path) {
            // Render jobs' meshes are in metres, as the renderer reads them.
            let mesh = load_mesh(path, 1.0).map_err(|source| CountError::Mesh { id, source })?;
            self.meshes.insert(path.to_path_buf(), mesh);
        }
        Ok(&self.meshes[path])
    }
}

/// Visible pixels of every object of the request, by id (0 for an object
/// that is hidden or out of view). Ids need not be distinct: objects that
/// share one are counted together.
pub fn count_pixels(
    request: &FrameRequest,
    cache: &mut MeshCache,
) -> Result<BTreeMap<u32, usize>, CountError> {
    let view = camera(request)?;
    let mut poses = Vec::with_capacity(request.objects.len());
    let mut inline = Vec::new();
    for o in &request.objects {
        let pose = match &o.pose {
            Some(m) => rigid(m).map_err(|message| CountError::Object { id: o.id, message })?,
            None => Isometry3::identity(),
        };
        poses.push(pose);
        match (&o.mesh, &o.vertices, &o.triangles) {
            (Some(path), None, None) => {
                cache.get(o.id, path)?;
            }
            (None, Some(vertices), Some(triangles)) => inline.push(TriMesh {
                vertices: vertices.iter().map(|v| Point3::from(*v)).collect(),
                // Degenerate or out-of-range triangles are skipped by the
                // rasteriser; a hand's capsule has some at its poles.
                triangles: triangles.clone(),
            }),
            _ => {
                return Err(CountError::Object {
                    id: o.id,
                    message: "give either `mesh` (a file) or both `vertices` and `triangles`"
                        .into(),
                })
            }
        }
    }
    let mut inline = inline.iter();
    let items: Vec<DrawItem> = request
        .objects
        .iter()
        .zip(poses)
        .map(|(o, pose)| {
            let mesh = match &o.mesh {
                Some(path) => &cache.meshes[path.as_path()],
                None => inline
                    .next()
                    .expect("one inline mesh per object without a file"),
            };
            DrawItem::solid(mesh, pose, palette::PART, o.id)
        })
        .collect();
    let frame = render(&items, &view, palette::BACKGROUND);
    let seen = frame.visible_counts();
    Ok(request
        .objects
        .iter()
        .map(|o| (o.id, seen.get(&o.id).copied().unwrap_or(0)))
        .collect())
}

fn camera(request: &FrameRequest) -> Result<View, CountError> {
    let k = Intrinsics::from_matrix(&request.k)?;
    // The renderer's K has pixel edges at integers; the rasteriser puts
    // pixel centres there.
    let k = Intrinsics {
        cx: k.cx - 0.5,
        cy: k.cy - 0.5,
        ..k
    };
    let world_from_cam = rigid(&request.world_from_cam).map_err(CountError::Camera)?;
    Ok(View::from_intrinsics(
        k,
        world_from_cam.inverse(),
        request.width,
        request.height,
    )?)
}

/// A 4x4 row-major matrix as a rigid motion, or why it is not one.
fn rigid(m: &[[f64; 4]; 4]) -> Result<Isometry3<f64>, String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the pose has a non-finite entry".into());
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(format!(
            "the pose's last row must be [0, 0, 0, 1], not {:?}",
            m[3]
        ));
    }
    let r = Matrix3::from_fn(|i, j| m[i][j]);
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off > RIGID_TOLERANCE || r.determinant() < 0.0 {
        return Err("the pose's rotation is not a rotation (scaled, sheared or mirrored)".into());
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[0][3], m[1][3], m[2][3]),
        rotation,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: [[f64; 3]; 3] = [[100.0, 0.0, 32.0], [0.0, 100.0, 32.0], [0.0, 0.0, 1.0]];
    const IDENTITY: [[f64; 4]; 4] = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];

    /// A square of side `s` facing the camera at depth `z`, centred on the axis.
    fn square(id: u32, s: f64, z: f64) -> FrameObject {
        let h = s / 2.0;
        FrameObject {
            id,
            mesh: None,
            vertices: Some(vec![[-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]]),
            triangles: Some(vec![[0, 1, 2], [0, 2, 3]]),
            pose: None,
        }
    }

    fn request(objects: Vec<FrameObject>) -> FrameRequest {
        FrameRequest {
            width: 64,
            height: 64,
            k: K,
            world_from_cam: IDENTITY,
            objects,
        }
    }

    #[test]
    fn a_nearer_object_hides_what_is_behind_it() {
        // At depth 1 a side of 0.2 projects to 20 px; behind it at depth 2
        // a side of 0.8 projects to 40 px, of which the front square hides 20x20.
        let req = request(vec![square(1, 0.8, 2.0), square(2, 0.2, 1.0)]);
        let counts = count_pixels(&req, &mut MeshCache::default()).unwrap();
        assert_eq!(counts[&2], 400);
        assert_eq!(counts[&1], 1600 - 400);
    }

    #[test]
    fn an_object_out_of_view_counts_zero() {
        let mut behind = square(3, 0.5, 1.0);
        behind.pose = Some([
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, -5.0],
            [0.0, 0.0, 0.0, 1.0],
        ]);
        let counts = count_pixels(&request(vec![behind]), &mut MeshCache::default()).unwrap();
        assert_eq!(counts[&3], 0);
    }

    #[test]
    fn a_scaled_pose_and_a_missing_mesh_are_refused_with_the_object() {
        let mut scaled = square(4, 0.5, 1.0);
        scaled.pose = Some([
            [2.0, 0.0, 0.0, 0.0],
            [0.0, 2.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]);
        let err = count_pixels(&request(vec![scaled]), &mut MeshCache::default()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "object 4: the pose's rotation is not a rotation (scaled, sheared or mirrored)"
        );
        let missing = FrameObject {
            id: 5,
            mesh: Some("/nonexistent/part.stl".into()),
            vertices: None,
            triangles: None,
            pose: None,
        };
        let err = count_pixels(&request(vec![missing]), &mut MeshCache::default()).unwrap_err();
        assert!(err.to_string().starts_with("object 5: "), "{err}");
        assert!(err.to_string().contains("/nonexistent/part.stl"), "{err}");
    }
}
