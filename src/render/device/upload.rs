//! The upload stage: a mesh's vertex and index buffers (once per mesh);
//! every frame, the scene's instances batched into draw groups and
//! written, with each view's uniforms, into the views' buffers.

use wgpu::util::DeviceExt;

use super::super::mesh::{GpuMesh, GpuPatternLook};
use super::super::projection::WindowSight;
use super::super::scene::{GpuInstance, GpuLens, GpuPattern, GpuSphere, GpuView};
use super::super::target::DrawGroup;
use super::super::{DrawInstance, Readout, RenderError, Scene, TextureImage, TriangleMesh, Views};

/// The vertex and index buffers of a (validated) mesh, with its texture's
/// bind group ([`texture_bind_group`]) when it has one.
pub(super) fn mesh_buffers(
    device: &wgpu::Device,
    mesh: &TriangleMesh,
    texture: Option<wgpu::BindGroup>,
) -> GpuMesh {
    let vertices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("servocell mesh vertices"),
        contents: bytemuck::cast_slice(&mesh.gpu_vertices()),
        usage: wgpu::BufferUsages::VERTEX,
    });
    let indices = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("servocell mesh indices"),
        contents: bytemuck::cast_slice(&mesh.indices),
        usage: wgpu::BufferUsages::INDEX,
    });
    GpuMesh {
        vertices,
        indices,
        index_count: mesh.indices.len() as u32,
        bounds: mesh.bounding_sphere(),
        double_sided: mesh.double_sided,
        exact_sphere: mesh.exact_sphere.map(|r| r as f32),
        exact_pattern: mesh.exact_pattern.as_ref().map(GpuPatternLook::new),
        texture,
    }
}

/// A (validated) textured mesh's image in a texture with its whole mipmap
/// chain ([`TextureImage::mipmaps`]), bound with `sampler` and the mesh's
/// texture coordinates ([`TriangleMesh::texture_uv_from_mesh`]) by
/// `layout`.
pub(super) fn texture_bind_group(
    (device, queue): (&wgpu::Device, &wgpu::Queue),
    (layout, sampler): (&wgpu::BindGroupLayout, &wgpu::Sampler),
    mesh: &TriangleMesh,
    image: &TextureImage,
) -> wgpu::BindGroup {
    let levels = image.mipmaps();
    let texture = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("servocell mesh texture"),
        size: wgpu::Extent3d {
            width: image.width,
            height: image.height,
            depth_or_array_layers: 1,
        },
        mip_level_count: levels.len() as u32,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8Unorm,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    for (level, (width, height, texels)) in levels.iter().enumerate() {
        queue.write_texture(
            wgpu::TexelCopyTextureInfo {
                texture: &texture,
                mip_level: level as u32,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            texels,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(4 * width),
                rows_per_image: Some(*height),
            },
            wgpu::Extent3d {
                width: *width,
                height: *height,
                depth_or_array_layers: 1,
            },
        );
    }
    let uv_from_mesh = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("servocell mesh texture coordinates"),
        contents: bytemuck::cast_slice(&mesh.texture_uv_from_mesh()),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("servocell mesh texture"),
        layout,
        entries: &[
            wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::TextureView(&view),
            },
            wgpu::BindGroupEntry {
                binding: 1,
                resource: wgpu::BindingResource::Sampler(sampler),
            },
            wgpu::BindGroupEntry {
                binding: 2,
                resource: uv_from_mesh.as_entire_binding(),
            },
        ],
    })
}

/// Every instance of `scene` refers to an uploaded mesh.
pub(super) fn check_mesh_handles(scene: &Scene, meshes: &[GpuMesh]) -> Result<(), RenderError> {
    for (instance, draw) in scene.instances.iter().enumerate() {
        if draw.mesh.index() >= meshes.len() {
            return Err(RenderError::UnknownMesh {
                instance,
                handle: draw.mesh.index(),
                uploaded: meshes.len(),
            });
        }
    }
    Ok(())
}

/// Batches the instances into `views`' scratch lists: exact patterns and
/// exact spheres apart (drawn after the rest, blended over it); the other
/// instances sorted (stably) by mesh, one instanced draw group per mesh.
/// Every view draws those groups, but a view read in a window (and drawn
/// without a lens) gets groups of its own that leave out the instances
/// whose bounds cannot reach the window ([`WindowSight`]): its pixels are
/// the same, and llvmpipe shades none of their vertices. With `ids`, each
/// record's colour is its instance's id instead ([`id_color`]).
pub(super) fn batch_instances(scene: &Scene, meshes: &[GpuMesh], views: &mut Views, ids: bool) {
    let Views {
        views: list,
        order,
        scratch,
        groups,
        view_groups,
        spheres,
        patterns,
        ..
    } = views;
    order.clear();
    spheres.clear();
    patterns.clear();
    for (i, draw) in scene.instances.iter().enumerate() {
        let mesh = &meshes[draw.mesh.index()];
        let id_painted;
        let draw = match ids {
            true => {
                id_painted = painted_by_id(draw, i);
                &id_painted
            }
            false => draw,
        };
        match (mesh.exact_sphere, &mesh.exact_pattern) {
            (Some(radius), _) => spheres.push(GpuSphere::new(draw, radius)),
            (None, Some(look)) => patterns.push(GpuPattern::new(draw, look)),
            (None, None) => order.push(i),
        }
    }
    order.sort_by_key(|&i| scene.instances[i].mesh.index());
    scratch.clear();
    groups.clear();
    view_groups.clear();
    push_groups(scene, ids, order.iter().copied(), scratch, groups);
    let every_instance = 0..groups.len();
    for view in list.iter() {
        let window = match view.readout {
            Readout::Window(_) if view.lens.is_none() => view.read_window(),
            _ => None,
        };
        view_groups.push(match window {
            Some(window) => {
                let sight = WindowSight::new(&view.camera, window);
                let first = groups.len();
                let seen = order.iter().copied().filter(|&i| {
                    let draw = &scene.instances[i];
                    let (centre, radius) = meshes[draw.mesh.index()].bounds;
                    sight.may_see(&(draw.world_from_mesh * centre), radius)
                });
                push_groups(scene, ids, seen, scratch, groups);
                first..groups.len()
            }
            None => every_instance.clone(),
        });
    }
}

/// Appends `instances` (sorted by mesh) to `scratch`, one draw group per
/// run of one mesh (with `ids`, coloured by id).
fn push_groups(
    scene: &Scene,
    ids: bool,
    instances: impl Iterator<Item = usize>,
    scratch: &mut Vec<GpuInstance>,
    groups: &mut Vec<DrawGroup>,
) {
    let first_group = groups.len();
    for i in instances {
        let draw = &scene.instances[i];
        scratch.push(match ids {
            true => GpuInstance::new(&painted_by_id(draw, i)),
            false => GpuInstance::new(draw),
        });
        match groups[first_group..].last_mut() {
            Some(group) if group.mesh == draw.mesh.index() => group.instance_count += 1,
            _ => groups.push(DrawGroup {
                mesh: draw.mesh.index(),
                first_instance: (scratch.len() - 1) as u32,
                instance_count: 1,
            }),
        }
    }
}

/// Instance `index` of its scene in its id's colour (the colour draws
/// take the instance as it is, uncopied).
fn painted_by_id(draw: &DrawInstance, index: usize) -> DrawInstance {
    DrawInstance {
        color: id_color(index),
        emissive: true,
        ..*draw
    }
}

/// The colour that writes `index + 1` (0 is the background) into an
/// Rgba8Unorm pixel read back as a little-endian word: its three low bytes
/// as k/255 in R, G and B (stored exactly by a unorm8 channel), emissive so
/// that shading passes them through (`shaders/scene.wgsl`). An id beyond
/// 2^24 − 2 wraps; a scene has a few hundred instances.
fn id_color(index: usize) -> [f32; 4] {
    let label = index as u32 + 1;
    let byte = |shift: u32| f32::from(((label >> shift) & 0xff) as u8) / 255.0;
    [byte(0), byte(8), byte(16), 1.0]
}

/// Makes the views' instance, sphere and pattern buffers big enough for the batch.
pub(super) fn grow_instance_buffers(device: &wgpu::Device, views: &mut Views) {
    grow_buffer(
        device,
        &mut views.instance_buffer,
        &mut views.instance_capacity,
        views.scratch.len() * std::mem::size_of::<GpuInstance>(),
        "servocell instances",
    );
    grow_buffer(
        device,
        &mut views.sphere_buffer,
        &mut views.sphere_capacity,
        views.spheres.len() * std::mem::size_of::<GpuSphere>(),
        "servocell spheres",
    );
    grow_buffer(
        device,
        &mut views.pattern_buffer,
        &mut views.pattern_capacity,
        views.patterns.len() * std::mem::size_of::<GpuPattern>(),
        "servocell patterns",
    );
}

/// Writes the batch (instances, spheres, patterns) and every view's uniforms
/// (camera, lights, row on its page).
pub(super) fn write_frame_buffers(queue: &wgpu::Queue, scene: &Scene, views: &Views) {
    let instance_buffer = views.instance_buffer.as_ref().expect("grown before");
    let sphere_buffer = views.sphere_buffer.as_ref().expect("grown before");
    if !views.scratch.is_empty() {
        queue.write_buffer(instance_buffer, 0, bytemuck::cast_slice(&views.scratch));
    }
    if !views.spheres.is_empty() {
        queue.write_buffer(sphere_buffer, 0, bytemuck::cast_slice(&views.spheres));
    }
    if !views.patterns.is_empty() {
        let pattern_buffer = views.pattern_buffer.as_ref().expect("grown before");
        queue.write_buffer(pattern_buffer, 0, bytemuck::cast_slice(&views.patterns));
    }
    for view in &views.views {
        // A distorted view's uniform is its source's, drawn at the top of
        // its own target; the lens pass remaps it into the view's row.
        let gpu_view = match &view.lens {
            Some(lens) => {
                let remap = GpuLens::new(&view.camera, &lens.source, view.row);
                queue.write_buffer(&lens.uniform, 0, bytemuck::bytes_of(&remap));
                GpuView::new(&lens.source, (&scene.lights, scene.background), 0)
            }
            None => GpuView::new(&view.camera, (&scene.lights, scene.background), view.row),
        };
        queue.write_buffer(&view.uniform, 0, bytemuck::bytes_of(&gpu_view));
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
