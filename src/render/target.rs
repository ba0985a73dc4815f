//! Render targets and read-back: the per-camera GPU textures and buffers
//! ([`Views`]), and the CPU images they are read back into ([`Frame`],
//! [`DepthFrame`]).

use image::RgbaImage;

use super::projection::RenderCamera;
use super::scene::{GpuInstance, GpuPattern, GpuSphere};
use super::{ROW_ALIGNMENT_BYTES, RenderError};
use crate::camera::PinholeCamera;
use crate::image::PixelWindow;

/// What the next renders draw and read back of a view, like an industrial
/// camera's area of interest ([`Views::set_readout`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Readout {
    /// The whole image (the default).
    #[default]
    Full,
    /// Only this window of the image (clamped to it; a distorted camera
    /// reads its whole image). The window's pixels are bit-identical to the
    /// same pixels of a full render; the frame's other pixels keep what it
    /// held before.
    Window(PixelWindow),
    /// Nothing: the view is not drawn and its frame is left as it was.
    Skip,
}

/// The depth-buffer format.
pub(crate) const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// The linear-depth read-back format: the f32 depth's bits packed into
/// RGBA8 (R = least significant byte), because float colour targets are
/// not renderable on the GL backend.
pub(crate) const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

/// Bytes per row of a read-back of `width` pixels of `bytes_per_pixel`:
/// the next multiple of 256.
pub(crate) fn padded_stride(width: u32, bytes_per_pixel: usize) -> usize {
    (width as usize * bytes_per_pixel).div_ceil(ROW_ALIGNMENT_BYTES) * ROW_ALIGNMENT_BYTES
}

/// A rendered RGBA8 image as read back from the GPU: rows `stride_bytes`
/// apart (a multiple of 256), each holding `4 * width` bytes of pixels
/// (R, G, B, A) and then padding. Pixel (u, v) is at byte
/// `v * stride_bytes + 4 * u`. The vision stage borrows it in place through
/// [`Frame::rgba_view`] / [`Frame::data`]; nothing is un-padded or copied.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    width: u32,
    height: u32,
    stride_bytes: usize,
    data: Vec<u8>,
}

impl Frame {
    /// A black, transparent `width`×`height` frame with rows padded to 256 bytes.
    pub fn new(width: u32, height: u32) -> Self {
        let stride_bytes = padded_stride(width, 4);
        Self {
            width,
            height,
            stride_bytes,
            data: vec![0; stride_bytes * height as usize],
        }
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Bytes from one row to the next: `4 · width` rounded up to 256.
    pub fn stride_bytes(&self) -> usize {
        self.stride_bytes
    }

    /// All `stride_bytes · height` bytes, padding included.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// All bytes, mutably (padding included).
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The frame as the detector reads it, in place (padded rows and all).
    ///
    /// # Errors
    /// Only for a frame with a zero dimension.
    pub fn rgba_view(&self) -> Result<crate::image::RgbaView<'_>, crate::image::ImageError> {
        crate::image::RgbaView::new(self.width, self.height, self.stride_bytes, &self.data)
    }

    /// Row `v`'s pixels, `4 · width` bytes, without padding.
    pub fn row(&self, v: u32) -> &[u8] {
        let start = v as usize * self.stride_bytes;
        &self.data[start..start + 4 * self.width as usize]
    }

    /// The rows top to bottom, each `4 · width` bytes without padding.
    pub fn rows(&self) -> impl ExactSizeIterator<Item = &[u8]> + '_ {
        let row_bytes = 4 * self.width as usize;
        self.data
            .chunks_exact(self.stride_bytes)
            .map(move |row| &row[..row_bytes])
    }

    /// Pixel (u, v) as RGBA. Panics outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> [u8; 4] {
        assert!(
            u < self.width && v < self.height,
            "pixel ({u}, {v}) outside {}x{}",
            self.width,
            self.height
        );
        let i = v as usize * self.stride_bytes + 4 * u as usize;
        [
            self.data[i],
            self.data[i + 1],
            self.data[i + 2],
            self.data[i + 3],
        ]
    }

    /// Makes this frame a copy of `other`, in its own buffer when that is
    /// large enough (no allocation then).
    pub fn copy_from(&mut self, other: &Frame) {
        self.width = other.width;
        self.height = other.height;
        self.stride_bytes = other.stride_bytes;
        self.data.clone_from(&other.data);
    }

    /// The pixels, rows one after the other with no padding: the frame's
    /// own bytes when its rows have none (a width of a multiple of 64
    /// pixels), else a copy.
    pub fn packed_pixels(&self) -> std::borrow::Cow<'_, [u8]> {
        let row_bytes = 4 * self.width as usize;
        if row_bytes == self.stride_bytes {
            std::borrow::Cow::Borrowed(&self.data[..row_bytes * self.height as usize])
        } else {
            std::borrow::Cow::Owned(self.rows().flatten().copied().collect())
        }
    }

    /// The frame un-padded into an image (one copy).
    pub fn to_rgba_image(&self) -> RgbaImage {
        RgbaImage::from_raw(self.width, self.height, self.packed_pixels().into_owned())
            .expect("rows hold exactly width * height pixels")
    }

    /// A padded frame holding `image`'s pixels.
    pub fn from_rgba_image(image: &RgbaImage) -> Self {
        let mut frame = Self::new(image.width(), image.height());
        let row_bytes = 4 * image.width() as usize;
        if row_bytes > 0 {
            for (dst, src) in frame
                .data
                .chunks_exact_mut(frame.stride_bytes)
                .zip(image.as_raw().chunks_exact(row_bytes))
            {
                dst[..row_bytes].copy_from_slice(src);
            }
        }
        frame
    }

    /// Resizes (and zeroes) the buffer if the size changed.
    fn ensure_size(&mut self, width: u32, height: u32) {
        if self.width != width || self.height != height {
            *self = Self::new(width, height);
        }
    }
}

/// Metric depth along the optical axis (camera-frame Z), metres, one f32
/// per pixel, rows not padded. 0 where nothing was drawn. Rendered without
/// anti-aliasing: each value is the depth at the pixel's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct DepthFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width · height` depths, row-major.
    pub data: Vec<f32>,
}

impl DepthFrame {
    /// The depth at pixel (u, v), or `None` where nothing was drawn.
    pub fn depth(&self, u: u32, v: u32) -> Option<f32> {
        assert!(u < self.width && v < self.height);
        let z = self.data[v as usize * self.width as usize + u as usize];
        (z > 0.0).then_some(z)
    }
}

/// Which scene instance each pixel shows, one per pixel, rows not padded:
/// 0 where nothing was drawn, `k + 1` for [`InstanceId`]`(k)` (as
/// PyBullet's `getCameraImage` segmentation mask, whose background is
/// −1). Drawn with the depth image's geometry: a pixel shows the instance
/// whose surface its centre sees first, the pixels [`DepthFrame`] has a
/// depth at.
///
/// [`InstanceId`]: super::InstanceId
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SegmentationFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width · height` labels, row-major.
    pub data: Vec<u32>,
}

impl SegmentationFrame {
    /// The instance at pixel (u, v), or `None` where nothing was drawn.
    pub fn instance(&self, u: u32, v: u32) -> Option<super::InstanceId> {
        assert!(u < self.width && v < self.height);
        let label = self.data[v as usize * self.width as usize + u as usize];
        label.checked_sub(1).map(|k| super::InstanceId(k as usize))
    }
}

/// The index of a view in its [`Views`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ViewId(pub usize);

/// One atlas page: colour (and MSAA) and depth textures holding several
/// views stacked vertically, and the read-back buffer of the whole page.
/// Drawing all views of a page in one render pass, with one clear, one copy
/// and one map, is about a fifth cheaper on llvmpipe than a pass per view.
#[derive(Debug)]
pub(crate) struct GpuTarget {
    pub width: u32,
    pub height: u32,
    /// The multisampled colour attachment (absent without MSAA).
    pub msaa_color: Option<wgpu::TextureView>,
    /// The single-sampled colour image (the MSAA resolve target).
    pub color: wgpu::Texture,
    pub color_view: wgpu::TextureView,
    pub depth_view: wgpu::TextureView,
    pub readback: wgpu::Buffer,
    /// The bytes of `readback` the current render copies into, set by
    /// [`Views::plan_readback`] (`None`: nothing on the page is read).
    pub readback_range: Option<std::ops::Range<u64>>,
}

impl GpuTarget {
    pub(crate) fn new(
        device: &wgpu::Device,
        sample_count: u32,
        width: u32,
        height: u32,
        color_format: wgpu::TextureFormat,
    ) -> Self {
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let texture = |label, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let msaa_color = (sample_count > 1).then(|| {
            texture(
                "servocell msaa colour",
                color_format,
                sample_count,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
            )
            .create_view(&Default::default())
        });
        let color = texture(
            "servocell colour",
            color_format,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
        );
        let depth = texture(
            "servocell depth",
            DEPTH_FORMAT,
            sample_count,
            wgpu::TextureUsages::RENDER_ATTACHMENT,
        );
        let readback = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("servocell read-back"),
            size: (padded_stride(width, 4) * height as usize) as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            width,
            height,
            msaa_color,
            color_view: color.create_view(&Default::default()),
            color,
            depth_view: depth.create_view(&Default::default()),
            readback,
            readback_range: None,
        }
    }
}

/// The undistorted source of a distorted view: drawn first into its own
/// textures with [`RenderCamera::lens_source`], then remapped by the lens
/// pass into the view's rectangle of its page.
#[derive(Debug)]
pub(crate) struct LensTarget {
    /// The pinhole camera the source is drawn with.
    pub source: RenderCamera,
    pub msaa_color: Option<wgpu::TextureView>,
    pub color_view: wgpu::TextureView,
    pub depth_view: wgpu::TextureView,
    /// The [`super::scene::GpuLens`] uniform.
    pub uniform: wgpu::Buffer,
    /// Source image, sampler, uniform.
    pub bind_group: wgpu::BindGroup,
}

/// One camera of a [`Views`] set.
#[derive(Debug)]
pub(crate) struct View {
    pub name: String,
    pub camera: RenderCamera,
    /// For a distorted camera: its undistorted source (the view's uniform
    /// then holds the source camera's).
    pub lens: Option<LensTarget>,
    pub frame: Frame,
    pub uniform: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
    /// The atlas page holding this view, and the view's first row there.
    pub page: usize,
    pub row: u32,
    /// What the next render draws and reads of it.
    pub readout: Readout,
}

impl View {
    /// The rectangle of the view's image the next render draws and reads
    /// back (`None`: none of it).
    pub(crate) fn read_window(&self) -> Option<PixelWindow> {
        let (w, h) = (self.camera.width, self.camera.height);
        match self.readout {
            Readout::Skip => None,
            Readout::Window(window) if self.lens.is_none() => window.clamped(w, h),
            Readout::Full | Readout::Window(_) => Some(PixelWindow::whole(w, h)),
        }
    }
}

/// A draw batch: consecutive instances of one mesh.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DrawGroup {
    pub mesh: usize,
    pub first_instance: u32,
    pub instance_count: u32,
}

/// A set of named cameras rendered together, each with its own resolution
/// and last read-back [`Frame`]. Made by
/// [`super::Renderer::create_views`]; one per thread that renders (the
/// renderer itself is shared). The views are drawn into atlas pages (views
/// stacked vertically) in one submission; reusing the set frame after
/// frame allocates nothing.
#[derive(Debug)]
pub struct Views {
    pub(crate) device: wgpu::Device,
    pub(crate) layout: wgpu::BindGroupLayout,
    pub(crate) lens_layout: wgpu::BindGroupLayout,
    pub(crate) lens_sampler: wgpu::Sampler,
    pub(crate) sample_count: u32,
    pub(crate) color_format: wgpu::TextureFormat,
    pub(crate) views: Vec<View>,
    /// Atlas pages; rebuilt at the next render when `pages_dirty`.
    pub(crate) pages: Vec<GpuTarget>,
    pub(crate) pages_dirty: bool,
    pub(crate) instance_buffer: Option<wgpu::Buffer>,
    pub(crate) instance_capacity: usize,
    pub(crate) scratch: Vec<GpuInstance>,
    pub(crate) sphere_buffer: Option<wgpu::Buffer>,
    pub(crate) sphere_capacity: usize,
    pub(crate) spheres: Vec<GpuSphere>,
    pub(crate) pattern_buffer: Option<wgpu::Buffer>,
    pub(crate) pattern_capacity: usize,
    pub(crate) patterns: Vec<GpuPattern>,
    pub(crate) order: Vec<usize>,
    pub(crate) groups: Vec<DrawGroup>,
    /// Per view (in `views` order), the range of `groups` it draws.
    pub(crate) view_groups: Vec<std::ops::Range<usize>>,
}

impl Views {
    pub(crate) fn new(
        device: wgpu::Device,
        layouts: (wgpu::BindGroupLayout, wgpu::BindGroupLayout),
        lens_sampler: wgpu::Sampler,
        sample_count: u32,
        color_format: wgpu::TextureFormat,
    ) -> Self {
        Self {
            device,
            layout: layouts.0,
            lens_layout: layouts.1,
            lens_sampler,
            sample_count,
            color_format,
            views: Vec::new(),
            pages: Vec::new(),
            pages_dirty: true,
            instance_buffer: None,
            instance_capacity: 0,
            scratch: Vec::new(),
            sphere_buffer: None,
            sphere_capacity: 0,
            spheres: Vec::new(),
            pattern_buffer: None,
            pattern_capacity: 0,
            patterns: Vec::new(),
            order: Vec::new(),
            groups: Vec::new(),
            view_groups: Vec::new(),
        }
    }

    /// Adds a camera named `name` (also the folder of its PNG frames).
    pub fn add(
        &mut self,
        name: impl Into<String>,
        camera: RenderCamera,
    ) -> Result<ViewId, RenderError> {
        let name = name.into();
        super::png::check_view_name(&name)?;
        if self.views.iter().any(|v| v.name == name) {
            return Err(RenderError::DuplicateView { name });
        }
        camera.validate()?;
        let uniform = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("servocell view uniform"),
            size: std::mem::size_of::<super::scene::GpuView>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("servocell view"),
            layout: &self.layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: uniform.as_entire_binding(),
            }],
        });
        let lens = self.lens_target(&camera, None)?;
        self.views.push(View {
            name,
            frame: Frame::new(camera.width, camera.height),
            camera,
            lens,
            uniform,
            bind_group,
            page: 0,
            row: 0,
            readout: Readout::Full,
        });
        self.pages_dirty = true;
        Ok(ViewId(self.views.len() - 1))
    }

    /// The lens target of `camera` (`None` without distortion), reusing
    /// `old`'s textures when the source size is unchanged.
    fn lens_target(
        &self,
        camera: &RenderCamera,
        old: Option<LensTarget>,
    ) -> Result<Option<LensTarget>, RenderError> {
        let Some(source) = camera.lens_source().transpose()? else {
            return Ok(None);
        };
        if let Some(mut old) = old
            && (old.source.width, old.source.height) == (source.width, source.height)
        {
            old.source = source;
            return Ok(Some(old));
        }
        if self.color_format != super::COLOR_FORMAT {
            return Err(RenderError::InvalidCamera {
                name: "distortion",
                value: 0.0,
                reason: "depth images of a distorted camera are not drawn",
            });
        }
        let page = GpuTarget::new(
            &self.device,
            self.sample_count,
            source.width,
            source.height,
            self.color_format,
        );
        let uniform = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("servocell lens uniform"),
            size: std::mem::size_of::<super::scene::GpuLens>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("servocell lens"),
            layout: &self.lens_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&page.color_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.lens_sampler),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: uniform.as_entire_binding(),
                },
            ],
        });
        Ok(Some(LensTarget {
            source,
            msaa_color: page.msaa_color,
            color_view: page.color_view,
            depth_view: page.depth_view,
            uniform,
            bind_group,
        }))
    }

    /// Lays the views out on atlas pages (first fit, top to bottom, each
    /// page at most the device's texture size tall) if anything changed.
    pub(crate) fn ensure_pages(&mut self) {
        if !self.pages_dirty {
            return;
        }
        let max_height = self.device.limits().max_texture_dimension_2d;
        let mut sizes: Vec<(u32, u32)> = Vec::new();
        for view in &mut self.views {
            let (w, h) = (view.camera.width, view.camera.height);
            let last = sizes.len().saturating_sub(1);
            match sizes.last_mut() {
                Some((pw, ph)) if *ph + h <= max_height => {
                    view.page = last;
                    view.row = *ph;
                    *pw = (*pw).max(w);
                    *ph += h;
                }
                _ => {
                    sizes.push((w, h));
                    view.page = sizes.len() - 1;
                    view.row = 0;
                }
            }
        }
        self.pages = sizes
            .iter()
            .map(|&(w, h)| GpuTarget::new(&self.device, self.sample_count, w, h, self.color_format))
            .collect();
        self.pages_dirty = false;
    }

    /// Sets each page's read-back range: the bytes its views' read windows
    /// occupy in the page's read-back buffer (rows the page's padded stride
    /// apart), or none when no view of the page is read.
    pub(crate) fn plan_readback(&mut self) {
        let Self { pages, views, .. } = self;
        for (index, page) in pages.iter_mut().enumerate() {
            let stride = padded_stride(page.width, 4) as u64;
            page.readback_range = views
                .iter()
                .filter(|view| view.page == index)
                .filter_map(|view| {
                    let window = view.read_window()?;
                    let first_row = u64::from(view.row + window.v0);
                    let start = first_row * stride + 4 * u64::from(window.u0);
                    let end = (first_row + u64::from(window.height) - 1) * stride
                        + 4 * u64::from(window.u0 + window.width);
                    Some(start..end)
                })
                .reduce(|a, b| a.start.min(b.start)..a.end.max(b.end))
                // Mapped ranges start and end on the map alignment.
                .map(|range| {
                    let align = wgpu::MAP_ALIGNMENT;
                    let end = range.end.div_ceil(align) * align;
                    (range.start / align * align)..end.min(page.readback.size())
                });
        }
    }

    /// What the next renders draw and read back of the view `id` (until
    /// changed; [`Readout::Full`] when a view is added).
    pub fn set_readout(&mut self, id: ViewId, readout: Readout) {
        self.views[id.0].readout = readout;
    }

    /// The view's readout.
    pub fn readout(&self, id: ViewId) -> Readout {
        self.views[id.0].readout
    }

    /// The rectangle of the view's image its readout draws and reads back
    /// (the window clamped to the image, or all of it for a distorted
    /// camera; `None`: none of it).
    pub fn read_window(&self, id: ViewId) -> Option<PixelWindow> {
        self.views[id.0].read_window()
    }

    /// The number of views.
    pub fn len(&self) -> usize {
        self.views.len()
    }

    /// Whether there are no views.
    pub fn is_empty(&self) -> bool {
        self.views.is_empty()
    }

    /// The ids of all views, in order.
    pub fn ids(&self) -> impl Iterator<Item = ViewId> + use<> {
        (0..self.views.len()).map(ViewId)
    }

    /// The view called `name`.
    pub fn find(&self, name: &str) -> Option<ViewId> {
        self.views.iter().position(|v| v.name == name).map(ViewId)
    }

    /// A view's name.
    pub fn name(&self, id: ViewId) -> &str {
        &self.views[id.0].name
    }

    /// A view's camera.
    pub fn camera(&self, id: ViewId) -> &RenderCamera {
        &self.views[id.0].camera
    }

    /// Moves or re-calibrates a view's camera (cheap: same resolution and
    /// GPU targets). For a wrist camera, call this every frame.
    pub fn set_camera(&mut self, id: ViewId, camera: PinholeCamera) -> Result<(), RenderError> {
        let mut render_camera = self.views[id.0].camera;
        render_camera.camera = camera;
        self.set_render_camera(id, render_camera)
    }

    /// Replaces a view's camera, resolution and depth range; the GPU
    /// targets are reallocated (at the next render) only if the resolution
    /// changed.
    pub fn set_render_camera(
        &mut self,
        id: ViewId,
        camera: RenderCamera,
    ) -> Result<(), RenderError> {
        camera.validate()?;
        let old = self.views[id.0].lens.take();
        let lens = self.lens_target(&camera, old)?;
        let view = &mut self.views[id.0];
        view.lens = lens;
        if (view.camera.width, view.camera.height) != (camera.width, camera.height) {
            view.frame.ensure_size(camera.width, camera.height);
            self.pages_dirty = true;
        }
        view.camera = camera;
        Ok(())
    }

    /// The frame last rendered for a view (black before the first render).
    pub fn frame(&self, id: ViewId) -> &Frame {
        &self.views[id.0].frame
    }

    /// Takes a view's last frame out (e.g. to send it to another thread),
    /// leaving a fresh buffer of the same size in its place.
    pub fn take_frame(&mut self, id: ViewId) -> Frame {
        let view = &mut self.views[id.0];
        let fresh = Frame::new(view.frame.width, view.frame.height);
        std::mem::replace(&mut view.frame, fresh)
    }

    /// Takes a view's last frame out and puts `spare` (a frame taken
    /// earlier, done with) in its place for the next render, so a loop
    /// reuses its buffers; a spare of another size is dropped and a fresh
    /// buffer used instead.
    pub fn swap_frame(&mut self, id: ViewId, spare: Frame) -> Frame {
        let view = &mut self.views[id.0];
        let next = if (spare.width, spare.height) == (view.frame.width, view.frame.height) {
            spare
        } else {
            Frame::new(view.frame.width, view.frame.height)
        };
        std::mem::replace(&mut view.frame, next)
    }

    /// Writes every view's last frame to `dir/frames/<name>/<index>.png`
    /// (six digits), atomically; returns the paths written.
    pub fn save_pngs(
        &self,
        dir: impl AsRef<std::path::Path>,
        frame_index: u64,
    ) -> Result<Vec<std::path::PathBuf>, RenderError> {
        self.views
            .iter()
            .map(|v| super::png::save_frame_png(dir.as_ref(), &v.name, frame_index, &v.frame))
            .collect()
    }
}
