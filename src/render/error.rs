//! The render stage's error type.

use std::path::PathBuf;

use thiserror::Error;

/// What to install when no adapter is found.
pub(crate) const INSTALL_HINT: &str = "install Mesa's software drivers: \
     `apt-get install -y libegl1 libgl1-mesa-dri` for the GL backend (llvmpipe) or \
     `apt-get install -y mesa-vulkan-drivers` for the Vulkan backend (lavapipe); \
     choose one with WGPU_BACKEND=gl or WGPU_BACKEND=vulkan";

/// Why rendering, loading a mesh or saving a frame failed.
#[derive(Debug, Error)]
pub enum RenderError {
    /// No graphics adapter on the requested backends.
    #[error(
        "no graphics adapter found (backends {backends}, WGPU_BACKEND={env:?}): {detail}; {hint}"
    )]
    NoAdapter {
        /// The backends that were asked for.
        backends: String,
        /// The value of `WGPU_BACKEND`, if set.
        env: Option<String>,
        /// wgpu's own explanation.
        detail: String,
        /// What to install.
        hint: &'static str,
    },
    /// The adapter refused to create a device.
    #[error("adapter {adapter:?} could not create a device: {detail}")]
    RequestDevice {
        /// The adapter's name.
        adapter: String,
        /// wgpu's explanation.
        detail: String,
    },
    /// A WGSL shader failed to parse or validate.
    #[error("shader {name} is invalid: {detail}")]
    Shader {
        /// The shader's label (its file name).
        name: String,
        /// naga's diagnostic.
        detail: String,
    },
    /// wgpu reported a validation or out-of-memory error while doing `what`.
    #[error("GPU error while {what}: {detail}")]
    Gpu {
        /// The operation.
        what: &'static str,
        /// wgpu's explanation.
        detail: String,
    },
    /// Reading a rendered image back from the GPU failed or timed out.
    #[error("read-back of view {view:?} failed: {detail}")]
    ReadBack {
        /// The view's name.
        view: String,
        /// What went wrong.
        detail: String,
    },
    /// A camera's sensor model rejected its frame (or its model).
    #[error("sensor: {0}")]
    Sensor(#[from] crate::camera::sensor::SensorError),
    /// A mesh file could not be read or parsed.
    #[error("cannot load mesh {path}: {detail}")]
    MeshFile {
        /// The file.
        path: PathBuf,
        /// The reader's or parser's explanation.
        detail: String,
    },
    /// A texture's image file could not be read, is not a PNG, or is too
    /// large.
    #[error("cannot use {path} as a texture: {detail}")]
    TextureFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// A mesh (built in code or loaded from `source`) is not a valid triangle mesh.
    #[error("invalid mesh {source_name}: {detail}")]
    InvalidMesh {
        /// The file it came from, or the constructor that built it.
        source_name: String,
        /// What is wrong with it.
        detail: String,
    },
    /// A draw instance names a mesh this renderer never uploaded.
    #[error(
        "draw instance {instance} uses mesh handle {handle}, but only {uploaded} meshes were uploaded"
    )]
    UnknownMesh {
        /// Index of the instance in the scene.
        instance: usize,
        /// The handle's raw index.
        handle: usize,
        /// How many meshes the renderer has.
        uploaded: usize,
    },
    /// A render camera with impossible parameters.
    #[error("invalid render camera: {name} = {value} ({reason})")]
    InvalidCamera {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// A view name that cannot be a folder name.
    #[error(
        "view name {name:?} cannot name a frames folder (use letters, digits, '-', '_', '.'; not empty, not '.' or '..')"
    )]
    BadViewName {
        /// The offending name.
        name: String,
    },
    /// Two views with the same name.
    #[error("a view named {name:?} already exists")]
    DuplicateView {
        /// The name.
        name: String,
    },
    /// Writing a PNG or creating its folder failed.
    #[error("cannot write {path}: {detail}")]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The I/O or encoder error.
        detail: String,
    },
}
