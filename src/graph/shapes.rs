//! Each part's geometry, built once per build: its mesh (primitives
//! triangulated), the surface model the collision and distinguishability
//! tests use, and its mount frames.

use crate::geometry::{
    box_mesh, cylinder_mesh, mount_frame, sphere_mesh, MeshError, SurfaceModel, TriMesh,
};
use crate::model::{Geometry, Model, MountAt};
use nalgebra::Isometry3;
use std::sync::Arc;

pub struct PartShape {
    pub mesh: Arc<TriMesh>,
    pub surface: SurfaceModel,
    /// One frame per mount, in the part's own frame.
    pub frames: Vec<Isometry3<f64>>,
}

pub struct Shapes {
    /// Indexed like `Model::parts`.
    pub parts: Vec<PartShape>,
}

impl Shapes {
    pub fn new(model: &Model) -> Result<Shapes, MeshError> {
        let parts = model
            .parts
            .iter()
            .map(|part| {
                let mesh = match &part.geometry {
                    Geometry::Box { size } => Arc::new(box_mesh(size[0], size[1], size[2])?),
                    Geometry::Cylinder { radius, height } => {
                        Arc::new(cylinder_mesh(*radius, *height)?)
                    }
                    Geometry::Sphere { radius } => Arc::new(sphere_mesh(*radius)?),
                    Geometry::Mesh { mesh, .. } => Arc::clone(mesh),
                };
                let surface = SurfaceModel::new(&mesh)?;
                let frames = part
                    .mounts
                    .iter()
                    // Resolve rejected zero facings, so every frame exists.
                    .map(|m| {
                        mount_frame(m.origin, m.facing, m.roll).unwrap_or_else(Isometry3::identity)
                    })
                    .collect();
                Ok(PartShape {
                    mesh,
                    surface,
                    frames,
                })
            })
            .collect::<Result<_, MeshError>>()?;
        Ok(Shapes { parts })
    }

    pub fn of(&self, model: &Model, instance: usize) -> &PartShape {
        &self.parts[model.instances[instance].part]
    }

    pub fn frame(&self, model: &Model, at: MountAt) -> &Isometry3<f64> {
        &self.of(model, at.instance).frames[at.mount]
    }
}
