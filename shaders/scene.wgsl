// The scene shader.
//
// * vs_main / fs_main: instanced triangle meshes, Lambert shading (ambient
//   + one directional light) evaluated per vertex for both faces, so the
//   fragment shader only picks a colour (llvmpipe is fill-rate bound;
//   exact for the flat faces of boxes and planes). Vertex buffer 0: per vertex, position and
//   normal in the mesh frame; vertex buffer 1: per instance,
//   world_from_mesh (4 columns) and colour.
// * vs_sphere / fs_sphere: exact spheres, ray-cast in a camera-facing quad
//   ("impostors"), with analytic edge coverage (anti-aliasing without
//   multisampling) and exact depth. Vertex buffer 0: per instance, centre
//   (world) + radius, and colour.
// * vs_pattern / fs_pattern: exact flat patterns of square cells (tags),
//   each pixel the pattern integrated over its footprint (anti-aliasing
//   without multisampling). Vertex buffer 0: per instance, world_from_mesh,
//   the light and dark colours, the size and the cells' bits.
// * vs_textured / fs_textured: triangle meshes with an image
//   (src/render/mesh.rs, TriangleMesh::texture), the texel times the
//   shaded colour; their image and sampler in bind group 1. Depth and
//   segmentation draw them with fs_depth and fs_main as any mesh.
// * vs_background / fs_background: the background colour and the far depth
//   over the view's scissor, where a page is not cleared (the windows of
//   src/render/device/encode.rs). No vertex buffer.
// * fs_depth / fs_sphere_depth / fs_pattern_depth: the same geometry
//   writing metric depth along the optical axis instead of colour (depth
//   read-back).
// * fs_main / fs_sphere_segment / fs_pattern_segment into an Rgba8Unorm
//   target: the segmentation image. Each instance's colour is then its id
//   (src/render/device/upload.rs), three bytes k/255 with the emissive
//   flag, which shading passes through unchanged and a unorm8 channel
//   stores exactly. Depth and segmentation are not anti-aliased: a pixel
//   is what its centre sees, the same pixels in both.

struct View {
    // clip_from_camera * camera_from_world; see src/render/projection.rs.
    clip_from_world: mat4x4<f32>,
    clip_from_camera: mat4x4<f32>,
    camera_from_world: mat4x4<f32>,
    // fx, fy, cx, cy in pixels (pixel-centre convention).
    intrinsics: vec4<f32>,
    // skew, near, far, unused.
    params: vec4<f32>,
    // The view's rectangle in the atlas page: x, y (framebuffer pixels of
    // its top-left corner), width, height.
    viewport: vec4<f32>,
    // Unit direction towards the light, world frame (xyz).
    direction_to_light: vec4<f32>,
    // The same direction in the camera frame.
    direction_to_light_camera: vec4<f32>,
    // Directional light intensity (rgb).
    directional: vec4<f32>,
    // Ambient intensity (rgb).
    ambient: vec4<f32>,
    // The scene's background colour (rgba).
    background: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;

// Lambert shading of `color.rgb`; an emissive instance (color.a = 0, the
// shading flag of src/render/scene.rs) shows its colour as it is.
fn shade(color: vec4<f32>, n: vec3<f32>, to_light: vec3<f32>) -> vec3<f32> {
    if (color.a < 0.5) {
        return clamp(color.rgb, vec3<f32>(0.0), vec3<f32>(1.0));
    }
    let lambert = max(dot(n, to_light), 0.0);
    let light = view.ambient.rgb + view.directional.rgb * lambert;
    return clamp(color.rgb * light, vec3<f32>(0.0), vec3<f32>(1.0));
}

// The f32 bits of a depth packed into an Rgba8Unorm target (R = low
// byte): float targets are not renderable on every backend (GL), RGBA8 is,
// and k/255 written to a unorm8 channel stores exactly k.
fn pack_depth(depth: f32) -> vec4<f32> {
    return unpack4x8unorm(bitcast<u32>(depth));
}

// ------------------------------------------------------------ background

// One triangle over the whole viewport, at the far plane (depth 1, what a
// clear writes); the scissor keeps it to the view's read window.
@vertex
fn vs_background(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    let corner = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    return vec4<f32>(corner * 2.0 - 1.0, 1.0, 1.0);
}

@fragment
fn fs_background() -> @location(0) vec4<f32> {
    return view.background;
}

// ------------------------------------------------------------ meshes

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) world_from_mesh_0: vec4<f32>,
    @location(3) world_from_mesh_1: vec4<f32>,
    @location(4) world_from_mesh_2: vec4<f32>,
    @location(5) world_from_mesh_3: vec4<f32>,
    @location(6) color: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    // Shaded colour of the front face and of the back face.
    @location(0) front: vec3<f32>,
    @location(1) back: vec3<f32>,
    // Depth along the optical axis: clip w is the camera-frame Z.
    @location(2) depth: f32,
};

@vertex
fn vs_main(in: VertexIn) -> VertexOut {
    return mesh_vertex(in);
}

fn mesh_vertex(in: VertexIn) -> VertexOut {
    let world_from_mesh = mat4x4<f32>(
        in.world_from_mesh_0,
        in.world_from_mesh_1,
        in.world_from_mesh_2,
        in.world_from_mesh_3,
    );
    let world = world_from_mesh * vec4<f32>(in.position, 1.0);
    var out: VertexOut;
    out.clip = view.clip_from_world * world;
    // world_from_mesh is rigid, so its rotation also maps normals.
    let n = normalize((world_from_mesh * vec4<f32>(in.normal, 0.0)).xyz);
    out.front = shade(in.color, n, view.direction_to_light.xyz);
    // Double-sided meshes light the back face with the flipped normal.
    out.back = shade(in.color, -n, view.direction_to_light.xyz);
    out.depth = out.clip.w;
    return out;
}

@fragment
fn fs_main(in: VertexOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    return vec4<f32>(select(in.back, in.front, front_facing), 1.0);
}

@fragment
fn fs_depth(in: VertexOut) -> @location(0) vec4<f32> {
    return pack_depth(in.depth);
}

// ---------------------------------------------------------- textures

// A textured mesh's image (rows from the top), its sampler (trilinear
// through the mipmaps; fs_textured adds the anisotropy) and where
// the image lies on the mesh: uv = (x · a + c, y · b + d) for mesh point
// (x, y, ·), as [a, b, c, d] (src/render/mesh.rs, texture_uv_from_mesh).
@group(1) @binding(0) var texture_image: texture_2d<f32>;
@group(1) @binding(1) var texture_sampler: sampler;
@group(1) @binding(2) var<uniform> uv_from_mesh: vec4<f32>;

struct TexturedOut {
    @builtin(position) clip: vec4<f32>,
    // The shaded instance colour of the front face and of the back face,
    // which the texel multiplies.
    @location(0) front: vec3<f32>,
    @location(1) back: vec3<f32>,
    @location(2) uv: vec2<f32>,
};

@vertex
fn vs_textured(in: VertexIn) -> TexturedOut {
    let mesh = mesh_vertex(in);
    var out: TexturedOut;
    out.clip = mesh.clip;
    out.front = mesh.front;
    out.back = mesh.back;
    out.uv = in.position.xy * uv_from_mesh.xy + uv_from_mesh.zw;
    return out;
}

// The most trilinear taps a pixel's footprint is averaged from.
const MAX_ANISOTROPY: f32 = 16.0;

// The texture averaged over the pixel's footprint, anisotropically: the
// footprint (the parallelogram of the uv derivatives) is cut along its
// longer side into n pieces about as long as its shorter side (n the
// sides' ratio rounded, 1 to 16), and each is one trilinear tap at the
// mip level of a piece, so that a footprint seen at a grazing angle is
// neither aliased along its long side nor blurred across it. The
// sampler's own anisotropic filtering is not used (llvmpipe's moves
// magnified texels by several DN), and the taps take an explicit level
// (in llvmpipe a third cheaper than explicit gradients).
@fragment
fn fs_textured(in: TexturedOut, @builtin(front_facing) front_facing: bool) -> @location(0) vec4<f32> {
    let size = vec2<f32>(textureDimensions(texture_image));
    let du = dpdx(in.uv);
    let dv = dpdy(in.uv);
    let lu = length(du * size);
    let lv = length(dv * size);
    let n = clamp(round(max(lu, lv) / max(min(lu, lv), 1e-6)), 1.0, MAX_ANISOTROPY);
    let along = select(dv, du, lu >= lv);
    // The mip level of a piece: its longer side, in texels.
    let lod = log2(max(max(lu, lv) / n, min(lu, lv)));
    var sum = vec3<f32>(0.0);
    for (var i = 0.0; i < n; i += 1.0) {
        let at = in.uv + along * ((i + 0.5) / n - 0.5);
        sum += textureSampleLevel(texture_image, texture_sampler, at, lod).rgb;
    }
    return vec4<f32>(sum / n * select(in.back, in.front, front_facing), 1.0);
}

// ----------------------------------------------------------- spheres

struct SphereIn {
    @location(0) centre_radius: vec4<f32>,
    @location(1) color: vec4<f32>,
};

struct SphereOut {
    @builtin(position) clip: vec4<f32>,
    // Sphere centre in the camera frame, and radius.
    @location(0) @interpolate(flat) centre_radius: vec4<f32>,
    @location(1) @interpolate(flat) color: vec4<f32>,
};

// A square in the plane through the centre C perpendicular to the ray to
// C, of half-size R |C| / sqrt(|C|² − R²) (the tangent cone's radius
// there) plus two pixels for the anti-aliased edge: its image contains the
// sphere's whole silhouette.
@vertex
fn vs_sphere(in: SphereIn, @builtin(vertex_index) index: u32) -> SphereOut {
    var out: SphereOut;
    let c = (view.camera_from_world * vec4<f32>(in.centre_radius.xyz, 1.0)).xyz;
    let r = in.centre_radius.w;
    out.centre_radius = vec4<f32>(c, r);
    out.color = in.color;
    let distance = length(c);
    if (distance <= r * 1.0001) {
        // The camera is inside the sphere: draw nothing.
        out.clip = vec4<f32>(0.0, 0.0, -1.0, 1.0);
        return out;
    }
    let d = c / distance;
    // An orthonormal basis (a, b) of the plane perpendicular to d.
    var helper = vec3<f32>(0.0, 1.0, 0.0);
    if (abs(d.y) > 0.9) {
        helper = vec3<f32>(1.0, 0.0, 0.0);
    }
    let a = normalize(cross(helper, d));
    let b = cross(d, a);
    let pixel = distance / min(view.intrinsics.x, view.intrinsics.y);
    let half_size = r * distance / sqrt(distance * distance - r * r) + 2.0 * pixel;
    // Two triangles: corners (−,−) (+,−) (+,+) (−,−) (+,+) (−,+).
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, 1.0),
    );
    let corner = corners[index];
    let p = c + half_size * (corner.x * a + corner.y * b);
    out.clip = view.clip_from_camera * vec4<f32>(p, 1.0);
    return out;
}

struct SphereHit {
    // Coverage of the pixel by the silhouette, 0..1.
    coverage: f32,
    // Camera-frame Z of the hit (of the tangent point at the edge).
    depth: f32,
    // Whether the ray through the pixel centre meets the sphere.
    hit: bool,
    // Outward unit normal at the hit, camera frame.
    normal: vec3<f32>,
};

// Casts the ray through the pixel centre at framebuffer position `frag`.
// The model pixel is frag − viewport origin − 0.5 (see projection.rs); its ray is
// p = (x, y, 1) with (x, y) the normalised image point. The ray meets the
// sphere where disc = |p|² R² − |p × C|² ≥ 0 (Lagrange's identity keeps
// this free of cancellation); disc = 0 is the silhouette. The signed
// distance to it in pixels is disc / |∇_(u,v) disc|, and a pixel's
// coverage is that distance + 0.5, clamped (a box filter across a
// straight edge).
fn cast_ray(frag: vec2<f32>, centre_radius: vec4<f32>) -> SphereHit {
    let fx = view.intrinsics.x;
    let fy = view.intrinsics.y;
    let skew = view.params.x;
    let u = frag.x - view.viewport.x - 0.5;
    let v = frag.y - view.viewport.y - 0.5;
    let y = (v - view.intrinsics.w) / fy;
    let x = (u - view.intrinsics.z - skew * y) / fx;
    let p = vec3<f32>(x, y, 1.0);
    let c = centre_radius.xyz;
    let r = centre_radius.w;
    let pp = dot(p, p);
    let pc = dot(p, c);
    let pxc = cross(p, c);
    let disc = pp * r * r - dot(pxc, pxc);
    // ∇_p disc = 2 [(p·C) C − (|C|² − R²) p]; ∂p/∂u = (1/fx, 0, 0),
    // ∂p/∂v = (−skew/(fx fy), 1/fy, 0).
    let g = 2.0 * (pc * c - (dot(c, c) - r * r) * p);
    let du = g.x / fx;
    let dv = (g.y - g.x * skew / fx) / fy;
    let distance_px = disc / max(length(vec2<f32>(du, dv)), 1e-30);
    var out: SphereHit;
    out.coverage = clamp(distance_px + 0.5, 0.0, 1.0);
    out.hit = disc >= 0.0;
    let t = (pc - sqrt(max(disc, 0.0))) / pp;
    out.depth = t;
    out.normal = normalize(t * p - c);
    return out;
}

// The depth-buffer value of camera-frame Z (the third and fourth rows of
// clip_from_camera).
fn depth_value(z: f32) -> f32 {
    let near = view.params.y;
    let far = view.params.z;
    return far / (far - near) * (1.0 - near / z);
}

struct SphereFragment {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_sphere(in: SphereOut) -> SphereFragment {
    let hit = cast_ray(in.clip.xy, in.centre_radius);
    if (hit.coverage <= 0.0) {
        discard;
    }
    let rgb = shade(in.color, hit.normal, view.direction_to_light_camera.xyz);
    var out: SphereFragment;
    // Premultiplied: blended as rgb·a + destination·(1 − a).
    out.color = vec4<f32>(rgb * hit.coverage, hit.coverage);
    out.depth = depth_value(hit.depth);
    return out;
}

struct DepthFragment {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

// The ray through the pixel centre's hit on the sphere; a pixel whose
// centre misses it is discarded (the depth and segmentation passes draw
// spheres without anti-aliasing).
fn sphere_hit_or_discard(in: SphereOut) -> SphereHit {
    let hit = cast_ray(in.clip.xy, in.centre_radius);
    if (!hit.hit) {
        discard;
    }
    return hit;
}

@fragment
fn fs_sphere_depth(in: SphereOut) -> DepthFragment {
    let hit = sphere_hit_or_discard(in);
    return DepthFragment(pack_depth(hit.depth), depth_value(hit.depth));
}

@fragment
fn fs_sphere_segment(in: SphereOut) -> DepthFragment {
    let hit = sphere_hit_or_discard(in);
    return DepthFragment(vec4<f32>(in.color.rgb, 1.0), depth_value(hit.depth));
}

// ---------------------------------------------------------- patterns

struct PatternIn {
    @location(0) world_from_mesh_0: vec4<f32>,
    @location(1) world_from_mesh_1: vec4<f32>,
    @location(2) world_from_mesh_2: vec4<f32>,
    @location(3) world_from_mesh_3: vec4<f32>,
    // The light cells' colour and the dark cells', each with its shading
    // flag.
    @location(4) light: vec4<f32>,
    @location(5) dark: vec4<f32>,
    // Cells per side, a cell's side (m), unused, unused.
    @location(6) columns_cell: vec4<f32>,
    // The light cells: cell i = row · columns + column at bit i % 32 of
    // word i / 32.
    @location(7) bits: vec4<u32>,
};

struct PatternOut {
    @builtin(position) clip: vec4<f32>,
    // Pattern coordinates in cells: x along the columns from the left
    // edge, y along the rows from the top edge (perspective-correct: the
    // pattern is flat).
    @location(0) cells: vec2<f32>,
    @location(1) @interpolate(flat) light: vec3<f32>,
    @location(2) @interpolate(flat) dark: vec3<f32>,
    @location(3) @interpolate(flat) bits: vec4<u32>,
    @location(4) @interpolate(flat) columns: f32,
    @location(5) depth: f32,
};

// The pattern's square with a margin of one cell all round, so that the
// pixels its anti-aliased edge reaches are all drawn; lit once, it is flat.
@vertex
fn vs_pattern(in: PatternIn, @builtin(vertex_index) index: u32) -> PatternOut {
    let world_from_mesh = mat4x4<f32>(
        in.world_from_mesh_0,
        in.world_from_mesh_1,
        in.world_from_mesh_2,
        in.world_from_mesh_3,
    );
    let columns = in.columns_cell.x;
    let cell = in.columns_cell.y;
    // Two triangles, counter-clockwise seen from +z: (−,−) (+,−) (+,+)
    // (−,−) (+,+) (−,+).
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0),
        vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, 1.0),
    );
    let half_cells = 0.5 * columns + 1.0;
    let corner = corners[index] * half_cells;
    let world = world_from_mesh * vec4<f32>(corner * cell, 0.0, 1.0);
    var out: PatternOut;
    out.clip = view.clip_from_world * world;
    out.cells = vec2<f32>(corner.x + 0.5 * columns, 0.5 * columns - corner.y);
    let n = normalize((world_from_mesh * vec4<f32>(0.0, 0.0, 1.0, 0.0)).xyz);
    out.light = shade(in.light, n, view.direction_to_light.xyz);
    out.dark = shade(in.dark, n, view.direction_to_light.xyz);
    out.bits = in.bits;
    out.columns = columns;
    out.depth = out.clip.w;
    return out;
}

// The length of [lo, hi] ∩ [a, b].
fn overlap(lo: f32, hi: f32, a: f32, b: f32) -> f32 {
    return max(0.0, min(hi, b) - max(lo, a));
}

// The pixel's footprint on the pattern, as the box (in cells) spanned by
// the derivatives of the pattern coordinates: its centre and half-size.
fn footprint(cells: vec2<f32>) -> vec4<f32> {
    let half_size = 0.5 * (abs(dpdxFine(cells)) + abs(dpdyFine(cells)));
    return vec4<f32>(cells, max(half_size, vec2<f32>(1e-6)));
}

// The fractions of the footprint box covered by the pattern's square and
// by its light cells: the pattern integrated over the box (a box filter),
// cell by cell (a box spans a few cells unless the pattern is a few
// pixels wide; past 8 × 8 cells the sum is cut short).
fn pattern_coverage(box: vec4<f32>, columns: f32, bits: vec4<u32>) -> vec2<f32> {
    let lo = box.xy - box.zw;
    let hi = box.xy + box.zw;
    let area = 4.0 * box.z * box.w;
    let inside = overlap(lo.x, hi.x, 0.0, columns) * overlap(lo.y, hi.y, 0.0, columns);
    if (inside <= 0.0) {
        return vec2<f32>(0.0, 0.0);
    }
    let n = i32(columns);
    let c0 = max(i32(floor(lo.x)), 0);
    let c1 = min(min(i32(floor(hi.x)), n - 1), c0 + 7);
    let r0 = max(i32(floor(lo.y)), 0);
    let r1 = min(min(i32(floor(hi.y)), n - 1), r0 + 7);
    var light = 0.0;
    for (var r = r0; r <= r1; r += 1) {
        let wy = overlap(lo.y, hi.y, f32(r), f32(r + 1));
        for (var c = c0; c <= c1; c += 1) {
            let i = u32(r * n + c);
            if (((bits[i / 32u] >> (i % 32u)) & 1u) == 1u) {
                light += wy * overlap(lo.x, hi.x, f32(c), f32(c + 1));
            }
        }
    }
    return vec2<f32>(inside, light) / area;
}

@fragment
fn fs_pattern(in: PatternOut) -> @location(0) vec4<f32> {
    let coverage = pattern_coverage(footprint(in.cells), in.columns, in.bits);
    if (coverage.x <= 0.0) {
        discard;
    }
    // Premultiplied: blended as rgb·a + destination·(1 − a).
    let rgb = in.light * coverage.y + in.dark * (coverage.x - coverage.y);
    return vec4<f32>(rgb, coverage.x);
}

// Whether the pixel centre is on the pattern's square: the depth and
// segmentation passes draw patterns without anti-aliasing, as spheres.
fn pattern_at_centre(in: PatternOut) -> bool {
    return all(in.cells >= vec2<f32>(0.0)) && all(in.cells <= vec2<f32>(in.columns));
}

@fragment
fn fs_pattern_depth(in: PatternOut) -> @location(0) vec4<f32> {
    if (!pattern_at_centre(in)) {
        discard;
    }
    return pack_depth(in.depth);
}

@fragment
fn fs_pattern_segment(in: PatternOut) -> @location(0) vec4<f32> {
    if (!pattern_at_centre(in)) {
        discard;
    }
    return vec4<f32>(in.light, 1.0);
}
