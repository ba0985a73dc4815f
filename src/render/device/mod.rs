//! The headless device and the [`Renderer`]: adapter, device, queue,
//! pipelines and the uploaded meshes; drawing a [`Scene`] into [`Views`].
//!
//! The files of this folder are the stages of drawing, in order:
//!
//! - `adapter.rs`: the wgpu instance, the adapter, the MSAA sample count
//!   it can do, the device and queue (once, in [`Renderer::with_options`]);
//! - `pipelines.rs`: the scene shader, the view bind group layout and the
//!   five pipelines (once);
//! - `upload.rs`: meshes (once each); every frame, the instances batched
//!   by mesh and written with the views' uniforms;
//! - `encode.rs`: one render pass per atlas page drawing all its views,
//!   the copy of the page into its read-back buffer;
//! - `readback.rs`: waiting for the GPU, mapping the read-back buffers and
//!   copying (or lending) each view's rows.
//!
//! [`Renderer::draw`] runs the per-frame stages in that order.

mod adapter;
mod encode;
mod pipelines;
mod readback;
mod upload;

use std::sync::RwLock;
use std::time::{Duration, Instant};

use self::pipelines::{Pipelines, compile_wgsl};
use super::mesh::GpuMesh;
use super::projection::RenderCamera;
use super::target::{Frame, LINEAR_DEPTH_FORMAT, Readout};
use crate::image::RgbaView;

use super::{
    COLOR_FORMAT, DepthFrame, MeshHandle, RenderError, Scene, SegmentationFrame, TriangleMesh,
    ViewId, Views,
};

/// A borrower of read-back pixels (see [`Renderer::render_with`]).
type Inspect<'a> = dyn FnMut(ViewId, RgbaView<'_>) + 'a;

/// How long one render may wait for the GPU before it gives up.
const GPU_TIMEOUT: Duration = Duration::from_secs(60);

/// How to create a [`Renderer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RendererOptions {
    /// Backends to try; `None` takes `WGPU_BACKEND` (`gl`, `vulkan`, ...)
    /// from the environment, else every backend compiled in (GL, and Vulkan
    /// with the `vulkan` feature).
    pub backends: Option<wgpu::Backends>,
    /// Multisample anti-aliasing samples per pixel for triangle meshes: 1
    /// (default) or 4. Exact spheres (markers) are anti-aliased
    /// analytically either way (centroids to about 0.02 px); 4× MSAA also
    /// smooths mesh edges but costs about 3.5× the time on llvmpipe. Falls
    /// back to 1 if the adapter cannot do 4 for the colour and depth formats
    /// (see [`Renderer::sample_count`]).
    pub msaa_samples: u32,
}

impl Default for RendererOptions {
    fn default() -> Self {
        Self {
            backends: None,
            msaa_samples: 1,
        }
    }
}

/// Where the time of one [`Renderer::render`] went.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Batching the instances, writing buffers, encoding all views and
    /// submitting (CPU).
    pub encode_submit: Duration,
    /// Waiting for the GPU to draw and copy into the read-back buffers
    /// (on llvmpipe/lavapipe: the rasterisation itself).
    pub gpu_wait: Duration,
    /// Copying the mapped read-back buffers into the frames.
    pub readback_copy: Duration,
    /// Draw calls issued, over all views.
    pub draw_calls: u32,
    /// Triangles submitted, over all views.
    pub triangles: u64,
}

impl RenderStats {
    /// The whole render.
    pub fn total(&self) -> Duration {
        self.encode_submit + self.gpu_wait + self.readback_copy
    }

    /// Adds the cost of another render (several renders make one frame).
    pub fn add(&mut self, other: &Self) {
        self.encode_submit += other.encode_submit;
        self.gpu_wait += other.gpu_wait;
        self.readback_copy += other.readback_copy;
        self.draw_calls += other.draw_calls;
        self.triangles += other.triangles;
    }
}

/// The headless renderer: one wgpu device and queue, the pipelines and the
/// uploaded meshes. Create it once; it is `Send + Sync`, so share it by
/// reference or `Arc` between threads, each rendering its own [`Views`].
#[derive(Debug)]
pub struct Renderer {
    _instance: wgpu::Instance,
    adapter_info: wgpu::AdapterInfo,
    device: wgpu::Device,
    queue: wgpu::Queue,
    sample_count: u32,
    pipelines: Pipelines,
    meshes: RwLock<MeshStore>,
}

/// The uploaded meshes, each once: a mesh equal to one already uploaded
/// gets that one's handle. A process that builds many loops on one
/// renderer (a sweep, a benchmark, the Python package) uploads the same
/// cell's meshes for every loop; without this they were kept, every copy,
/// for the renderer's life (about 0.2 MB a run for the default cell).
#[derive(Debug, Default)]
struct MeshStore {
    gpu: Vec<GpuMesh>,
    /// The handles by their mesh's content digest.
    by_digest: std::collections::HashMap<[u64; 2], u32>,
}

/// A 128-bit digest of everything that makes a mesh what it draws.
fn mesh_digest(mesh: &TriangleMesh) -> [u64; 2] {
    use std::hash::{Hash, Hasher};
    [0u8, 1].map(|salt| {
        let mut hasher = std::collections::hash_map::DefaultHasher::new();
        salt.hash(&mut hasher);
        for p in mesh.positions.iter().chain(&mesh.normals) {
            p.map(f32::to_bits).hash(&mut hasher);
        }
        mesh.indices.hash(&mut hasher);
        mesh.double_sided.hash(&mut hasher);
        mesh.exact_sphere.map(f64::to_bits).hash(&mut hasher);
        if let Some(pattern) = &mesh.exact_pattern {
            (pattern.columns, pattern.cell_m.to_bits(), &pattern.light).hash(&mut hasher);
            pattern.dark_rgba.map(f32::to_bits).hash(&mut hasher);
        }
        if let Some(texture) = &mesh.texture {
            (texture.width, texture.height, &texture.rgba).hash(&mut hasher);
        }
        hasher.finish()
    })
}

/// What a draw writes: shaded colour, linear depth, or each instance's id
/// (the segmentation image).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DrawMode {
    Color,
    Depth,
    Segment,
}

impl Renderer {
    /// A renderer with the default options: backends from `WGPU_BACKEND`,
    /// no MSAA (exact spheres are anti-aliased analytically).
    pub fn new() -> Result<Self, RenderError> {
        Self::with_options(RendererOptions::default())
    }

    /// A renderer with these options. Fails with
    /// [`RenderError::NoAdapter`] (saying what to install) when no adapter
    /// exists, never panics.
    pub fn with_options(options: RendererOptions) -> Result<Self, RenderError> {
        let (instance, adapter) = adapter::request_adapter(options.backends)?;
        let adapter_info = adapter.get_info();
        adapter::log_adapter(&adapter_info);
        let sample_count =
            adapter::supported_sample_count(&adapter, &adapter_info, options.msaa_samples);
        let (device, queue) = adapter::request_device(&adapter, &adapter_info)?;
        let pipelines = Pipelines::new(&device, sample_count)?;
        Ok(Self {
            _instance: instance,
            adapter_info,
            device,
            queue,
            sample_count,
            pipelines,
            meshes: RwLock::new(MeshStore::default()),
        })
    }

    /// The adapter in use (name, backend, device type, driver).
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.adapter_info
    }

    /// Samples per pixel actually used (4 with MSAA, else 1).
    pub fn sample_count(&self) -> u32 {
        self.sample_count
    }

    /// The wgpu device (for callers that add their own passes).
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// Parses and validates a WGSL module on this device (naga, inside a
    /// wgpu error scope); the error carries naga's diagnostic.
    pub fn validate_wgsl(&self, name: &str, source: &str) -> Result<(), RenderError> {
        compile_wgsl(&self.device, name, source).map(drop)
    }

    /// Uploads a mesh; instances refer to it by the returned handle. A mesh
    /// equal to one uploaded before is not uploaded again: it gets that
    /// one's handle.
    pub fn upload_mesh(&self, mesh: &TriangleMesh) -> Result<MeshHandle, RenderError> {
        mesh.validate("uploaded mesh")?;
        let digest = mesh_digest(mesh);
        let mut meshes = self.meshes.write().unwrap_or_else(|e| e.into_inner());
        if let Some(&index) = meshes.by_digest.get(&digest) {
            return Ok(MeshHandle(index));
        }
        let texture = match &mesh.texture {
            Some(image) => {
                self.pipelines.build_textured(&self.device)?;
                Some(upload::texture_bind_group(
                    (&self.device, &self.queue),
                    (
                        &self.pipelines.texture_layout,
                        &self.pipelines.texture_sampler,
                    ),
                    mesh,
                    image,
                ))
            }
            None => None,
        };
        let index = meshes.gpu.len() as u32;
        meshes
            .gpu
            .push(upload::mesh_buffers(&self.device, mesh, texture));
        meshes.by_digest.insert(digest, index);
        Ok(MeshHandle(index))
    }

    /// The number of distinct meshes uploaded.
    pub fn mesh_count(&self) -> usize {
        self.meshes
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .gpu
            .len()
    }

    /// An empty set of camera views on this renderer's device.
    pub fn create_views(&self) -> Views {
        Views::new(
            self.device.clone(),
            (
                self.pipelines.layout.clone(),
                self.pipelines.lens_layout.clone(),
            ),
            self.pipelines.lens_sampler.clone(),
            self.sample_count,
            COLOR_FORMAT,
        )
    }

    /// Draws `scene` into every view of `views` in one submission and
    /// reads all of them back into their frames ([`Views::frame`]).
    pub fn render(&self, scene: &Scene, views: &mut Views) -> Result<RenderStats, RenderError> {
        self.draw(scene, views, DrawMode::Color, None)
    }

    /// Draws like [`Renderer::render`] but, instead of copying the pixels
    /// into the views' frames, lends each view's pixels to `inspect` straight
    /// from the mapped read-back buffer (zero copies; rows are the atlas
    /// page's, `stride_bytes` apart, a multiple of 256). The frames
    /// ([`Views::frame`]) are left as they were.
    pub fn render_with(
        &self,
        scene: &Scene,
        views: &mut Views,
        mut inspect: impl FnMut(ViewId, RgbaView<'_>),
    ) -> Result<RenderStats, RenderError> {
        self.draw(scene, views, DrawMode::Color, Some(&mut inspect))
    }

    /// Draws `scene` from one camera and returns the frame (convenient;
    /// allocates GPU targets every call: use [`Views`] in a loop).
    pub fn render_frame(&self, scene: &Scene, camera: &RenderCamera) -> Result<Frame, RenderError> {
        let mut views = self.create_views();
        let id = views.add("frame", *camera)?;
        self.render(scene, &mut views)?;
        Ok(views.take_frame(id))
    }

    /// Metric depth (camera-frame Z) of `scene` from one camera, drawn
    /// without anti-aliasing (allocates GPU targets every call).
    pub fn render_depth(
        &self,
        scene: &Scene,
        camera: &RenderCamera,
    ) -> Result<DepthFrame, RenderError> {
        Ok(DepthFrame {
            width: camera.width,
            height: camera.height,
            data: self.render_words(scene, camera, DrawMode::Depth, f32::from_bits)?,
        })
    }

    /// Which instance of `scene` each pixel of one camera shows (the depth
    /// image's pixels; allocates GPU targets every call).
    pub fn render_segmentation(
        &self,
        scene: &Scene,
        camera: &RenderCamera,
    ) -> Result<SegmentationFrame, RenderError> {
        Ok(SegmentationFrame {
            width: camera.width,
            height: camera.height,
            // The label is in the three low bytes; a drawn pixel's alpha
            // byte is 255, the background's 0.
            data: self.render_words(scene, camera, DrawMode::Segment, |word| word & 0x00ff_ffff)?,
        })
    }

    /// Draws `scene` from one camera in `mode` into a single-sampled
    /// Rgba8Unorm target and reads each pixel's four bytes back as one
    /// little-endian word through `decode`.
    fn render_words<T>(
        &self,
        scene: &Scene,
        camera: &RenderCamera,
        mode: DrawMode,
        decode: impl Fn(u32) -> T,
    ) -> Result<Vec<T>, RenderError> {
        let mut views = Views::new(
            self.device.clone(),
            (
                self.pipelines.layout.clone(),
                self.pipelines.lens_layout.clone(),
            ),
            self.pipelines.lens_sampler.clone(),
            1,
            LINEAR_DEPTH_FORMAT,
        );
        let name = match mode {
            DrawMode::Segment => "segmentation",
            DrawMode::Depth | DrawMode::Color => "depth",
        };
        let id = views.add(name, *camera)?;
        self.draw(scene, &mut views, mode, None)?;
        let frame = views.frame(id);
        let mut data = Vec::with_capacity(camera.width as usize * camera.height as usize);
        for row in frame.rows() {
            data.extend(
                row.chunks_exact(4)
                    .map(|b| decode(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            );
        }
        Ok(data)
    }

    /// One frame, stage by stage: batch and upload the instances, encode
    /// every page's pass and copy, submit, wait for the read-back maps,
    /// then copy the rows into the frames (or lend them to `inspect`).
    fn draw(
        &self,
        scene: &Scene,
        views: &mut Views,
        mode: DrawMode,
        inspect: Option<&mut Inspect<'_>>,
    ) -> Result<RenderStats, RenderError> {
        let start = Instant::now();
        let mut stats = RenderStats::default();
        if views.views.iter().all(|view| view.readout == Readout::Skip) {
            return Ok(stats);
        }
        let meshes = self.meshes.read().unwrap_or_else(|e| e.into_inner());
        upload::check_mesh_handles(scene, &meshes.gpu)?;

        views.ensure_pages();
        views.plan_readback();
        upload::batch_instances(scene, &meshes.gpu, views, mode == DrawMode::Segment);
        upload::grow_instance_buffers(&self.device, views);

        let oom_scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation_scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        upload::write_frame_buffers(&self.queue, scene, views);
        let commands = self.encode_pages(scene, views, &meshes.gpu, mode, &mut stats);
        let submission = self.queue.submit([commands]);
        drop(meshes);
        let validation = pollster::block_on(validation_scope.pop());
        let oom = pollster::block_on(oom_scope.pop());
        if let Some(error) = validation.or(oom) {
            return Err(RenderError::Gpu {
                what: "encoding and submitting the frame",
                detail: error.to_string(),
            });
        }
        let maps = readback::map_pages(&views.pages);
        let submitted = Instant::now();
        stats.encode_submit = submitted - start;

        let (mapped, failure) = self.wait_for_maps(submission, &maps, &views.pages)?;
        let waited = Instant::now();
        stats.gpu_wait = waited - submitted;

        let copy_error = readback::read_pages(views, &mapped, inspect);
        stats.readback_copy = waited.elapsed();
        if let Some((page, detail)) = failure.or(copy_error) {
            return Err(readback::page_error(views, page, detail));
        }
        Ok(stats)
    }
}
