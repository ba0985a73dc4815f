//! The second stage, once per [`super::Renderer`]: the scene shader
//! (`shaders/scene.wgsl`), the view bind group layout, and the pipelines
//! that draw triangle meshes (culled, two-sided, depth, segmentation),
//! exact spheres and exact patterns (colour, depth, segmentation), and,
//! built when the first textured mesh is uploaded, textured meshes'.

use std::sync::OnceLock;

use super::super::mesh::GpuVertex;
use super::super::scene::{GpuInstance, GpuLens, GpuPattern, GpuSphere, GpuView};
use super::super::target::{DEPTH_FORMAT, LINEAR_DEPTH_FORMAT};
use super::super::{COLOR_FORMAT, RenderError};
use super::DrawMode;

/// The scene shader (`shaders/scene.wgsl`).
const SCENE_WGSL: &str = include_str!("../../../shaders/scene.wgsl");
/// The lens pass (`shaders/lens.wgsl`).
const LENS_WGSL: &str = include_str!("../../../shaders/lens.wgsl");

/// The view bind group layout and every pipeline of the scene shader.
#[derive(Debug)]
pub(super) struct Pipelines {
    /// One uniform buffer per view ([`GpuView`]), binding 0.
    pub(super) layout: wgpu::BindGroupLayout,
    culled: wgpu::RenderPipeline,
    two_sided: wgpu::RenderPipeline,
    depth: wgpu::RenderPipeline,
    sphere: wgpu::RenderPipeline,
    sphere_depth: wgpu::RenderPipeline,
    pattern: wgpu::RenderPipeline,
    pattern_depth: wgpu::RenderPipeline,
    segment: wgpu::RenderPipeline,
    sphere_segment: wgpu::RenderPipeline,
    pattern_segment: wgpu::RenderPipeline,
    /// The background and far depth over a view's scissor, single-sampled:
    /// what a page drawn without a clear gets in its read windows.
    pub(super) background: wgpu::RenderPipeline,
    /// The lens pass's bind group layout: the source image, its sampler,
    /// the [`GpuLens`] uniform.
    pub(super) lens_layout: wgpu::BindGroupLayout,
    /// The bilinear sampler of the source image.
    pub(super) lens_sampler: wgpu::Sampler,
    /// The lens pass, drawn into a distorted view's rectangle of its page.
    pub(super) lens: wgpu::RenderPipeline,
    /// A textured mesh's bind group layout: its image, the sampler, its
    /// texture coordinates' uniform (group 1 of `vs_textured`).
    pub(super) texture_layout: wgpu::BindGroupLayout,
    /// Trilinear through the mipmaps, clamped at the image's edges (the
    /// shader's `fs_textured` adds the anisotropy).
    pub(super) texture_sampler: wgpu::Sampler,
    /// Textured meshes' colour pipelines, culled and two-sided: built with
    /// the first textured mesh ([`Pipelines::build_textured`]), so that a
    /// scene without textures pays nothing for them.
    textured: OnceLock<[wgpu::RenderPipeline; 2]>,
    /// What [`Pipelines::build_textured`] builds them from.
    shader: wgpu::ShaderModule,
    sample_count: u32,
}

impl Pipelines {
    /// Compiles the scene shader and builds the pipelines, colour ones with
    /// `sample_count` samples per pixel (depth and segmentation ones with
    /// 1); a pipeline
    /// that fails validation is a [`RenderError::Shader`].
    pub(super) fn new(device: &wgpu::Device, sample_count: u32) -> Result<Self, RenderError> {
        let shader = compile_wgsl(device, "scene.wgsl", SCENE_WGSL)?;
        let lens_shader = compile_wgsl(device, "lens.wgsl", LENS_WGSL)?;
        let layout = view_layout(device);
        let lens_layout = lens_layout(device);
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("servocell scene"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mesh = |label, cull_mode, fragment, format, samples| {
            make_pipeline(
                device,
                (&pipeline_layout, &shader),
                label,
                cull_mode,
                ("vs_main", fragment),
                format,
                samples,
            )
        };
        let sphere_attributes = wgpu::vertex_attr_array![0 => Float32x4, 1 => Float32x4];
        let spheres = QuadDraw {
            vertex_entry: "vs_sphere",
            attributes: &sphere_attributes,
            stride: std::mem::size_of::<GpuSphere>() as u64,
            cull_mode: None,
        };
        let pattern_attributes = wgpu::vertex_attr_array![
            0 => Float32x4, 1 => Float32x4, 2 => Float32x4, 3 => Float32x4,
            4 => Float32x4, 5 => Float32x4, 6 => Float32x4, 7 => Uint32x4
        ];
        // Culled: a pattern is seen from its front (+z) only.
        let patterns = QuadDraw {
            vertex_entry: "vs_pattern",
            attributes: &pattern_attributes,
            stride: std::mem::size_of::<GpuPattern>() as u64,
            cull_mode: Some(wgpu::Face::Back),
        };
        let quad = |draw: &QuadDraw<'_>, (label, fragment_entry), target, blend| {
            make_quad_pipeline(
                device,
                (&pipeline_layout, &shader),
                draw,
                (label, fragment_entry),
                target,
                blend,
            )
        };
        let blended = Some(wgpu::BlendState::PREMULTIPLIED_ALPHA_BLENDING);
        // Built in this order (the fields' initialisers run as written).
        let pipelines = Self {
            culled: mesh(
                "servocell culled",
                Some(wgpu::Face::Back),
                "fs_main",
                COLOR_FORMAT,
                sample_count,
            ),
            two_sided: mesh(
                "servocell two-sided",
                None,
                "fs_main",
                COLOR_FORMAT,
                sample_count,
            ),
            depth: mesh("servocell depth", None, "fs_depth", LINEAR_DEPTH_FORMAT, 1),
            sphere: quad(
                &spheres,
                ("servocell spheres", "fs_sphere"),
                (COLOR_FORMAT, sample_count),
                blended,
            ),
            sphere_depth: quad(
                &spheres,
                ("servocell sphere depth", "fs_sphere_depth"),
                (LINEAR_DEPTH_FORMAT, 1),
                None,
            ),
            pattern: quad(
                &patterns,
                ("servocell patterns", "fs_pattern"),
                (COLOR_FORMAT, sample_count),
                blended,
            ),
            pattern_depth: quad(
                &patterns,
                ("servocell pattern depth", "fs_pattern_depth"),
                (LINEAR_DEPTH_FORMAT, 1),
                None,
            ),
            segment: mesh("servocell segment", None, "fs_main", LINEAR_DEPTH_FORMAT, 1),
            sphere_segment: quad(
                &spheres,
                ("servocell sphere segment", "fs_sphere_segment"),
                (LINEAR_DEPTH_FORMAT, 1),
                None,
            ),
            pattern_segment: quad(
                &patterns,
                ("servocell pattern segment", "fs_pattern_segment"),
                (LINEAR_DEPTH_FORMAT, 1),
                None,
            ),
            background: make_background_pipeline(device, &pipeline_layout, &shader),
            lens: make_lens_pipeline(device, &lens_layout, &lens_shader, sample_count),
            lens_sampler: device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("servocell lens source"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                ..Default::default()
            }),
            lens_layout,
            layout,
            texture_layout: texture_layout(device),
            texture_sampler: device.create_sampler(&wgpu::SamplerDescriptor {
                label: Some("servocell textures"),
                mag_filter: wgpu::FilterMode::Linear,
                min_filter: wgpu::FilterMode::Linear,
                mipmap_filter: wgpu::MipmapFilterMode::Linear,
                ..Default::default()
            }),
            textured: OnceLock::new(),
            shader,
            sample_count,
        };
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Shader {
                name: "scene.wgsl pipelines".into(),
                detail: error.to_string(),
            });
        }
        Ok(pipelines)
    }

    /// The pipeline for triangle meshes: depth and segmentation ones all
    /// two-sided, colour ones culled unless the mesh is `two_sided`.
    pub(super) fn mesh(&self, mode: DrawMode, two_sided: bool) -> &wgpu::RenderPipeline {
        match (mode, two_sided) {
            (DrawMode::Depth, _) => &self.depth,
            (DrawMode::Segment, _) => &self.segment,
            (DrawMode::Color, true) => &self.two_sided,
            (DrawMode::Color, false) => &self.culled,
        }
    }

    /// Builds the textured meshes' pipelines unless they are built; a
    /// pipeline that fails validation is a [`RenderError::Shader`].
    pub(super) fn build_textured(&self, device: &wgpu::Device) -> Result<(), RenderError> {
        if self.textured.get().is_some() {
            return Ok(());
        }
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("servocell textured"),
            bind_group_layouts: &[Some(&self.layout), Some(&self.texture_layout)],
            immediate_size: 0,
        });
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let textured = |label, cull_mode| {
            make_pipeline(
                device,
                (&pipeline_layout, &self.shader),
                label,
                cull_mode,
                ("vs_textured", "fs_textured"),
                COLOR_FORMAT,
                self.sample_count,
            )
        };
        let pipelines = [
            textured("servocell textured culled", Some(wgpu::Face::Back)),
            textured("servocell textured two-sided", None),
        ];
        if let Some(error) = pollster::block_on(scope.pop()) {
            return Err(RenderError::Shader {
                name: "scene.wgsl textured pipelines".into(),
                detail: error.to_string(),
            });
        }
        // Another thread may have built them meanwhile: either is fine.
        let _ = self.textured.set(pipelines);
        Ok(())
    }

    /// The colour pipeline of a textured mesh, once
    /// [`Pipelines::build_textured`] has built it.
    pub(super) fn textured(&self, two_sided: bool) -> Option<&wgpu::RenderPipeline> {
        self.textured.get().map(|[culled, both]| match two_sided {
            true => both,
            false => culled,
        })
    }

    /// The pipeline for exact spheres.
    pub(super) fn sphere(&self, mode: DrawMode) -> &wgpu::RenderPipeline {
        match mode {
            DrawMode::Color => &self.sphere,
            DrawMode::Depth => &self.sphere_depth,
            DrawMode::Segment => &self.sphere_segment,
        }
    }

    /// The pipeline for exact patterns.
    pub(super) fn pattern(&self, mode: DrawMode) -> &wgpu::RenderPipeline {
        match mode {
            DrawMode::Color => &self.pattern,
            DrawMode::Depth => &self.pattern_depth,
            DrawMode::Segment => &self.pattern_segment,
        }
    }
}

/// Creates a WGSL module inside a validation error scope.
pub(super) fn compile_wgsl(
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

/// The bind group layout of a view: its [`GpuView`] uniform at binding 0,
/// seen by both shader stages.
fn view_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
    })
}

/// A textured mesh's bind group layout: its image (binding 0), the sampler
/// (1), its texture coordinates (2, a vec4 uniform seen by the vertex
/// stage).
fn texture_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let [image, sampler] = image_and_sampler_entries();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("servocell texture"),
        entries: &[
            image,
            sampler,
            uniform_entry(wgpu::ShaderStages::VERTEX, std::mem::size_of::<[f32; 4]>()),
        ],
    })
}

/// A triangle-mesh pipeline: mesh vertices (position, normal) and
/// per-instance transforms and colours, depth-tested; `entries` are the
/// vertex and fragment entry points.
fn make_pipeline(
    device: &wgpu::Device,
    (layout, shader): (&wgpu::PipelineLayout, &wgpu::ShaderModule),
    label: &str,
    cull_mode: Option<wgpu::Face>,
    (vertex_entry, fragment_entry): (&str, &str),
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
            entry_point: Some(vertex_entry),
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

/// What differs between the pipelines that draw six vertices per
/// instance from the instances alone (exact spheres, exact patterns).
struct QuadDraw<'a> {
    vertex_entry: &'a str,
    /// One instance's record as vertex attributes.
    attributes: &'a [wgpu::VertexAttribute],
    stride: u64,
    cull_mode: Option<wgpu::Face>,
}

/// A pipeline of six vertices per instance, no vertex buffer but the
/// instances, depth-tested, its fragments (from `fragment_entry`) into
/// `format` with `sample_count` samples, `blend`ed.
fn make_quad_pipeline(
    device: &wgpu::Device,
    (layout, shader): (&wgpu::PipelineLayout, &wgpu::ShaderModule),
    draw: &QuadDraw<'_>,
    (label, fragment_entry): (&str, &str),
    (format, sample_count): (wgpu::TextureFormat, u32),
    blend: Option<wgpu::BlendState>,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some(label),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some(draw.vertex_entry),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: draw.stride,
                step_mode: wgpu::VertexStepMode::Instance,
                attributes: draw.attributes,
            })],
        },
        primitive: wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: draw.cull_mode,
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

/// The lens pass's bind group layout: the source image (filterable), its
/// sampler and the [`GpuLens`] uniform, all for the fragment stage.
fn lens_layout(device: &wgpu::Device) -> wgpu::BindGroupLayout {
    let [image, sampler] = image_and_sampler_entries();
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("servocell lens"),
        entries: &[
            image,
            sampler,
            uniform_entry(wgpu::ShaderStages::FRAGMENT, std::mem::size_of::<GpuLens>()),
        ],
    })
}

/// Bindings 0 and 1 of a layout that samples an image: a filterable 2D
/// texture and its filtering sampler, for the fragment stage.
fn image_and_sampler_entries() -> [wgpu::BindGroupLayoutEntry; 2] {
    let fragment = wgpu::ShaderStages::FRAGMENT;
    [
        wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: fragment,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: true },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        },
        wgpu::BindGroupLayoutEntry {
            binding: 1,
            visibility: fragment,
            ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
            count: None,
        },
    ]
}

/// Binding 2: a uniform buffer of `size` bytes seen by `visibility`.
fn uniform_entry(visibility: wgpu::ShaderStages, size: usize) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 2,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: wgpu::BufferSize::new(size as u64),
        },
        count: None,
    }
}

/// The background pass of a view ([`Pipelines::background`]): one
/// triangle over the viewport writing the background colour and depth 1
/// whatever was there (depth compare Always), no vertex buffer.
fn make_background_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::PipelineLayout,
    shader: &wgpu::ShaderModule,
) -> wgpu::RenderPipeline {
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("servocell background"),
        layout: Some(layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_background"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            depth_compare: Some(wgpu::CompareFunction::Always),
            ..depth_test()
        }),
        multisample: multisampling(1),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_background"),
            compilation_options: Default::default(),
            targets: &[Some(COLOR_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The lens pass: one full-viewport triangle, no vertex buffer, into the
/// page's colour attachment (its samples and depth attachment, which it
/// neither tests nor writes).
fn make_lens_pipeline(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    shader: &wgpu::ShaderModule,
    sample_count: u32,
) -> wgpu::RenderPipeline {
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("servocell lens"),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("servocell lens"),
        layout: Some(&pipeline_layout),
        vertex: wgpu::VertexState {
            module: shader,
            entry_point: Some("vs_fullscreen"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(false),
            depth_compare: Some(wgpu::CompareFunction::Always),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: multisampling(sample_count),
        fragment: Some(wgpu::FragmentState {
            module: shader,
            entry_point: Some("fs_lens"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: None,
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}
