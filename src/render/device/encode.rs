//! The encode stage: per atlas page, one render pass that clears the page
//! (or, when every view on it is read in windows, only the windows) and
//! draws every view on it into its own rectangle, then the copy of the
//! page's colour texture into its read-back buffer.

use super::super::mesh::GpuMesh;
use super::super::scene::GpuInstance;
use super::super::target::{GpuTarget, View, padded_stride};
use super::super::{Readout, Scene, Views};
use super::{DrawMode, RenderStats, Renderer};
use crate::image::PixelWindow;

impl Renderer {
    /// The frame's commands: every page's pass and read-back copy, with
    /// the draw calls and triangles counted into `stats`.
    pub(super) fn encode_pages(
        &self,
        scene: &Scene,
        views: &Views,
        meshes: &[GpuMesh],
        mode: DrawMode,
        stats: &mut RenderStats,
    ) -> wgpu::CommandBuffer {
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
            DrawMode::Depth | DrawMode::Segment => wgpu::Color::TRANSPARENT,
        };
        // Distorted views first: their undistorted sources, each in its own
        // target, read by the lens pass below.
        for (index, view) in views.views.iter().enumerate() {
            if view.read_window().is_none() {
                continue;
            }
            if let Some(lens) = &view.lens {
                let attachments = (&lens.msaa_color, &lens.color_view, &lens.depth_view);
                let mut pass = begin_pass(&mut encoder, attachments, Some(background));
                let size = (lens.source.width, lens.source.height);
                let whole = PixelWindow::whole(size.0, size.1);
                let place = (index, 0, size, whole);
                self.draw_view(&mut pass, place, views, meshes, (mode, false), stats);
            }
        }
        for (page_index, page) in views.pages.iter().enumerate() {
            if page.readback_range.is_none() {
                continue;
            }
            {
                let attachments = (&page.msaa_color, &page.color_view, &page.depth_view);
                // A page whose views are all read in windows is not
                // cleared: llvmpipe clears every pixel of the page's colour
                // and depth, most of the cost of a windowed frame. Each
                // window gets the background and the far depth instead.
                // (Drawing the background over whole views too, instead of
                // clearing, was slower: a clear is a row fill.)
                let in_windows = page.msaa_color.is_none()
                    && mode == DrawMode::Color
                    && views
                        .views
                        .iter()
                        .filter(|v| v.page == page_index && v.lens.is_none())
                        .all(|v| v.readout != Readout::Full);
                let clear = (!in_windows).then_some(background);
                let mut pass = begin_pass(&mut encoder, attachments, clear);
                for (index, view) in views.views.iter().enumerate() {
                    if view.page != page_index {
                        continue;
                    }
                    let Some(window) = view.read_window() else {
                        continue;
                    };
                    let (w, h) = (view.camera.width, view.camera.height);
                    match &view.lens {
                        Some(lens) => {
                            pass.set_viewport(0.0, view.row as f32, w as f32, h as f32, 0.0, 1.0);
                            pass.set_scissor_rect(0, view.row, w, h);
                            pass.set_pipeline(&self.pipelines.lens);
                            pass.set_bind_group(0, &lens.bind_group, &[]);
                            pass.draw(0..3, 0..1);
                            stats.draw_calls += 1;
                            stats.triangles += 1;
                        }
                        None => {
                            // Only the read window is rasterised.
                            let place = (index, view.row, (w, h), window);
                            let drawn = (mode, in_windows);
                            self.draw_view(&mut pass, place, views, meshes, drawn, stats);
                        }
                    }
                }
                // wgpu's GL backend resolves MSAA at the end of the pass with
                // a framebuffer blit that honours the current scissor: reset
                // it to the whole page, or only the last view is resolved.
                pass.set_scissor_rect(0, 0, page.width, page.height);
            }
            let on_page = views.views.iter().filter(|v| v.page == page_index);
            copy_page_to_readback(&mut encoder, page, on_page);
        }
        encoder.finish()
    }

    /// The draws of view `index`, inside its rectangle (`row`, `size`) of
    /// the target and there only in `scissor` (view pixels): the
    /// background first when `background` (a target that was not cleared),
    /// then one instanced draw per mesh group of the view (switching
    /// between culled and two-sided pipelines as needed), then all exact
    /// patterns in one draw and all exact spheres in one (both blended over
    /// what is drawn before them).
    fn draw_view(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        (index, row, (w, h), scissor): (usize, u32, (u32, u32), PixelWindow),
        views: &Views,
        meshes: &[GpuMesh],
        (mode, background): (DrawMode, bool),
        stats: &mut RenderStats,
    ) {
        let view = &views.views[index];
        let instance_buffer = views.instance_buffer.as_ref().expect("grown before");
        let sphere_buffer = views.sphere_buffer.as_ref().expect("grown before");
        let instance_size = std::mem::size_of::<GpuInstance>() as u64;
        let sphere_count = views.spheres.len() as u32;
        // The view's rectangle of the target: the projection of
        // projection.rs holds relative to the viewport origin.
        pass.set_viewport(0.0, row as f32, w as f32, h as f32, 0.0, 1.0);
        pass.set_scissor_rect(scissor.u0, row + scissor.v0, scissor.width, scissor.height);
        pass.set_bind_group(0, &view.bind_group, &[]);
        if background {
            pass.set_pipeline(&self.pipelines.background);
            pass.draw(0..3, 0..1);
            stats.draw_calls += 1;
            stats.triangles += 1;
        }
        // The pipeline last set: (two-sided, textured).
        let mut current: Option<(bool, bool)> = None;
        for group in &views.groups[views.view_groups[index].clone()] {
            let mesh = &meshes[group.mesh];
            let two_sided = mode != DrawMode::Color || mesh.double_sided;
            let texture = mesh.texture.as_ref().filter(|_| mode == DrawMode::Color);
            if current != Some((two_sided, texture.is_some())) {
                pass.set_pipeline(match texture {
                    Some(_) => self
                        .pipelines
                        .textured(two_sided)
                        .expect("built when the textured mesh was uploaded"),
                    None => self.pipelines.mesh(mode, two_sided),
                });
                current = Some((two_sided, texture.is_some()));
            }
            if let Some(texture) = texture {
                pass.set_bind_group(1, texture, &[]);
            }
            let first = u64::from(group.first_instance) * instance_size;
            let end = first + u64::from(group.instance_count) * instance_size;
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_vertex_buffer(1, instance_buffer.slice(first..end));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.index_count, 0, 0..group.instance_count);
            stats.draw_calls += 1;
            stats.triangles += u64::from(mesh.index_count / 3) * u64::from(group.instance_count);
        }
        let pattern_count = views.patterns.len() as u32;
        if pattern_count > 0 {
            let pattern_buffer = views.pattern_buffer.as_ref().expect("grown before");
            pass.set_pipeline(self.pipelines.pattern(mode));
            pass.set_vertex_buffer(0, pattern_buffer.slice(..));
            pass.draw(0..6, 0..pattern_count);
            stats.draw_calls += 1;
            stats.triangles += 2 * u64::from(pattern_count);
        }
        if sphere_count > 0 {
            pass.set_pipeline(self.pipelines.sphere(mode));
            pass.set_vertex_buffer(0, sphere_buffer.slice(..));
            pass.draw(0..6, 0..sphere_count);
            stats.draw_calls += 1;
            stats.triangles += 2 * u64::from(sphere_count);
        }
    }
}

/// The pass over a whole target (a page, or a distorted view's source):
/// colour cleared to `clear` (into the MSAA texture, resolved into the
/// colour, when there is one) and depth to the far plane, or both kept as
/// they are when `clear` is None.
fn begin_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    (msaa_color, color_view, depth_view): (
        &Option<wgpu::TextureView>,
        &wgpu::TextureView,
        &wgpu::TextureView,
    ),
    clear: Option<wgpu::Color>,
) -> wgpu::RenderPass<'e> {
    let (attachment, resolve_target, store) = match msaa_color {
        Some(msaa) => (msaa, Some(color_view), wgpu::StoreOp::Discard),
        None => (color_view, None, wgpu::StoreOp::Store),
    };
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("servocell views"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: attachment,
            depth_slice: None,
            resolve_target,
            ops: wgpu::Operations {
                load: clear.map_or(wgpu::LoadOp::Load, wgpu::LoadOp::Clear),
                store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth_view,
            depth_ops: Some(wgpu::Operations {
                load: clear.map_or(wgpu::LoadOp::Load, |_| wgpu::LoadOp::Clear(1.0)),
                // Kept, not discarded: wgpu would count a discarded depth
                // as uninitialised and clear all of it before the next
                // pass that loads it, the very clear a windowed page skips.
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        ..Default::default()
    })
}

/// Copies each read window of the page's views from the page's colour
/// texture into the same place of its read-back buffer (rows padded to the
/// copy alignment), where a copy of the whole page would put it.
fn copy_page_to_readback<'v>(
    encoder: &mut wgpu::CommandEncoder,
    page: &GpuTarget,
    views: impl Iterator<Item = &'v View>,
) {
    let stride = padded_stride(page.width, 4);
    for view in views {
        let Some(window) = view.read_window() else {
            continue;
        };
        let first_row = view.row + window.v0;
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture: &page.color,
                mip_level: 0,
                origin: wgpu::Origin3d {
                    x: window.u0,
                    y: first_row,
                    z: 0,
                },
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer: &page.readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: (first_row as usize * stride + 4 * window.u0 as usize) as u64,
                    bytes_per_row: Some(stride as u32),
                    rows_per_image: Some(window.height),
                },
            },
            wgpu::Extent3d {
                width: window.width,
                height: window.height,
                depth_or_array_layers: 1,
            },
        );
    }
}
