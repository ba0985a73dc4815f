//! The render stage: a headless wgpu device, triangle meshes, a scene of
//! posed instances, and the draw of that scene for any number of pinhole
//! cameras, read back into RGBA8 frames the vision stage borrows in place.
//!
//! This module knows cameras ([`crate::camera::PinholeCamera`]) and poses
//! ([`crate::geometry::Pose`]); it does not know URDF, physics or servo
//! laws. The caller (the runtime) owns a [`Scene`] of plain data, updates
//! the instance poses every frame and asks the [`Renderer`] to draw it into
//! a set of camera [`Views`]:
//!
//! ```no_run
//! use servocell::render::{Renderer, Scene, TriangleMesh, RenderCamera};
//! # fn demo(camera: servocell::camera::PinholeCamera) -> Result<(), servocell::render::RenderError> {
//! let renderer = Renderer::new()?; // honours WGPU_BACKEND=gl|vulkan
//! let sphere = renderer.upload_mesh(&TriangleMesh::sphere(0.02))?;
//! let mut scene = Scene::new();
//! let marker = scene.add(sphere, servocell::geometry::Pose::identity(), [1.0, 0.0, 0.0, 1.0]);
//! let mut views = renderer.create_views();
//! let left = views.add("left", RenderCamera::new(camera, 640, 480)?)?;
//! for frame_index in 0..10 {
//!     scene.set_pose(marker, servocell::geometry::Pose::translation(0.0, 0.0, 0.001 * frame_index as f64));
//!     renderer.render(&scene, &mut views)?;
//!     let frame = views.frame(left); // (width, height, stride_bytes, &[u8]), rows padded to 256 B
//!     views.save_pngs("out", frame_index)?; // out/frames/left/000000.png, atomically
//!     # let _ = frame;
//! }
//! # Ok(()) }
//! ```
//!
//! Projection: see [`projection`] for the derivation of the clip-space
//! matrix that puts every point on exactly the pixel the camera model
//! predicts (including the half-pixel offset between the model's
//! pixel-centre convention and wgpu's framebuffer coordinates).

mod device;
mod error;
mod mesh;
mod png;
pub mod projection;
mod scene;
mod target;

pub use device::{RenderStats, Renderer, RendererOptions};
pub use error::RenderError;
pub use mesh::{
    CellPattern, MAX_PATTERN_COLUMNS, MAX_TEXTURE_SIDE, MeshHandle, TextureImage, TriangleMesh,
};
pub use png::{frame_png_path, save_frame_png, save_png_atomic};
pub use projection::{RenderCamera, clip_from_camera};
pub use scene::{DrawInstance, InstanceId, Lights, Scene};
pub use target::{DepthFrame, Frame, Readout, SegmentationFrame, ViewId, Views};

/// Bytes per row of a texture-to-buffer copy must be a multiple of this
/// (`wgpu::COPY_BYTES_PER_ROW_ALIGNMENT`).
pub const ROW_ALIGNMENT_BYTES: usize = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as usize;

/// The colour format of every rendered frame: linear RGBA8 (not sRGB), so a
/// pixel's bytes are exactly the shader's output times 255, rounded.
pub const COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
