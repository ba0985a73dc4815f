//! The headless device and the [`Renderer`]: adapter, device, queue,
//! pipelines and the uploaded meshes; drawing a [`Scene`] into [`Views`].

use std::sync::mpsc;
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};

use wgpu::util::DeviceExt;

use super::error::INSTALL_HINT;
use super::mesh::{GpuMesh, GpuVertex};
use super::projection::RenderCamera;
use super::scene::{GpuInstance, GpuSphere, GpuView};
use super::target::{DEPTH_FORMAT, DrawGroup, Frame, LINEAR_DEPTH_FORMAT, padded_stride};
use crate::image::RgbaView;

use super::{
    COLOR_FORMAT, DepthFrame, MeshHandle, RenderError, Scene, TriangleMesh, ViewId, Views,
};

/// The scene shader (`shaders/scene.wgsl`).
const SCENE_WGSL: &str = include_str!("../../shaders/scene.wgsl");

/// A borrower of read-back pixels (see [`Renderer::render_with`]).
type Inspect<'a> = dyn FnMut(ViewId, RgbaView<'_>) + 'a;

/// How long one render may wait for the GPU before it gives up.
const GPU_TIMEOUT: Duration = Duration::from_secs(60);

/// How to create a [`Renderer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RendererOptions {
    /// Backends to try; `None` takes `WGPU_BACKEND` (`gl`, `vulkan`, ...)
    /// from the environment, else every backend compiled in (GL and Vulkan).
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
    layout: wgpu::BindGroupLayout,
    pipeline_culled: wgpu::RenderPipeline,
    pipeline_two_sided: wgpu::RenderPipeline,
    pipeline_depth: wgpu::RenderPipeline,
    pipeline_sphere: wgpu::RenderPipeline,
    pipeline_sphere_depth: wgpu::RenderPipeline,
    meshes: RwLock<Vec<GpuMesh>>,
}

/// What a draw writes: shaded colour or linear depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DrawMode {
    Color,
    Depth,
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
        let mut descriptor = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        if let Some(backends) = options.backends {
            descriptor.backends = backends;
        }
        let backends = descriptor.backends;
        let instance = wgpu::Instance::new(descriptor);
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
            force_fallback_adapter: false,
            compatible_surface: None,
            apply_limit_buckets: false,
        }))
        .map_err(|e| RenderError::NoAdapter {
            backends: format!("{backends:?}"),
            env: std::env::var("WGPU_BACKEND").ok(),
            detail: e.to_string(),
            hint: INSTALL_HINT,
        })?;
        let adapter_info = adapter.get_info();
        log::info!(
            "render adapter: {} ({:?}, {:?}, driver {} {})",
            adapter_info.name,
            adapter_info.backend,
            adapter_info.device_type,
            adapter_info.driver,
            adapter_info.driver_info
        );

        let sample_count = if options.msaa_samples > 1 {
            let color = adapter.get_texture_format_features(COLOR_FORMAT);
            let depth = adapter.get_texture_format_features(DEPTH_FORMAT);
            let n = options.msaa_samples;
            if color.flags.sample_count_supported(n)
                && color
                    .flags
                    .contains(wgpu::TextureFormatFeatureFlags::MULTISAMPLE_RESOLVE)
                && depth.flags.sample_count_supported(n)
            {
                n
            } else {
                log::warn!(
                    "{} cannot do {n}x MSAA for {COLOR_FORMAT:?} + {DEPTH_FORMAT:?}: rendering without anti-aliasing",
                    adapter_info.name
                );
                1
            }
        } else {
            1
        };

        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("servocell render"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| RenderError::RequestDevice {
            adapter: adapter_info.name.clone(),
            detail: e.to_string(),
        })?;
        // Errors outside our error scopes would otherwise panic.
        device.on_uncaptured_error(Arc::new(|error| {
            log::error!("uncaptured wgpu error: {error}");
        }));

        let shader = compile_wgsl(&device, "scene.wgsl", SCENE_WGSL)?;
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("servocell view"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: wgpu::BufferSize::new(std::mem::size_of::<GpuView>() as u64),
                },
                count: None,
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("servocell scene"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let pipeline = |label, cull_mode, fragment, format, samples| {
            make_pipeline(
                &device,
                &pipeline_layout,
                &shader,
                label,
                cull_mode,
                fragment,
                format,
                samples,
            )
        };
        let pipeline_culled = pipeline(
            "servocell culled",
            Some(wgpu::Face::Back),
            "fs_main",
            COLOR_FORMAT,
            sample_count,
        );
        let pipeline_two_sided = pipeline(
            "servocell two-sided",
            None,
            "fs_main",
            COLOR_FORMAT,
            sample_count,
        );
        let pipeline_depth = pipeline("servocell depth", None, "fs_depth", LINEAR_DEPTH_FORMAT, 1);
        let sphere = |label, fragment, format, samples, blend| {
            make_sphere_pipeline(
                &device,
                &pipeline_layout,
                &shader,
                label,
                fragment,
                format,
                samples,
                blend,
            )
        };
        let pipeline_sphere = sphere(
            "servocell spheres",
            "fs_sphere",
            COLOR_FORMAT,
            sample_count,
            Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING),
        );
        let pipeline_sphere_depth = sphere(
            "servocell sphere depth",
            "fs_sphere_depth",
            LINEAR_DEPTH_FORMAT,
            1,
            None,
        );
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Shader {
                name: "scene.wgsl pipelines".into(),
                detail: error.to_string(),
            });
        }
        Ok(Self {
            _instance: instance,
            adapter_info,
            device,
            queue,
            sample_count,
            layout,
            pipeline_culled,
            pipeline_two_sided,
            pipeline_depth,
            pipeline_sphere,
            pipeline_sphere_depth,
            meshes: RwLock::new(Vec::new()),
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

    /// Uploads a mesh once; instances refer to it by the returned handle.
    pub fn upload_mesh(&self, mesh: &TriangleMesh) -> Result<MeshHandle, RenderError> {
        mesh.validate("uploaded mesh")?;
        let vertices = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("servocell mesh vertices"),
                contents: bytemuck::cast_slice(&mesh.gpu_vertices()),
                usage: wgpu::BufferUsages::VERTEX,
            });
        let indices = self
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("servocell mesh indices"),
                contents: bytemuck::cast_slice(&mesh.indices),
                usage: wgpu::BufferUsages::INDEX,
            });
        let mut meshes = self.meshes.write().unwrap_or_else(|e| e.into_inner());
        meshes.push(GpuMesh {
            vertices,
            indices,
            index_count: mesh.indices.len() as u32,
            double_sided: mesh.double_sided,
            exact_sphere: mesh.exact_sphere.map(|r| r as f32),
        });
        Ok(MeshHandle((meshes.len() - 1) as u32))
    }

    /// The number of uploaded meshes.
    pub fn mesh_count(&self) -> usize {
        self.meshes.read().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// An empty set of camera views on this renderer's device.
    pub fn create_views(&self) -> Views {
        Views::new(
            self.device.clone(),
            self.layout.clone(),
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
        let mut views = Views::new(
            self.device.clone(),
            self.layout.clone(),
            1,
            LINEAR_DEPTH_FORMAT,
        );
        let id = views.add("depth", *camera)?;
        self.draw(scene, &mut views, DrawMode::Depth, None)?;
        let frame = views.frame(id);
        let mut data = Vec::with_capacity(camera.width as usize * camera.height as usize);
        for row in frame.rows() {
            data.extend(
                row.chunks_exact(4)
                    .map(|b| f32::from_bits(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            );
        }
        Ok(DepthFrame {
            width: camera.width,
            height: camera.height,
            data,
        })
    }

    fn draw(
        &self,
        scene: &Scene,
        views: &mut Views,
        mode: DrawMode,
        mut inspect: Option<&mut Inspect<'_>>,
    ) -> Result<RenderStats, RenderError> {
        let start = Instant::now();
        let mut stats = RenderStats::default();
        if views.views.is_empty() {
            return Ok(stats);
        }
        let meshes = self.meshes.read().unwrap_or_else(|e| e.into_inner());
        for (instance, draw) in scene.instances.iter().enumerate() {
            if draw.mesh.index() >= meshes.len() {
                return Err(RenderError::UnknownMesh {
                    instance,
                    handle: draw.mesh.index(),
                    uploaded: meshes.len(),
                });
            }
        }

        views.ensure_pages();
        // Batch: exact spheres apart (drawn last, blended over the rest);
        // the other instances sorted (stably) by culling mode and mesh, one
        // instanced draw per mesh.
        let Views {
            order,
            scratch,
            groups,
            spheres,
            ..
        } = views;
        order.clear();
        spheres.clear();
        for (i, draw) in scene.instances.iter().enumerate() {
            match meshes[draw.mesh.index()].exact_sphere {
                Some(radius) => spheres.push(GpuSphere::new(draw, radius)),
                None => order.push(i),
            }
        }
        order.sort_by_key(|&i| scene.instances[i].mesh.index());
        scratch.clear();
        groups.clear();
        for &i in order.iter() {
            let draw = &scene.instances[i];
            scratch.push(GpuInstance::new(draw));
            match groups.last_mut() {
                Some(group) if group.mesh == draw.mesh.index() => group.instance_count += 1,
                _ => groups.push(DrawGroup {
                    mesh: draw.mesh.index(),
                    first_instance: (scratch.len() - 1) as u32,
                    instance_count: 1,
                }),
            }
        }
        grow_buffer(
            &self.device,
            &mut views.instance_buffer,
            &mut views.instance_capacity,
            views.scratch.len() * std::mem::size_of::<GpuInstance>(),
            "servocell instances",
        );
        grow_buffer(
            &self.device,
            &mut views.sphere_buffer,
            &mut views.sphere_capacity,
            views.spheres.len() * std::mem::size_of::<GpuSphere>(),
            "servocell spheres",
        );
        let instance_buffer = views.instance_buffer.as_ref().expect("allocated above");
        let sphere_buffer = views.sphere_buffer.as_ref().expect("allocated above");
        let instance_size = std::mem::size_of::<GpuInstance>() as u64;
        let sphere_count = views.spheres.len() as u32;

        let oom_scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation_scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        if !views.scratch.is_empty() {
            self.queue
                .write_buffer(instance_buffer, 0, bytemuck::cast_slice(&views.scratch));
        }
        if !views.spheres.is_empty() {
            self.queue
                .write_buffer(sphere_buffer, 0, bytemuck::cast_slice(&views.spheres));
        }
        for view in &views.views {
            self.queue.write_buffer(
                &view.uniform,
                0,
                bytemuck::bytes_of(&GpuView::new(&view.camera, &scene.lights, view.row)),
            );
        }
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("servocell frame"),
            });
        let background = match mode {
            DrawMode::Color => {
                let [r, g, b, a] = scene.background.map(f64::from);
                wgpu::Color { r, g, b, a }
            }
            DrawMode::Depth => wgpu::Color::TRANSPARENT,
        };
        for (page_index, page) in views.pages.iter().enumerate() {
            {
                let (attachment, resolve_target, store) = match &page.msaa_color {
                    Some(msaa) => (msaa, Some(&page.color_view), wgpu::StoreOp::Discard),
                    None => (&page.color_view, None, wgpu::StoreOp::Store),
                };
                let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("servocell views"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: attachment,
                        depth_slice: None,
                        resolve_target,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(background),
                            store,
                        },
                    })],
                    depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                        view: &page.depth_view,
                        depth_ops: Some(wgpu::Operations {
                            load: wgpu::LoadOp::Clear(1.0),
                            store: wgpu::StoreOp::Discard,
                        }),
                        stencil_ops: None,
                    }),
                    ..Default::default()
                });
                for view in views.views.iter().filter(|v| v.page == page_index) {
                    let (w, h) = (view.camera.width, view.camera.height);
                    // The view's rectangle of the page: the projection of
                    // projection.rs holds relative to the viewport origin.
                    pass.set_viewport(0.0, view.row as f32, w as f32, h as f32, 0.0, 1.0);
                    pass.set_scissor_rect(0, view.row, w, h);
                    pass.set_bind_group(0, &view.bind_group, &[]);
                    let mut current: Option<bool> = None;
                    for group in groups.iter() {
                        let mesh = &meshes[group.mesh];
                        let two_sided = mode == DrawMode::Depth || mesh.double_sided;
                        if current != Some(two_sided) {
                            pass.set_pipeline(match (mode, two_sided) {
                                (DrawMode::Depth, _) => &self.pipeline_depth,
                                (DrawMode::Color, true) => &self.pipeline_two_sided,
                                (DrawMode::Color, false) => &self.pipeline_culled,
                            });
                            current = Some(two_sided);
                        }
                        let first = u64::from(group.first_instance) * instance_size;
                        let end = first + u64::from(group.instance_count) * instance_size;
                        pass.set_vertex_buffer(0, mesh.vertices.slice(..));
                        pass.set_vertex_buffer(1, instance_buffer.slice(first..end));
                        pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
                        pass.draw_indexed(0..mesh.index_count, 0, 0..group.instance_count);
                        stats.draw_calls += 1;
                        stats.triangles +=
                            u64::from(mesh.index_count / 3) * u64::from(group.instance_count);
                    }
                    if sphere_count > 0 {
                        pass.set_pipeline(match mode {
                            DrawMode::Color => &self.pipeline_sphere,
                            DrawMode::Depth => &self.pipeline_sphere_depth,
                        });
                        pass.set_vertex_buffer(0, sphere_buffer.slice(..));
                        pass.draw(0..6, 0..sphere_count);
                        stats.draw_calls += 1;
                        stats.triangles += 2 * u64::from(sphere_count);
                    }
                }
                // wgpu's GL backend resolves MSAA at the end of the pass with
                // a framebuffer blit that honours the current scissor: reset
                // it to the whole page, or only the last view is resolved.
                pass.set_scissor_rect(0, 0, page.width, page.height);
            }
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &page.color,
                    mip_level: 0,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &page.readback,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(padded_stride(page.width, 4) as u32),
                        rows_per_image: Some(page.height),
                    },
                },
                wgpu::Extent3d {
                    width: page.width,
                    height: page.height,
                    depth_or_array_layers: 1,
                },
            );
        }
        let submission = self.queue.submit([encoder.finish()]);
        drop(meshes);
        let validation = pollster::block_on(validation_scope.pop());
        let oom = pollster::block_on(oom_scope.pop());
        if let Some(error) = validation.or(oom) {
            return Err(RenderError::Gpu {
                what: "encoding and submitting the frame",
                detail: error.to_string(),
            });
        }
        let (sender, receiver) = mpsc::channel();
        for (i, page) in views.pages.iter().enumerate() {
            let sender = sender.clone();
            page.readback
                .slice(..)
                .map_async(wgpu::MapMode::Read, move |result| {
                    let _ = sender.send((i, result));
                });
        }
        drop(sender);
        let submitted = Instant::now();
        stats.encode_submit = submitted - start;

        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(submission),
                timeout: Some(GPU_TIMEOUT),
            })
            .map_err(|e| RenderError::Gpu {
                what: "waiting for the frame",
                detail: e.to_string(),
            })?;
        // The map callbacks run inside some thread's poll; ours has
        // returned, so they have run or are running.
        let mut mapped = vec![false; views.pages.len()];
        let mut failure = None;
        for _ in 0..views.pages.len() {
            match receiver.recv_timeout(GPU_TIMEOUT) {
                Ok((i, Ok(()))) => mapped[i] = true,
                Ok((i, Err(e))) => {
                    failure.get_or_insert((i, e.to_string()));
                }
                Err(e) => {
                    failure.get_or_insert((0, format!("no map callback: {e}")));
                    break;
                }
            }
        }
        let waited = Instant::now();
        stats.gpu_wait = waited - submitted;

        // Copy each view's rows out of its page (a row-by-row memcpy into
        // the frame's own 256-byte-aligned layout).
        let mut copy_error = None;
        let Views {
            pages, views: list, ..
        } = views;
        for (page_index, page) in pages.iter().enumerate() {
            if !mapped[page_index] {
                continue;
            }
            let page_stride = padded_stride(page.width, 4);
            match page.readback.slice(..).get_mapped_range() {
                Ok(range) => {
                    if let Some(inspect) = inspect.as_mut() {
                        for (i, view) in list.iter().enumerate() {
                            if view.page != page_index {
                                continue;
                            }
                            let (w, h) = (view.camera.width, view.camera.height);
                            let start = view.row as usize * page_stride;
                            let end = start + h as usize * page_stride;
                            let view = RgbaView::new(w, h, page_stride, &range[start..end])
                                .expect("views have non-zero sizes and whole padded rows");
                            inspect(ViewId(i), view);
                        }
                        drop(range);
                        page.readback.unmap();
                        continue;
                    }
                    for view in list.iter_mut().filter(|v| v.page == page_index) {
                        let frame_stride = view.frame.stride_bytes();
                        let row_bytes = 4 * view.camera.width as usize;
                        let data = view.frame.data_mut();
                        for r in 0..view.camera.height as usize {
                            let src = (view.row as usize + r) * page_stride;
                            data[r * frame_stride..r * frame_stride + row_bytes]
                                .copy_from_slice(&range[src..src + row_bytes]);
                        }
                    }
                }
                Err(e) => {
                    copy_error.get_or_insert((page_index, e.to_string()));
                }
            }
            page.readback.unmap();
        }
        stats.readback_copy = waited.elapsed();
        if let Some((page, detail)) = failure.or(copy_error) {
            let names: Vec<&str> = list
                .iter()
                .filter(|v| v.page == page)
                .map(|v| v.name.as_str())
                .collect();
            return Err(RenderError::ReadBack {
                view: names.join(", "),
                detail,
            });
        }
        Ok(stats)
    }
}

/// Makes sure `buffer` holds at least `bytes` (grown to a power of two).
fn grow_buffer(
    device: &wgpu::Device,
    buffer: &mut Option<wgpu::Buffer>,
    capacity: &mut usize,
    bytes: usize,
    label: &'static str,
) {
    if buffer.is_none() || bytes > *capacity {
        let size = bytes.next_power_of_two().max(4096);
        *buffer = Some(device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        }));
        *capacity = size;
    }
}

/// Creates a WGSL module inside a validation error scope.
fn compile_wgsl(
    device: &wgpu::Device,
    name: &str,
    source: &str,
) -> Result<wgpu::ShaderModule, RenderError> {
    let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(source.into()),
    });
    match pollster::block_on(scope.pop()) {
        None => Ok(module),
        Some(error) => Err(RenderError::Shader {
            name: name.to_owned(),
            detail: error.to_string(),
        }),
    }
}

#[allow(clippy::too_many_arguments)]
fn make_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
    label: &str,
    cull_mode: Option<wgpu::Face>,
    fragment_entry: &str,
    format: wgpu::TextureFormat,
    sample_count: u32,
) -> wgpu::RenderPipeline {
    let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    let instance_attributes = wgpu::vertex_attr_array![
        2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4
    ];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<GpuVertex>() as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &vertex_attributes,
                }),
                Some(wgpu::VertexBufferLayout {
                    array_stride: std::mem::size_of::<GpuInstance>() as u64,
                    step_mode: wgpu::VertexStepMode::Instance,
                    attributes: &instance_attributes,
                }),
            ],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode,
            ..Default::default()
        },
        depth_stencil: Some(depth_test()),
        multisample: multisampling(sample_count),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(fragment_entry),
            compilation_options: Default::default(),
            targets: &[Some(format.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// Depth test and write, nearest wins: what both pipelines use.
fn depth_test() -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: DEPTH_FORMAT,
        depth_write_enabled: Some(true),
        depth_compare: Some(wgpu::CompareFunction::Less),
        stencil: Default::default(),
        bias: Default::default(),
    }
}

/// `sample_count` samples per pixel, all of them written.
fn multisampling(sample_count: u32) -> wgpu::MultisampleState {
    wgpu::MultisampleState {
        count: sample_count,
        mask: !0,
        alpha_to_coverage_enabled: false,
    }
}

/// The exact-sphere pipeline: six vertices per instance, no vertex buffer
/// but the instances, no culling, depth from the fragment shader.
#[allow(clippy::too_many_arguments)]
fn make_sphere_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
    label: &str,
    fragment_entry: &str,
    format: wgpu::TextureFormat,
    sample_count: u32,
    blend: Option<wgpu::BlendState>,
) -> wgpu::RenderPipeline {
    let attributes = wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4];
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_sphere"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<GpuSphere>() as u64,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: &attributes,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            cull_mode: None,
            ..Default::default()
        },
        depth_stencil: Some(depth_test()),
        multisample: multisampling(sample_count),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some(fragment_entry),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
