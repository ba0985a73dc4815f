//! GPU-independent triangle meshes: primitives (box, cylinder, sphere,
//! plane), mesh files (OBJ, STL, COLLADA), and their upload to GPU buffers.

use std::collections::HashMap;
use std::path::Path;

use bytemuck::{Pod, Zeroable};

use super::RenderError;

/// A triangle mesh in its own frame, f32, metres: one normal per position,
/// three indices per triangle, counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions, mesh frame, metres.
    pub positions: Vec<[f32; 3]>,
    /// Unit vertex normals (same length as `positions`).
    pub normals: Vec<[f32; 3]>,
    /// Three indices into `positions` per triangle.
    pub indices: Vec<u32>,
    /// Draw both faces of every triangle (no back-face culling, back faces
    /// lit with the flipped normal). Primitives are closed and consistently
    /// wound, so they are culled; loaded files are double-sided, because
    /// meshes in the wild often are not.
    pub double_sided: bool,
    /// `Some(radius)`: this mesh is a sphere of that radius centred on the
    /// mesh origin, and the renderer draws it as an EXACT sphere (ray-cast
    /// in a camera-facing quad, with analytic edge coverage and exact
    /// depth) instead of its triangles: round to floating-point precision,
    /// anti-aliased without multisampling, two triangles per view. Set by
    /// [`TriangleMesh::sphere`]; set it to `None` to draw the triangles.
    pub exact_sphere: Option<f64>,
    /// `Some(pattern)`: this mesh is a flat pattern of square cells, and
    /// the renderer draws it exactly: each pixel shows the pattern
    /// integrated over the pixel's footprint on the plane (a box filter,
    /// so every edge is anti-aliased and in its place to floating-point
    /// precision, without multisampling), its light cells in the
    /// instance's colour. Set by [`TriangleMesh::cell_pattern`].
    pub exact_pattern: Option<CellPattern>,
    /// `Some(image)`: the colour pass draws this image on the mesh, times
    /// the instance's colour, projected along z over the mesh's bounding
    /// box in x and y (image column 0 at −x, row 0 at +y, as seen from
    /// +z): the whole image on a [`TriangleMesh::textured_plane`]. It is
    /// sampled through its mipmaps, trilinear and anisotropic (up to 16
    /// taps along a footprint's long side), so a
    /// texture far away or seen at a grazing angle is averaged over each
    /// pixel's footprint rather than aliased. Depth and segmentation draw
    /// the mesh as any other. Shared: a scene's copies of a mesh, and the
    /// cell it came from, hold one image.
    pub texture: Option<std::sync::Arc<TextureImage>>,
}

/// A texture file's error.
fn texture_file_error(path: &Path, detail: String) -> RenderError {
    RenderError::TextureFile {
        path: path.to_owned(),
        detail,
    }
}

/// The largest side of a [`TextureImage`], px (64 MiB of RGBA with its
/// mipmaps; every GL 3.3 device has 4096 at least).
pub const MAX_TEXTURE_SIDE: u32 = 4096;

/// An image to draw on a mesh ([`TriangleMesh::texture`]): RGBA8 rows from
/// the top, its bytes the colour as the renderer's other colours are (0 to
/// 255 for 0 to 1; alpha ignored), so that a white emissive plane seen
/// head-on at one pixel a texel shows the file's pixels as they are.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextureImage {
    /// Columns, 1 to [`MAX_TEXTURE_SIDE`].
    pub width: u32,
    /// Rows, 1 to [`MAX_TEXTURE_SIDE`].
    pub height: u32,
    /// `width · height · 4` bytes, row-major from the top-left.
    pub rgba: Vec<u8>,
}

impl TextureImage {
    /// Reads an image file (PNG, at most 256 MiB);
    /// errors name the file and say what is wrong: unreadable, not a PNG,
    /// or a side past [`MAX_TEXTURE_SIDE`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, RenderError> {
        let path = path.as_ref();
        let (decoder, (width, height)) = Self::png_decoder(path)?;
        let image = image::DynamicImage::from_decoder(decoder)
            .map_err(|e| texture_file_error(path, e.to_string()))?;
        Ok(Self {
            width,
            height,
            rgba: image.into_rgba8().into_raw(),
        })
    }

    /// The file's PNG decoder and its checked size.
    fn png_decoder(
        path: &Path,
    ) -> Result<(impl image::ImageDecoder + use<>, (u32, u32)), RenderError> {
        use image::ImageDecoder;
        let file_error = |detail: String| texture_file_error(path, detail);
        let bytes = crate::input::read_at_most(path, crate::input::MAX_PNG_BYTES)
            .map_err(|e| file_error(e.to_string()))?;
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| file_error(e.to_string()))?;
        if reader.format() != Some(image::ImageFormat::Png) {
            return Err(file_error("it is not a PNG image".into()));
        }
        let decoder = reader
            .into_decoder()
            .map_err(|e| file_error(e.to_string()))?;
        let (width, height) = decoder.dimensions();
        if width.max(height) > MAX_TEXTURE_SIDE {
            return Err(file_error(format!(
                "it is {width}×{height} px; a texture's side is at most {MAX_TEXTURE_SIDE} px"
            )));
        }
        Ok((decoder, (width, height)))
    }

    /// Its mipmap chain, level 0 first: each level half the one before
    /// (rounded down, at least 1) down to 1×1, each texel the mean of the
    /// area of the level before that it covers (a box filter: at an odd
    /// size a texel takes one and a half texels along that axis, so none
    /// is left out).
    pub(crate) fn mipmaps(&self) -> Vec<(u32, u32, Vec<u8>)> {
        let mut levels = vec![(self.width, self.height, self.rgba.clone())];
        while let Some(&(w, h, ref texels)) = levels.last().filter(|(w, h, _)| *w > 1 || *h > 1) {
            let (next_w, next_h) = ((w / 2).max(1), (h / 2).max(1));
            let (columns, rows) = (box_weights(w, next_w), box_weights(h, next_h));
            let mut next = Vec::with_capacity((next_w * next_h * 4) as usize);
            for row_weights in &rows {
                for column_weights in &columns {
                    let mut sum = [0.0f64; 4];
                    for &(r, wr) in row_weights {
                        for &(c, wc) in column_weights {
                            let texel = &texels[((r * w + c) * 4) as usize..][..4];
                            for (s, &t) in sum.iter_mut().zip(texel) {
                                *s += wr * wc * f64::from(t);
                            }
                        }
                    }
                    next.extend(sum.map(|s| s.round().clamp(0.0, 255.0) as u8));
                }
            }
            levels.push((next_w, next_h, next));
        }
        levels
    }
}

/// For each of `to` texels spanning the same length as `from`, the texels
/// of `from` it overlaps and the fraction of its own length each covers
/// (summing to 1).
fn box_weights(from: u32, to: u32) -> Vec<Vec<(u32, f64)>> {
    let scale = f64::from(from) / f64::from(to);
    (0..to)
        .map(|i| {
            let (lo, hi) = (f64::from(i) * scale, f64::from(i + 1) * scale);
            (lo.floor() as u32..(hi.ceil() as u32).min(from))
                .map(|j| {
                    let overlap = hi.min(f64::from(j + 1)) - lo.max(f64::from(j));
                    (j, overlap / scale)
                })
                .filter(|&(_, weight)| weight > 0.0)
                .collect()
        })
        .collect()
}

/// The most cells per side of a [`CellPattern`] (its bits fill 128).
pub const MAX_PATTERN_COLUMNS: u32 = 11;

/// A square pattern of `columns`² cells of side `cell_m`, each light or
/// dark, row-major from the top-left as seen from +z with x to the right
/// (row 0 at +y).
#[derive(Clone, Debug, PartialEq)]
pub struct CellPattern {
    /// Cells per side, 1 to [`MAX_PATTERN_COLUMNS`].
    pub columns: u32,
    /// A cell's side, m.
    pub cell_m: f64,
    /// Whether each cell is light (drawn in the instance's colour),
    /// `columns²` of them.
    pub light: Vec<bool>,
    /// The colour of the dark cells, linear RGBA 0..1 (alpha ignored).
    pub dark_rgba: [f32; 4],
}

impl CellPattern {
    /// The light cells as 128 bits, cell `row · columns + column` at bit
    /// `i % 32` of word `i / 32`.
    pub(crate) fn bits(&self) -> [u32; 4] {
        let mut bits = [0u32; 4];
        for (i, _) in self.light.iter().enumerate().filter(|(_, light)| **light) {
            bits[i / 32] |= 1 << (i % 32);
        }
        bits
    }
}

/// A mesh uploaded to a [`super::Renderer`]: an index into its mesh set,
/// valid for that renderer only (like Rapier's handle-addressed sets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshHandle(pub(crate) u32);

impl MeshHandle {
    /// The raw index in the renderer's mesh set.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// One vertex as the GPU reads it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuVertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
}

/// A mesh's GPU buffers.
#[derive(Debug)]
pub(crate) struct GpuMesh {
    pub vertices: wgpu::Buffer,
    pub indices: wgpu::Buffer,
    pub index_count: u32,
    /// A sphere holding every vertex, mesh frame: centre and radius, m.
    pub bounds: (nalgebra::Point3<f64>, f64),
    pub double_sided: bool,
    pub exact_sphere: Option<f32>,
    pub exact_pattern: Option<GpuPatternLook>,
    /// The texture's bind group (image, sampler, [`TriangleMesh::texture_uv_from_mesh`]).
    pub texture: Option<wgpu::BindGroup>,
}

/// What the GPU draws of a mesh's [`CellPattern`] besides its pose and
/// the instance's colour.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GpuPatternLook {
    pub dark_rgba: [f32; 4],
    pub columns: f32,
    pub cell_m: f32,
    pub bits: [u32; 4],
}

impl GpuPatternLook {
    pub(crate) fn new(pattern: &CellPattern) -> Self {
        Self {
            dark_rgba: pattern.dark_rgba,
            columns: pattern.columns as f32,
            cell_m: pattern.cell_m as f32,
            bits: pattern.bits(),
        }
    }
}

impl TriangleMesh {
    /// A sphere that holds every vertex (mesh frame): the centre of the
    /// vertices' bounding box and the farthest vertex's distance from it.
    pub(crate) fn bounding_sphere(&self) -> (nalgebra::Point3<f64>, f64) {
        let point = |p: &[f32; 3]| nalgebra::Point3::new(p[0], p[1], p[2]).cast::<f64>();
        let Some(first) = self.positions.first().map(point) else {
            return (nalgebra::Point3::origin(), 0.0);
        };
        let (lo, hi) = self
            .positions
            .iter()
            .map(point)
            .fold((first, first), |(lo, hi), p| (lo.inf(&p), hi.sup(&p)));
        let centre = nalgebra::center(&lo, &hi);
        let radius = self
            .positions
            .iter()
            .map(|p| (point(p) - centre).norm())
            .fold(0.0, f64::max);
        (centre, radius)
    }

    /// The texture coordinates of mesh point (x, y, ·) as
    /// `(x · a + c, y · b + d)` = `[a, b, c, d]`: the texture over the
    /// bounding box in x and y, column 0 at its −x side and row 0 at its +y
    /// side (see [`TriangleMesh::texture`]).
    pub(crate) fn texture_uv_from_mesh(&self) -> [f32; 4] {
        let (lo, hi) = self.positions.iter().fold(
            ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]),
            |(lo, hi), p| {
                (
                    [lo[0].min(p[0]), lo[1].min(p[1])],
                    [hi[0].max(p[0]), hi[1].max(p[1])],
                )
            },
        );
        let (dx, dy) = (hi[0] - lo[0], hi[1] - lo[1]);
        if !(dx > 0.0 && dy > 0.0) {
            return [f32::NAN; 4];
        }
        [1.0 / dx, -1.0 / dy, -lo[0] / dx, hi[1] / dy]
    }

    /// A mesh from its parts, checked (see [`TriangleMesh::validate`]).
    pub fn new(
        positions: Vec<[f32; 3]>,
        normals: Vec<[f32; 3]>,
        indices: Vec<u32>,
        double_sided: bool,
    ) -> Result<Self, RenderError> {
        let mesh = Self {
            positions,
            normals,
            indices,
            double_sided,
            exact_sphere: None,
            exact_pattern: None,
            texture: None,
        };
        mesh.validate("TriangleMesh::new")?;
        Ok(mesh)
    }

    /// The number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Checks that the mesh has triangles, one finite normal per finite
    /// position, and indices in range; `source` names the mesh in the error.
    pub fn validate(&self, source: &str) -> Result<(), RenderError> {
        let invalid = |detail: String| RenderError::InvalidMesh {
            source_name: source.to_owned(),
            detail,
        };
        if self.indices.is_empty() {
            return Err(invalid("it has no triangles".into()));
        }
        if !self.indices.len().is_multiple_of(3) {
            return Err(invalid(format!(
                "{} indices is not a whole number of triangles",
                self.indices.len()
            )));
        }
        if self.normals.len() != self.positions.len() {
            return Err(invalid(format!(
                "{} normals for {} positions",
                self.normals.len(),
                self.positions.len()
            )));
        }
        if let Some(i) = self
            .positions
            .iter()
            .chain(&self.normals)
            .position(|p| !p.iter().all(|c| c.is_finite()))
        {
            return Err(invalid(format!(
                "vertex attribute {i} is not finite (positions first, then normals)"
            )));
        }
        if let Some(r) = self.exact_sphere
            && !(r.is_finite() && r > 0.0)
        {
            return Err(invalid(format!("exact sphere radius {r} is not positive")));
        }
        if let Some(texture) = &self.texture {
            let sides = [texture.width, texture.height];
            if !sides
                .iter()
                .all(|side| (1..=MAX_TEXTURE_SIDE).contains(side))
            {
                return Err(invalid(format!(
                    "a texture of {}×{} px (each side 1 to {MAX_TEXTURE_SIDE})",
                    texture.width, texture.height
                )));
            }
            if texture.rgba.len() != 4 * texture.width as usize * texture.height as usize {
                return Err(invalid(format!(
                    "a {}×{} px texture of {} bytes (RGBA8: 4 a pixel)",
                    texture.width,
                    texture.height,
                    texture.rgba.len()
                )));
            }
            if !self.texture_uv_from_mesh().iter().all(|c| c.is_finite()) {
                return Err(invalid(
                    "a texture on a mesh without extent in x or y".into(),
                ));
            }
        }
        if let Some(pattern) = &self.exact_pattern {
            if !(1..=MAX_PATTERN_COLUMNS).contains(&pattern.columns) {
                return Err(invalid(format!(
                    "a pattern of {} cells a side (1 to {MAX_PATTERN_COLUMNS})",
                    pattern.columns
                )));
            }
            if pattern.light.len() != (pattern.columns * pattern.columns) as usize {
                return Err(invalid(format!(
                    "a pattern of {} cells for {} a side",
                    pattern.light.len(),
                    pattern.columns
                )));
            }
            if !(pattern.cell_m.is_finite() && pattern.cell_m > 0.0) {
                return Err(invalid(format!(
                    "pattern cell side {} is not positive",
                    pattern.cell_m
                )));
            }
        }
        if let Some(&i) = self
            .indices
            .iter()
            .find(|&&i| i as usize >= self.positions.len())
        {
            return Err(invalid(format!(
                "index {i} is out of range for {} vertices",
                self.positions.len()
            )));
        }
        Ok(())
    }

    /// A box of edge lengths `size` (x, y, z), centred on the origin (the
    /// URDF `<box size>` convention), flat-shaded.
    pub fn cuboid(size: [f64; 3]) -> Self {
        let half = size.map(|s| (s / 2.0) as f32);
        let mut mesh = Self::default();
        for axis in 0..3 {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            for sign in [1.0f32, -1.0] {
                let mut normal = [0.0f32; 3];
                normal[axis] = sign;
                // Corners in the (a, b) plane, counter-clockwise about the
                // outward normal (e_a × e_b = e_axis, so reverse for −).
                let corners: [(f32, f32); 4] = if sign > 0.0 {
                    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                } else {
                    [(-1.0, -1.0), (-1.0, 1.0), (1.0, 1.0), (1.0, -1.0)]
                };
                let base = mesh.positions.len() as u32;
                for (ca, cb) in corners {
                    let mut p = [0.0f32; 3];
                    p[axis] = sign * half[axis];
                    p[a] = ca * half[a];
                    p[b] = cb * half[b];
                    mesh.positions.push(p);
                    mesh.normals.push(normal);
                }
                mesh.indices.extend_from_slice(&[
                    base,
                    base + 1,
                    base + 2,
                    base,
                    base + 2,
                    base + 3,
                ]);
            }
        }
        mesh
    }

    /// A cylinder of `radius` and `length` along z, centred on the origin
    /// (the URDF `<cylinder>` convention), 48 segments, smooth sides and
    /// flat caps.
    pub fn cylinder(radius: f64, length: f64) -> Self {
        Self::cylinder_with_segments(radius, length, 48)
    }

    /// [`TriangleMesh::cylinder`] with `segments` (at least 3) around z.
    pub fn cylinder_with_segments(radius: f64, length: f64, segments: u32) -> Self {
        let n = segments.max(3);
        let r = radius as f32;
        let h = (length / 2.0) as f32;
        let mut mesh = Self::default();
        let ring = |i: u32| {
            let angle = std::f64::consts::TAU * f64::from(i % n) / f64::from(n);
            (angle.cos() as f32, angle.sin() as f32)
        };
        // Side: bottom ring then top ring, n vertices each.
        for z in [-h, h] {
            for i in 0..n {
                let (c, s) = ring(i);
                mesh.positions.push([r * c, r * s, z]);
                mesh.normals.push([c, s, 0.0]);
            }
        }
        for i in 0..n {
            let j = (i + 1) % n;
            let (b0, b1, t0, t1) = (i, j, n + i, n + j);
            mesh.indices.extend_from_slice(&[b0, b1, t1, b0, t1, t0]);
        }
        // Caps: a centre vertex and a ring with the cap's normal.
        for (z, nz) in [(h, 1.0f32), (-h, -1.0)] {
            let centre = mesh.positions.len() as u32;
            mesh.positions.push([0.0, 0.0, z]);
            mesh.normals.push([0.0, 0.0, nz]);
            for i in 0..n {
                let (c, s) = ring(i);
                mesh.positions.push([r * c, r * s, z]);
                mesh.normals.push([0.0, 0.0, nz]);
            }
            for i in 0..n {
                let (a, b) = (centre + 1 + i, centre + 1 + (i + 1) % n);
                if nz > 0.0 {
                    mesh.indices.extend_from_slice(&[centre, a, b]);
                } else {
                    mesh.indices.extend_from_slice(&[centre, b, a]);
                }
            }
        }
        mesh
    }

    /// A sphere of `radius` centred on the origin, drawn by the renderer as
    /// an exact sphere (see [`TriangleMesh::exact_sphere`]). Its triangles
    /// (for other uses, or when `exact_sphere` is cleared) are an icosphere
    /// subdivided 3 times (1280 triangles, 642 vertices) whose faces lie at
    /// least 0.9954 `radius` from the centre, so at an imaged radius of
    /// 10 px even the triangle silhouette is round to 0.05 px (a test
    /// checks this).
    pub fn sphere(radius: f64) -> Self {
        Self {
            exact_sphere: Some(radius),
            exact_pattern: None,
            texture: None,
            ..Self::sphere_with_subdivisions(radius, 3)
        }
    }

    /// An icosphere of `radius` subdivided `subdivisions` times (each one
    /// quadruples the 20 triangles of the icosahedron; capped at 7), drawn
    /// as triangles (`exact_sphere` is `None`).
    pub fn sphere_with_subdivisions(radius: f64, subdivisions: u32) -> Self {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let mut unit: Vec<[f64; 3]> = vec![
            [-1.0, phi, 0.0],
            [1.0, phi, 0.0],
            [-1.0, -phi, 0.0],
            [1.0, -phi, 0.0],
            [0.0, -1.0, phi],
            [0.0, 1.0, phi],
            [0.0, -1.0, -phi],
            [0.0, 1.0, -phi],
            [phi, 0.0, -1.0],
            [phi, 0.0, 1.0],
            [-phi, 0.0, -1.0],
            [-phi, 0.0, 1.0],
        ];
        for p in &mut unit {
            *p = normalize64(*p);
        }
        let mut faces: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..subdivisions.min(7) {
            let mut midpoints: HashMap<(u32, u32), u32> = HashMap::new();
            let mut midpoint = |a: u32, b: u32, unit: &mut Vec<[f64; 3]>| {
                let key = (a.min(b), a.max(b));
                *midpoints.entry(key).or_insert_with(|| {
                    let (pa, pb) = (unit[a as usize], unit[b as usize]);
                    unit.push(normalize64([pa[0] + pb[0], pa[1] + pb[1], pa[2] + pb[2]]));
                    (unit.len() - 1) as u32
                })
            };
            let mut next = Vec::with_capacity(faces.len() * 4);
            for [a, b, c] in faces {
                let ab = midpoint(a, b, &mut unit);
                let bc = midpoint(b, c, &mut unit);
                let ca = midpoint(c, a, &mut unit);
                next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
            }
            faces = next;
        }
        let mut mesh = Self {
            positions: unit
                .iter()
                .map(|p| p.map(|c| (c * radius) as f32))
                .collect(),
            normals: unit.iter().map(|p| p.map(|c| c as f32)).collect(),
            indices: Vec::with_capacity(faces.len() * 3),
            double_sided: false,
            exact_sphere: None,
            exact_pattern: None,
            texture: None,
        };
        for [a, b, c] in faces {
            // Wind counter-clockwise seen from outside, whatever the table.
            let (pa, pb, pc) = (unit[a as usize], unit[b as usize], unit[c as usize]);
            let n = cross64(sub64(pb, pa), sub64(pc, pa));
            if dot64(n, pa) >= 0.0 {
                mesh.indices.extend_from_slice(&[a, b, c]);
            } else {
                mesh.indices.extend_from_slice(&[a, c, b]);
            }
        }
        mesh
    }

    /// A rectangle of `size_x`×`size_y` in the z = 0 plane, centred, facing
    /// +z (a floor or table top seen from above).
    pub fn plane(size_x: f64, size_y: f64) -> Self {
        let (hx, hy) = ((size_x / 2.0) as f32, (size_y / 2.0) as f32);
        Self {
            positions: vec![
                [-hx, -hy, 0.0],
                [hx, -hy, 0.0],
                [hx, hy, 0.0],
                [-hx, hy, 0.0],
            ],
            normals: vec![[0.0, 0.0, 1.0]; 4],
            indices: vec![0, 1, 2, 0, 2, 3],
            double_sided: false,
            exact_sphere: None,
            exact_pattern: None,
            texture: None,
        }
    }

    /// A plane of `size_x` × `size_y` m in z = 0, centred, facing +z, with
    /// `texture` drawn over it whole (see [`TriangleMesh::texture`]): a
    /// poster, a printed target, a textured part.
    pub fn textured_plane(size_x: f64, size_y: f64, texture: std::sync::Arc<TextureImage>) -> Self {
        Self {
            texture: Some(texture),
            ..Self::plane(size_x, size_y)
        }
    }

    /// A flat two-colour pattern of `pattern.columns`² square cells in
    /// the z = 0 plane, centred, facing +z, drawn exactly (see
    /// [`TriangleMesh::exact_pattern`]): an AprilTag, a checkerboard. Its
    /// triangles are the pattern's outer square.
    pub fn cell_pattern(pattern: CellPattern) -> Self {
        let side = pattern.cell_m * f64::from(pattern.columns);
        Self {
            exact_pattern: Some(pattern),
            ..Self::plane(side, side)
        }
    }

    /// Loads an OBJ, STL or COLLADA (.dae) file (by extension or content)
    /// and scales it per axis (the URDF `<mesh scale>`; COLLADA's
    /// `<unit meter>` and node transforms are applied by the loader). All
    /// sub-meshes are merged. Normals in the file are kept when there is one
    /// per vertex and all are usable; otherwise faces are flat-shaded.
    /// The result is double-sided. Errors name the file.
    pub fn from_file(path: impl AsRef<Path>, scale: [f64; 3]) -> Result<Self, RenderError> {
        let path = path.as_ref();
        let file_error = |detail: String| RenderError::MeshFile {
            path: path.to_owned(),
            detail,
        };
        if !scale.iter().all(|s| s.is_finite() && *s != 0.0) {
            return Err(file_error(format!(
                "scale {scale:?} must be finite and non-zero"
            )));
        }
        let scene = mesh_loader::Loader::default()
            .custom_reader(crate::input::read_mesh)
            .load(path)
            // mesh-loader 0.1.13 leaves `{path:?}` unformatted in its
            // unsupported-type messages.
            .map_err(|e| file_error(e.to_string().replace("{path:?}", &format!("{path:?}"))))?;
        let s = scale.map(|c| c as f32);
        let mirrored = scale.iter().filter(|c| **c < 0.0).count() % 2 == 1;
        let mut mesh = Self {
            double_sided: true,
            ..Self::default()
        };
        for part in &scene.meshes {
            let base = mesh.positions.len();
            let positions: Vec<[f32; 3]> = part
                .vertices
                .iter()
                .map(|p| [p[0] * s[0], p[1] * s[1], p[2] * s[2]])
                .collect();
            if let Some(i) = positions
                .iter()
                .position(|p| !p.iter().all(|c| c.is_finite()))
            {
                return Err(file_error(format!(
                    "vertex {i} of sub-mesh {:?} is not finite: {:?}",
                    part.name, part.vertices[i]
                )));
            }
            if let Some(face) = part
                .faces
                .iter()
                .find(|f| f.iter().any(|&i| i as usize >= positions.len()))
            {
                return Err(file_error(format!(
                    "face {face:?} indexes past the {} vertices of sub-mesh {:?}",
                    positions.len(),
                    part.name
                )));
            }
            // Normals transform by the inverse transpose of the scale.
            let normals: Option<Vec<[f32; 3]>> = (part.normals.len() == positions.len())
                .then(|| {
                    part.normals
                        .iter()
                        .map(|n| normalize32([n[0] / s[0], n[1] / s[1], n[2] / s[2]]))
                        .collect::<Option<Vec<_>>>()
                })
                .flatten();
            let oriented = |f: &[u32; 3]| if mirrored { [f[0], f[2], f[1]] } else { *f };
            match normals {
                Some(normals) => {
                    mesh.positions.extend_from_slice(&positions);
                    mesh.normals.extend_from_slice(&normals);
                    for f in &part.faces {
                        mesh.indices
                            .extend(oriented(f).iter().map(|&i| (base as u32) + i));
                    }
                }
                None => {
                    for f in &part.faces {
                        let f = oriented(f);
                        let [a, b, c] = f.map(|i| positions[i as usize]);
                        let n = normalize32(cross32(sub32(b, a), sub32(c, a)));
                        // Degenerate triangles cover no pixels: drop them.
                        let Some(n) = n else { continue };
                        let first = mesh.positions.len() as u32;
                        mesh.positions.extend_from_slice(&[a, b, c]);
                        mesh.normals.extend_from_slice(&[n, n, n]);
                        mesh.indices
                            .extend_from_slice(&[first, first + 1, first + 2]);
                    }
                }
            }
        }
        mesh.validate(&path.display().to_string())?;
        Ok(mesh)
    }

    /// The vertices as the GPU reads them.
    pub(crate) fn gpu_vertices(&self) -> Vec<GpuVertex> {
        self.positions
            .iter()
            .zip(&self.normals)
            .map(|(&position, &normal)| GpuVertex { position, normal })
            .collect()
    }
}

fn normalize64(v: [f64; 3]) -> [f64; 3] {
    let n = dot64(v, v).sqrt();
    v.map(|c| c / n)
}
fn dot64(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub64(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross64(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn sub32(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross32(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// The unit vector along `v`, or `None` when it has no usable direction.
fn normalize32(v: [f32; 3]) -> Option<[f32; 3]> {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (n.is_finite() && n > 1e-20).then(|| v.map(|c| c / n))
}

#[cfg(test)]
mod tests {
    use super::TextureImage;

    /// Each mip level halves the one before (rounded down, at least 1)
    /// down to 1×1, its texels the rounded means of the area they cover,
    /// every texel of an odd size included.
    #[test]
    fn mipmaps_halve_down_to_one_texel() {
        let grey = |values: &[u8]| values.iter().flat_map(|&v| [v, v, v, 255]).collect();
        let image = TextureImage {
            width: 3,
            height: 2,
            rgba: grey(&[0, 100, 200, 40, 60, 80]),
        };
        let levels = image.mipmaps();
        let sizes: Vec<(u32, u32)> = levels.iter().map(|(w, h, _)| (*w, *h)).collect();
        assert_eq!(sizes, [(3, 2), (1, 1)]);
        // The mean of all six: 480 / 6 = 80.
        assert_eq!(levels[1].2, vec![80, 80, 80, 255]);
        let tall = TextureImage {
            width: 1,
            height: 5,
            rgba: grey(&[10, 20, 30, 40, 50]),
        };
        let sizes: Vec<(u32, u32)> = tall.mipmaps().iter().map(|(w, h, _)| (*w, *h)).collect();
        assert_eq!(sizes, [(1, 5), (1, 2), (1, 1)]);
        // Level 1 over 2.5 texels each: (10 + 20 + 15) / 2.5 = 18 and
        // (15 + 40 + 50) / 2.5 = 42.
        assert_eq!(tall.mipmaps()[1].2, grey(&[18, 42]));
    }
}
