use std::path::PathBuf;

/// Everything that can be wrong with a mesh, read from a file or built in
/// memory. Messages name the file (or `mesh` for an in-memory one) and say
/// what to fix.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("mesh file `{}` does not exist", path.display())]
    NotFound { path: PathBuf },

    #[error("cannot read mesh file `{}`: {source}", path.display())]
    Unreadable {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error(
        "mesh file `{}` has unsupported format `{ext}`; supported formats are .stl, .obj, .ply, .gltf and .glb",
        path.display()
    )]
    UnsupportedFormat { path: PathBuf, ext: String },

    #[error("cannot parse {format} file `{}`: {message}", path.display())]
    Parse {
        path: PathBuf,
        format: &'static str,
        message: String,
    },

    #[error("{name} has no triangles")]
    Empty { name: String },

    #[error("{name} has zero surface area (every triangle is degenerate)")]
    ZeroArea { name: String },

    #[error("{name}: vertex {index} has a non-finite coordinate")]
    NonFinite { name: String, index: usize },

    #[error(
        "{name}: triangle {triangle} refers to vertex {vertex}, but there are only {count} vertices"
    )]
    IndexOutOfRange {
        name: String,
        triangle: usize,
        vertex: i64,
        count: usize,
    },

    #[error("{name}: {count} vertices is more than a mesh may have (at most {max})")]
    TooManyVertices {
        name: String,
        count: usize,
        max: usize,
    },

    /// Beyond a limit of the loader ([`super::raw::MAX_MESH_BYTES`],
    /// [`super::raw::MAX_TRIANGLES`]).
    #[error("{name} is too large: {what}, at most {max} are allowed")]
    TooLarge {
        name: String,
        what: String,
        max: String,
    },

    #[error("invalid {shape}: {message}")]
    InvalidPrimitive {
        shape: &'static str,
        message: String,
    },

    /// `mesh "F.glb" node "N"` where no node of the file is named `N`.
    #[error("{name} has no node named `{node}`")]
    NodeNotFound {
        name: String,
        node: String,
        /// The file's node names, sorted, for the message's list and a
        /// "did you mean".
        names: Vec<String>,
    },

    #[error("{name} has {count} nodes named `{node}`; a `node` must name one")]
    NodeAmbiguous {
        name: String,
        node: String,
        count: usize,
    },

    /// A glTF scene of several mesh nodes, and no `node` to pick one.
    #[error("{name} has {count} nodes with a mesh; say which with `node \"NAME\"`")]
    SeveralMeshes {
        name: String,
        count: usize,
        names: Vec<String>,
    },

    #[error("invalid mesh scale {scale}: it must be finite and greater than zero")]
    InvalidScale { scale: f64 },
}
