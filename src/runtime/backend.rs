//! The state detector over `ort`, on one of two backends chosen once per
//! process: tract (pure Rust, the default) or ONNX Runtime 1.31 loaded
//! from a shared library.
//!
//! `ort` keeps its API table in a process-wide cell that can be set only
//! once, so [`Backend::init`] is the single entry point: the first call
//! picks the backend, later calls with the same kind share it, and a call
//! with the other kind is refused with an explanation.

use super::novelty::{self, EmbeddingStats, Novelty};
use super::tables::RuntimeTables;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::{TensorRef, ValueType};
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex, OnceLock};

/// The ONNX Runtime release `ort` 2.0.0-rc.14 is built against.
pub const ONNXRUNTIME_VERSION: &str = "1.31.1";
/// What to tell a user without a usable ONNX Runtime.
pub const ONNXRUNTIME_INSTALL_HINT: &str = "install it with `pip install onnxruntime==1.31.1` \
     or point ORT_DYLIB_PATH at libonnxruntime.so.1.31.1";

/// Which inference engine runs the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendKind {
    /// tract, compiled in; nothing to install.
    #[default]
    Tract,
    /// ONNX Runtime from a shared library.
    OnnxRuntime,
}

impl BackendKind {
    /// The name used on the command line and in `/health`.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Tract => "tract",
            BackendKind::OnnxRuntime => "onnxruntime",
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tract" => Ok(BackendKind::Tract),
            "onnxruntime" | "ort" => Ok(BackendKind::OnnxRuntime),
            other => Err(format!(
                "unknown backend `{other}` (expected `tract` or `onnxruntime`)"
            )),
        }
    }
}

/// Why the detector could not be set up or run.
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// ONNX Runtime's library is missing, unloadable or too old.
    #[error(
        "ONNX Runtime {ONNXRUNTIME_VERSION} is not available: {reason}; {ONNXRUNTIME_INSTALL_HINT}"
    )]
    OnnxRuntimeMissing { reason: String },
    /// The process already runs the other backend.
    #[error("this process already uses the {active} backend; `ort` can load one backend per process, so {requested} cannot be used as well")]
    AlreadyInitialised {
        active: &'static str,
        requested: &'static str,
    },
    /// Creating the environment or a session failed.
    #[error("cannot load model {path}: {reason}")]
    Model { path: PathBuf, reason: String },
    /// The model's inputs or outputs do not fit the tables.
    #[error("model {path} does not fit the runtime tables: {reason}")]
    Mismatch { path: PathBuf, reason: String },
    /// The model was trained on another build than the tables'.
    #[error("model {path} is of another build than the tables: {reason}")]
    OtherBuild { path: PathBuf, reason: String },
    /// Running the model failed.
    #[error("inference failed: {0}")]
    Inference(String),
}

/// The process-wide backend: the chosen kind and `ort`'s environment.
pub struct Backend {
    kind: BackendKind,
    env: ort::environment::Environment,
    library: Option<PathBuf>,
}

impl std::fmt::Debug for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Backend")
            .field("kind", &self.kind)
            .field("library", &self.library)
            .finish()
    }
}

static BACKEND: OnceLock<Backend> = OnceLock::new();
static INIT_LOCK: Mutex<()> = Mutex::new(());

/// Where the ONNX Runtime library is: `ORT_DYLIB_PATH` if set, else the
/// library inside the pip-installed `onnxruntime` package of `python3`.
pub fn find_onnxruntime() -> Result<PathBuf, BackendError> {
    let missing = |reason: String| BackendError::OnnxRuntimeMissing { reason };
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if !p.is_file() {
            return Err(missing(format!(
                "ORT_DYLIB_PATH is {} but no such file exists",
                p.display()
            )));
        }
        return Ok(p);
    }
    let out = std::process::Command::new("python3")
        .args([
            "-c",
            "import onnxruntime, os; print(os.path.dirname(onnxruntime.__file__)); print(onnxruntime.__version__)",
        ])
        .output()
        .map_err(|e| missing(format!("ORT_DYLIB_PATH is not set and python3 cannot be run ({e})")))?;
    if !out.status.success() {
        return Err(missing(
            "ORT_DYLIB_PATH is not set and python3 has no `onnxruntime` package".into(),
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    let dir = lines.next().unwrap_or("").trim();
    let version = lines.next().unwrap_or("").trim();
    if version != ONNXRUNTIME_VERSION {
        return Err(missing(format!(
            "python3 has onnxruntime {version} at {dir}, but this asmc needs {ONNXRUNTIME_VERSION}"
        )));
    }
    let lib = Path::new(dir)
        .join("capi")
        .join(format!("libonnxruntime.so.{ONNXRUNTIME_VERSION}"));
    if !lib.is_file() {
        return Err(missing(format!(
            "the onnxruntime package at {dir} has no {}",
            lib.display()
        )));
    }
    Ok(lib)
}

impl Backend {
    /// Sets up `kind` for this process (once) and returns it.
    pub fn init(kind: BackendKind) -> Result<&'static Backend, BackendError> {
        // The lock makes "check, then set the API" atomic across threads;
        // `ort`'s API cell must never be touched by a losing racer.
        let _guard = INIT_LOCK.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(b) = BACKEND.get() {
            return if b.kind == kind {
                Ok(b)
            } else {
                Err(BackendError::AlreadyInitialised {
                    active: b.kind.as_str(),
                    requested: kind.as_str(),
                })
            };
        }
        let env_err = |e: ort::Error| BackendError::Model {
            path: PathBuf::from("<environment>"),
            reason: e.to_string(),
        };
        let (builder, library) = match kind {
            BackendKind::Tract => {
                if !ort::set_api(ort_tract::api()) {
                    return Err(BackendError::AlreadyInitialised {
                        active: "ONNX Runtime (set outside asmc)",
                        requested: "tract",
                    });
                }
                (ort::init(), None)
            }
            BackendKind::OnnxRuntime => {
                let lib = find_onnxruntime()?;
                let builder =
                    ort::init_from(&lib).map_err(|e| BackendError::OnnxRuntimeMissing {
                        reason: format!("loading {} failed: {e}", lib.display()),
                    })?;
                (builder, Some(lib))
            }
        };
        let env = builder.with_name("asmc").build().map_err(env_err)?;
        Ok(BACKEND.get_or_init(|| Backend { kind, env, library }))
    }

    /// The backend already chosen in this process, if any.
    pub fn current() -> Option<&'static Backend> {
        BACKEND.get()
    }

    /// Which engine this is.
    pub fn kind(&self) -> BackendKind {
        self.kind
    }

    /// The ONNX Runtime library in use, if that backend was chosen.
    pub fn library(&self) -> Option<&Path> {
        self.library.as_deref()
    }
}

/// The largest model file read: far above YOLOv9-E's 250 MB.
pub const MAX_MODEL_BYTES: u64 = 2 << 30;

/// What `asmc-train` writes into a model's `metadata_props`.
#[derive(Debug, Clone, Default)]
struct ModelMetadata {
    build_id: Option<String>,
    embedding: Option<String>,
}

/// Builds `model` the way ort-tract will, where a panic can be caught.
/// tract panics on some malformed files (one flipped byte was enough), and
/// a panic inside ort's C API aborts the process (exit 134); refused here,
/// such a file is an error with a reason.
fn check_for_tract(model: &Path) -> Result<ModelMetadata, String> {
    use tract_onnx::prelude::{Framework, InferenceModelExt};
    let bytes = crate::input::read_capped(model, MAX_MODEL_BYTES).map_err(|e| e.to_string())?;
    let built = quietly(|| -> tract_onnx::prelude::TractResult<ModelMetadata> {
        let onnx = tract_onnx::onnx();
        let proto = onnx.proto_model_for_read(&mut &bytes[..])?;
        // ort-tract does not answer ort's metadata calls; the proto is here.
        let value = |key: &str| {
            proto
                .metadata_props
                .iter()
                .find(|p| p.key == key)
                .map(|p| p.value.clone())
        };
        let metadata = ModelMetadata {
            build_id: value(super::provenance::METADATA_KEY),
            embedding: value(novelty::METADATA_KEY),
        };
        let parsed = onnx.parse(&proto, model.parent().and_then(|p| p.to_str()))?;
        parsed.model.into_optimized()?;
        Ok(metadata)
    });
    match built {
        Ok(Ok(metadata)) => Ok(metadata),
        Ok(Err(e)) => Err(format!("not a model tract can run: {e}")),
        Err(_) => Err("not a valid ONNX model (reading it failed inside tract)".into()),
    }
}

thread_local! {
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, catching a panic without printing it: the panic is the
/// expected answer to a malformed model, reported as an error instead. The
/// process's panic hook is wrapped once so that other threads' panics are
/// printed as before.
fn quietly<R>(f: impl FnOnce() -> R + std::panic::UnwindSafe) -> std::thread::Result<R> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(std::cell::Cell::get) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let result = std::panic::catch_unwind(f);
    QUIET.with(|q| q.set(false));
    result
}

/// The raw output of one inference: the tensor's shape and values.
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutput {
    /// Dimensions, e.g. `[1, 4+nc, A]`.
    pub shape: Vec<usize>,
    /// Values in row-major order.
    pub data: Vec<f32>,
}

/// What the model expects, discovered from its inputs and outputs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelIo {
    /// Name of the image input (rank 4, NCHW).
    pub image_input: String,
    /// Name of the previous-state input, for a state-aware model.
    pub prev_state_input: Option<String>,
    /// Shape of the previous-state input with dynamic dims resolved.
    pub prev_state_shape: Vec<usize>,
    /// Name of the detection output.
    pub output: String,
    /// The embedding output (`asmc-train --embedding`) and its width when
    /// the model says.
    pub embedding: Option<(String, Option<usize>)>,
    /// Input width in pixels.
    pub width: u32,
    /// Input height in pixels.
    pub height: u32,
}

fn tensor_dims(t: &ValueType) -> Option<Vec<i64>> {
    t.tensor_shape().map(|s| s.iter().copied().collect())
}

/// Picks the inputs and the output by name and shape.
fn discover_io(
    inputs: &[(String, Option<Vec<i64>>)],
    outputs: &[(String, Option<Vec<i64>>)],
    tables: &RuntimeTables,
) -> Result<ModelIo, String> {
    let rank = |d: &Option<Vec<i64>>| d.as_ref().map_or(0, |d| d.len());
    let images: Vec<_> = inputs.iter().filter(|(_, d)| rank(d) == 4).collect();
    let image = match images.as_slice() {
        [one] => *one,
        [] => return Err("no rank-4 image input (NCHW) found".into()),
        many => many
            .iter()
            .find(|(n, _)| n == "images")
            .copied()
            .ok_or("several rank-4 inputs and none is called `images`")?,
    };
    let dims = image.1.clone().unwrap_or_default();
    if dims[1] != 3 && dims[1] != -1 {
        return Err(format!(
            "image input `{}` has {} channels; expected 3 (RGB)",
            image.0, dims[1]
        ));
    }
    // A fixed size other than the tables' (ultralytics exports at 640 by
    // default) is the model's to choose: frames are letterboxed to it.
    let side = |d: i64, tables_side: u32, what: &str| -> Result<u32, String> {
        match d {
            d if d <= 0 => Ok(tables_side),
            d if d as u64 > u64::from(crate::runtime::frames::MAX_SIDE) => Err(format!(
                "image input `{}` is {d} pixels {what}; at most {} are supported",
                image.0,
                crate::runtime::frames::MAX_SIDE
            )),
            d => Ok(d as u32),
        }
    };
    let height = side(dims[2], tables.input.height, "high")?;
    let width = side(dims[3], tables.input.width, "wide")?;

    let others: Vec<_> = inputs.iter().filter(|(n, _)| n != &image.0).collect();
    let nc = tables.num_classes();
    let (prev_state_input, prev_state_shape) = match others.as_slice() {
        [] => (None, Vec::new()),
        [(name, dims)] => {
            let dims = dims.clone().unwrap_or_default();
            let last = dims.last().copied().unwrap_or(0);
            if dims.is_empty() || dims.len() > 2 || (last >= 0 && last as usize != nc) {
                return Err(format!(
                    "second input `{name}` has shape {dims:?}; a previous-state input must be [1, {nc}] (one-hot over the classes)"
                ));
            }
            let mut shape: Vec<usize> = dims.iter().map(|&d| d.max(1) as usize).collect();
            if let Some(l) = shape.last_mut() {
                *l = nc;
            }
            (Some(name.clone()), shape)
        }
        _ => {
            return Err(format!(
                "{} inputs; expected an image input and at most a previous-state input",
                inputs.len()
            ))
        }
    };
    let output = match outputs {
        [] => return Err("the model has no outputs".into()),
        [(name, _)] => name.clone(),
        many => many
            .iter()
            .find(|(n, _)| n == "output0")
            .or_else(|| many.iter().find(|(_, d)| rank(d) == 3))
            .map(|(n, _)| n.clone())
            .ok_or("several outputs, none called `output0` or of rank 3")?,
    };
    let embedding = outputs
        .iter()
        .find(|(n, _)| n == novelty::OUTPUT_NAME && n != &output)
        .map(|(name, dims)| {
            let width = dims
                .as_ref()
                .and_then(|d| d.last())
                .and_then(|&w| usize::try_from(w).ok())
                .filter(|&w| w > 0);
            (name.clone(), width)
        });
    Ok(ModelIo {
        image_input: image.0.clone(),
        prev_state_input,
        prev_state_shape,
        output,
        embedding,
        width,
        height,
    })
}

/// Frames are letterboxed to the model's own input size; a size other
/// than the tables' is worth a word, since the renders were made at theirs.
fn input_size_note((w, h): (u32, u32), tables: &RuntimeTables) -> Option<String> {
    ((w, h) != (tables.input.width, tables.input.height)).then(|| {
        format!(
            "the model takes {w} x {h} pixels and the tables say {} x {}; frames are letterboxed to {w} x {h}",
            tables.input.width, tables.input.height
        )
    })
}

fn provenance_note(
    model: &Path,
    build_id: Option<&str>,
    tables: &RuntimeTables,
    strict: bool,
) -> Result<Option<String>, BackendError> {
    super::provenance::check(model, build_id, tables, strict).map_err(|reason| {
        BackendError::OtherBuild {
            path: model.to_path_buf(),
            reason,
        }
    })
}

/// The embedding statistics of a model with both the output and the
/// metadata; a note for one with only one of them (unmodelled detection
/// stays off, as for any model without an embedding); an error for
/// statistics that do not fit the tables.
fn novelty_of(
    model: &Path,
    io: &ModelIo,
    stats: Option<String>,
    tables: &RuntimeTables,
) -> Result<(Option<EmbeddingStats>, Option<String>), BackendError> {
    let off = |why: &str| {
        Some(format!(
            "model {}: {why}, so unmodelled states are not reported (export it with `asmc-train export --embedding`)",
            model.display()
        ))
    };
    match (&io.embedding, stats) {
        (Some((_, width)), Some(text)) => EmbeddingStats::parse(&text, *width, tables)
            .map(|s| (Some(s), None))
            .map_err(|reason| BackendError::Mismatch {
                path: model.to_path_buf(),
                reason,
            }),
        (Some((name, _)), None) => Ok((
            None,
            off(&format!(
                "it has an `{name}` output but no `{}` statistics",
                novelty::METADATA_KEY
            )),
        )),
        (None, Some(_)) => Ok((
            None,
            off(&format!(
                "it carries `{}` statistics but no `{}` output",
                novelty::METADATA_KEY,
                novelty::OUTPUT_NAME
            )),
        )),
        (None, None) => Ok((None, None)),
    }
}

/// One loaded model session; not shareable across threads while running
/// (`Session::run` takes `&mut`), so a server keeps a [`DetectorPool`].
pub struct Detector {
    session: Session,
    io: ModelIo,
    path: PathBuf,
    build_id: Option<String>,
    /// The statistics of the embedding output, when the model has both.
    novelty: Option<EmbeddingStats>,
    /// Why a model with half of what unmodelled detection needs goes without.
    novelty_note: Option<String>,
    /// The last inference's embedding (empty without the output).
    embedding: Vec<f32>,
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("path", &self.path)
            .field("io", &self.io)
            .finish()
    }
}

impl Detector {
    /// Loads `model` on `backend` and checks it against `tables`.
    pub fn load(
        backend: &Backend,
        model: &Path,
        tables: &RuntimeTables,
    ) -> Result<Detector, BackendError> {
        let metadata = Self::check_file(backend, model)?;
        Self::load_checked(backend, model, tables, metadata)
    }

    /// Whether `model` is a file the backend can be handed without
    /// aborting the process; once per file, however many sessions load it.
    /// On tract it also gives the model's metadata, which ort-tract's
    /// sessions cannot report.
    fn check_file(backend: &Backend, model: &Path) -> Result<ModelMetadata, BackendError> {
        let model_err = |reason: String| BackendError::Model {
            path: model.to_path_buf(),
            reason,
        };
        if !model.is_file() {
            return Err(model_err("no such file".into()));
        }
        if backend.kind == BackendKind::Tract {
            return check_for_tract(model).map_err(model_err);
        }
        Ok(ModelMetadata::default())
    }

    /// As [`load`](Detector::load), for a file [`check_file`] passed.
    fn load_checked(
        backend: &Backend,
        model: &Path,
        tables: &RuntimeTables,
        metadata: ModelMetadata,
    ) -> Result<Detector, BackendError> {
        let model_err = |reason: String| BackendError::Model {
            path: model.to_path_buf(),
            reason,
        };
        // tract runs the unoptimised graph unless asked; Level3 is what
        // ONNX Runtime would pick by default anyway.
        let mut builder = Session::builder(&backend.env)
            .map_err(|e| model_err(e.to_string()))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| model_err(e.to_string()))?
            .with_intra_threads(1)
            .map_err(|e| model_err(e.to_string()))?;
        let session = builder
            .commit_from_file(model)
            .map_err(|e| model_err(e.to_string()))?;
        let describe = |outlets: &[ort::value::Outlet]| -> Vec<(String, Option<Vec<i64>>)> {
            outlets
                .iter()
                .map(|o| (o.name().to_string(), tensor_dims(o.dtype())))
                .collect()
        };
        let io = discover_io(
            &describe(session.inputs()),
            &describe(session.outputs()),
            tables,
        )
        .map_err(|reason| BackendError::Mismatch {
            path: model.to_path_buf(),
            reason,
        })?;
        let metadata = match backend.kind {
            BackendKind::Tract => metadata,
            BackendKind::OnnxRuntime => {
                let props = session.metadata().ok();
                let value = |key: &str| props.as_ref().and_then(|m| m.custom(key));
                ModelMetadata {
                    build_id: value(super::provenance::METADATA_KEY),
                    embedding: value(novelty::METADATA_KEY),
                }
            }
        };
        let (novelty, novelty_note) = novelty_of(model, &io, metadata.embedding, tables)?;
        Ok(Detector {
            session,
            io,
            path: model.to_path_buf(),
            build_id: metadata.build_id,
            novelty,
            novelty_note,
            embedding: Vec::new(),
        })
    }

    /// The build id `asmc-train` wrote into the model, if any.
    pub fn build_id(&self) -> Option<&str> {
        self.build_id.as_deref()
    }

    /// The embedding statistics, when the model can tell unmodelled states.
    pub fn novelty_stats(&self) -> Option<&EmbeddingStats> {
        self.novelty.as_ref()
    }

    /// A one-line warning when the model has an embedding output without
    /// statistics or statistics without the output.
    pub fn novelty_note(&self) -> Option<&str> {
        self.novelty_note.as_deref()
    }

    /// How far the last inferred frame is from `class` and the known
    /// states; `None` for a model without embedding statistics.
    pub fn judge(&self, class: usize) -> Option<Novelty> {
        self.novelty.as_ref()?.judge(&self.embedding, class)
    }

    /// [`provenance::check`](super::provenance::check) of this model
    /// against `tables`.
    pub fn provenance_note(
        &self,
        tables: &RuntimeTables,
        strict: bool,
    ) -> Result<Option<String>, BackendError> {
        provenance_note(&self.path, self.build_id(), tables, strict)
    }

    /// A one-line warning when the model takes another input size than the
    /// tables name, else `None`.
    pub fn input_size_note(&self, tables: &RuntimeTables) -> Option<String> {
        input_size_note((self.io.width, self.io.height), tables)
    }

    /// The discovered inputs and outputs.
    pub fn io(&self) -> &ModelIo {
        &self.io
    }

    /// True when the model takes the previous state.
    pub fn is_state_aware(&self) -> bool {
        self.io.prev_state_input.is_some()
    }

    /// Runs the model on a letterboxed NCHW image (`3 * height * width`
    /// values) and, for a state-aware model, the previous state one-hot.
    pub fn infer(&mut self, image: &[f32], prev_state: &[f32]) -> Result<RawOutput, BackendError> {
        self.infer_with(image, prev_state, |shape, data| RawOutput {
            shape: shape.to_vec(),
            data: data.to_vec(),
        })
    }

    /// As [`infer`](Detector::infer), but hands the output's shape and
    /// values to `read` where the backend keeps them, instead of copying
    /// them out (2 MB a frame for a YOLOv8 export with 88 classes).
    pub fn infer_with<R>(
        &mut self,
        image: &[f32],
        prev_state: &[f32],
        read: impl FnOnce(&[usize], &[f32]) -> R,
    ) -> Result<R, BackendError> {
        let fail = |e: ort::Error| BackendError::Inference(e.to_string());
        let (w, h) = (self.io.width as usize, self.io.height as usize);
        if image.len() != 3 * w * h {
            return Err(BackendError::Inference(format!(
                "image tensor has {} values, expected 3x{h}x{w}",
                image.len()
            )));
        }
        let image = TensorRef::from_array_view(([1usize, 3, h, w], image)).map_err(fail)?;
        let outputs = match &self.io.prev_state_input {
            Some(name) => {
                let want: usize = self.io.prev_state_shape.iter().product();
                if prev_state.len() != want {
                    return Err(BackendError::Inference(format!(
                        "previous state has {} values, the model wants {want}",
                        prev_state.len()
                    )));
                }
                let prev =
                    TensorRef::from_array_view((self.io.prev_state_shape.clone(), prev_state))
                        .map_err(fail)?;
                self.session.run(vec![
                    (
                        self.io.image_input.as_str(),
                        ort::session::SessionInputValue::from(image),
                    ),
                    (name.as_str(), ort::session::SessionInputValue::from(prev)),
                ])
            }
            None => self.session.run(vec![(
                self.io.image_input.as_str(),
                ort::session::SessionInputValue::from(image),
            )]),
        }
        .map_err(fail)?;
        let value = outputs.get(&self.io.output).ok_or_else(|| {
            BackendError::Inference(format!("the model produced no `{}`", self.io.output))
        })?;
        if let (Some((name, _)), Some(_)) = (&self.io.embedding, &self.novelty) {
            let value = outputs.get(name).ok_or_else(|| {
                BackendError::Inference(format!("the model produced no `{name}`"))
            })?;
            let (_, data) = value.try_extract_tensor::<f32>().map_err(fail)?;
            self.embedding.clear();
            self.embedding.extend_from_slice(data);
        }
        let (shape, data) = value.try_extract_tensor::<f32>().map_err(fail)?;
        let shape: Vec<usize> = shape.iter().map(|&d| d.max(0) as usize).collect();
        Ok(read(&shape, data))
    }
}

/// A fixed set of detectors for concurrent use: `checkout` blocks until one
/// is free and the guard puts it back.
#[derive(Debug)]
pub struct DetectorPool {
    free: Mutex<Vec<Detector>>,
    available: Condvar,
    size: usize,
    input: (u32, u32),
    /// The model file and its build id, as every session has them.
    model: Option<(PathBuf, Option<String>)>,
    novelty_note: Option<String>,
}

/// A detector taken from the pool; returned when dropped.
pub struct PooledDetector<'a> {
    pool: &'a DetectorPool,
    detector: Option<Detector>,
}

impl DetectorPool {
    /// `size` sessions of `model` (at least one).
    pub fn load(
        backend: &Backend,
        model: &Path,
        tables: &RuntimeTables,
        size: usize,
    ) -> Result<DetectorPool, BackendError> {
        let metadata = Detector::check_file(backend, model)?;
        let detectors = (0..size.max(1))
            .map(|_| Detector::load_checked(backend, model, tables, metadata.clone()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(DetectorPool::from_detectors(detectors))
    }

    /// A pool of already loaded detectors.
    pub fn from_detectors(detectors: Vec<Detector>) -> DetectorPool {
        let input = detectors
            .first()
            .map_or((0, 0), |d| (d.io.width, d.io.height));
        let model = detectors
            .first()
            .map(|d| (d.path.clone(), d.build_id.clone()));
        let novelty_note = detectors.first().and_then(|d| d.novelty_note.clone());
        DetectorPool {
            input,
            model,
            novelty_note,
            size: detectors.len(),
            free: Mutex::new(detectors),
            available: Condvar::new(),
        }
    }

    /// Number of sessions in the pool.
    pub fn size(&self) -> usize {
        self.size
    }

    /// The width and height of the model's image input.
    pub fn input_size(&self) -> (u32, u32) {
        self.input
    }

    /// A one-line warning when the model takes another input size than the
    /// tables name, else `None`.
    pub fn input_size_note(&self, tables: &RuntimeTables) -> Option<String> {
        input_size_note(self.input, tables)
    }

    /// [`Detector::novelty_note`] of the pool's model.
    pub fn novelty_note(&self) -> Option<&str> {
        self.novelty_note.as_deref()
    }

    /// [`Detector::provenance_note`] of the pool's model.
    pub fn provenance_note(
        &self,
        tables: &RuntimeTables,
        strict: bool,
    ) -> Result<Option<String>, BackendError> {
        match &self.model {
            Some((path, build_id)) => provenance_note(path, build_id.as_deref(), tables, strict),
            None => Ok(None),
        }
    }

    /// Waits for a free detector.
    pub fn checkout(&self) -> PooledDetector<'_> {
        let mut free = self.free.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(d) = free.pop() {
                return PooledDetector {
                    pool: self,
                    detector: Some(d),
                };
            }
            free = self.available.wait(free).unwrap_or_else(|p| p.into_inner());
        }
    }
}

impl std::ops::Deref for PooledDetector<'_> {
    type Target = Detector;
    fn deref(&self) -> &Detector {
        self.detector
            .as_ref()
            .unwrap_or_else(|| unreachable!("a pooled detector is present until drop"))
    }
}

impl std::ops::DerefMut for PooledDetector<'_> {
    fn deref_mut(&mut self) -> &mut Detector {
        self.detector
            .as_mut()
            .unwrap_or_else(|| unreachable!("a pooled detector is present until drop"))
    }
}

impl Drop for PooledDetector<'_> {
    fn drop(&mut self) {
        if let Some(d) = self.detector.take() {
            let mut free = self.pool.free.lock().unwrap_or_else(|p| p.into_inner());
            free.push(d);
            self.pool.available.notify_one();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables(nc: usize) -> RuntimeTables {
        let classes: Vec<String> = (0..nc)
            .map(|i| {
                format!(
                    r#"{{ "index": {i}, "state": "S{i}", "kind": "correct", "name": "s{i}", "present": [1], "next": [], "errors": [], "repair": null }}"#
                )
            })
            .collect();
        RuntimeTables::from_json(&format!(
            r#"{{ "format": "asmc-runtime/1", "assembly": "t", "parts": ["a"], "classes": [{}],
                 "start": 0, "prev_state_encoding": "one_hot", "vote": {{ "window": 3, "min_agreement": 0.6 }},
                 "input": {{ "width": 64, "height": 32 }} }}"#,
            classes.join(",")
        ))
        .expect("valid tables")
    }

    fn io(name: &str, dims: &[i64]) -> (String, Option<Vec<i64>>) {
        (name.to_string(), Some(dims.to_vec()))
    }

    #[test]
    fn finds_image_and_prev_state_inputs_in_any_order() {
        let t = tables(3);
        let got = discover_io(
            &[io("prev", &[1, 3]), io("x", &[1, 3, 32, 64])],
            &[io("out", &[1, 7, 10])],
            &t,
        )
        .expect("fits");
        assert_eq!(got.image_input, "x");
        assert_eq!(got.prev_state_input.as_deref(), Some("prev"));
        assert_eq!(got.prev_state_shape, vec![1, 3]);
        assert_eq!(got.output, "out");
        let plain = discover_io(
            &[io("images", &[-1, 3, -1, -1])],
            &[io("output0", &[1, 7, -1])],
            &t,
        )
        .expect("dynamic dims fit");
        assert_eq!(plain.prev_state_input, None);
    }

    #[test]
    fn a_model_of_another_fixed_size_keeps_its_own() {
        let t = tables(3);
        let got = discover_io(
            &[io("images", &[1, 3, 640, 480])],
            &[io("o", &[1, 7, 4])],
            &t,
        )
        .expect("another size is letterboxed to");
        assert_eq!((got.width, got.height), (480, 640));
        let dynamic = discover_io(&[io("images", &[1, 3, -1, -1])], &[io("o", &[1, 7, 4])], &t)
            .expect("dynamic");
        assert_eq!(
            (dynamic.width, dynamic.height),
            (t.input.width, t.input.height)
        );
        let err = discover_io(
            &[io("images", &[1, 3, 99_999, 64])],
            &[io("o", &[1, 7, 4])],
            &t,
        )
        .unwrap_err();
        assert!(err.contains("99999 pixels high"), "{err}");
    }

    #[test]
    fn mismatches_are_explained() {
        let t = tables(3);
        let err = discover_io(
            &[io("images", &[1, 3, 32, 64]), io("prev_state", &[1, 5])],
            &[io("o", &[1, 7, 4])],
            &t,
        )
        .unwrap_err();
        assert!(err.contains("[1, 3]"), "{err}");
        let err = discover_io(&[io("v", &[1, 3])], &[io("o", &[1, 7, 4])], &t).unwrap_err();
        assert!(err.contains("rank-4"), "{err}");
        let outs = [io("a", &[1, 2]), io("output0", &[1, 7, 4])];
        let got = discover_io(&[io("images", &[1, 3, 32, 64])], &outs, &t).expect("fits");
        assert_eq!(got.output, "output0");
    }

    #[test]
    fn backend_names_parse() {
        assert_eq!("tract".parse::<BackendKind>(), Ok(BackendKind::Tract));
        assert_eq!(
            "onnxruntime".parse::<BackendKind>(),
            Ok(BackendKind::OnnxRuntime)
        );
        assert!("cuda".parse::<BackendKind>().is_err());
    }
}
