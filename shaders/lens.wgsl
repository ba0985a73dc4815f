// The lens pass: every output pixel of a distorted camera is remapped
// through the distortion model into the undistorted image of the same scene
// (rendered at a higher resolution and a wider field), which is sampled
// there. No vertex is distorted: straight edges come out curved however
// large the triangles.
//
// Output pixel (u, v), pixel-centre convention: the distorted normalised
// point is K_out⁻¹ (u, v); undistorting it (fixed-point iteration, as
// cv::undistortPoints; Newton on θ for the fisheye model) gives the ideal
// normalised point the lens images there; K_source takes that to the
// source image.

struct Lens {
    // fx, fy, cx, cy of the output camera, px.
    out_k: vec4<f32>,
    // skew of the output camera, model (0 plumb_bob, 1 fisheye), the
    // output rectangle's first row on its atlas page, unused.
    out_params: vec4<f32>,
    // plumb_bob: k1 k2 p1 p2; fisheye: k1 k2 k3 k4.
    coefficients: vec4<f32>,
    // plumb_bob: k3; unused.
    coefficients2: vec4<f32>,
    // fx, fy, cx, cy of the source (undistorted) image, px.
    source_k: vec4<f32>,
    // skew of the source, its width and height, px; unused.
    source_params: vec4<f32>,
};

@group(0) @binding(0) var source_image: texture_2d<f32>;
@group(0) @binding(1) var source_sampler: sampler;
@group(0) @binding(2) var<uniform> lens: Lens;

@vertex
fn vs_fullscreen(@builtin(vertex_index) index: u32) -> @builtin(position) vec4<f32> {
    // One triangle covering the viewport.
    let x = f32((index << 1u) & 2u) * 2.0 - 1.0;
    let y = f32(index & 2u) * 2.0 - 1.0;
    return vec4<f32>(x, y, 0.0, 1.0);
}

fn undistort(distorted: vec2<f32>) -> vec2<f32> {
    let c = lens.coefficients;
    if (lens.out_params.y < 0.5) {
        let k3 = lens.coefficients2.x;
        var p = distorted;
        for (var i = 0; i < 50; i = i + 1) {
            let r2 = dot(p, p);
            let radial = 1.0 + r2 * (c.x + r2 * (c.y + r2 * k3));
            let dx = 2.0 * c.z * p.x * p.y + c.w * (r2 + 2.0 * p.x * p.x);
            let dy = c.z * (r2 + 2.0 * p.y * p.y) + 2.0 * c.w * p.x * p.y;
            p = vec2<f32>((distorted.x - dx) / radial, (distorted.y - dy) / radial);
        }
        return p;
    }
    let theta_d = length(distorted);
    if (theta_d < 1e-7) {
        return distorted;
    }
    var theta = theta_d;
    for (var i = 0; i < 20; i = i + 1) {
        let t2 = theta * theta;
        let f = theta * (1.0 + t2 * (c.x + t2 * (c.y + t2 * (c.z + t2 * c.w)))) - theta_d;
        let df = 1.0 + t2 * (3.0 * c.x + t2 * (5.0 * c.y + t2 * (7.0 * c.z + t2 * 9.0 * c.w)));
        theta = theta - f / df;
    }
    return distorted * (tan(theta) / theta_d);
}

@fragment
fn fs_lens(@builtin(position) position: vec4<f32>) -> @location(0) vec4<f32> {
    let u = position.x - 0.5;
    let v = position.y - 0.5 - lens.out_params.z;
    let k = lens.out_k;
    let y_d = (v - k.w) / k.y;
    let x_d = (u - k.z - lens.out_params.x * y_d) / k.x;
    let ideal = undistort(vec2<f32>(x_d, y_d));
    let s = lens.source_k;
    let us = s.x * ideal.x + lens.source_params.x * ideal.y + s.z;
    let vs = s.y * ideal.y + s.w;
    let size = lens.source_params.yz;
    let uv = (vec2<f32>(us, vs) + vec2<f32>(0.5, 0.5)) / size;
    return textureSampleLevel(source_image, source_sampler, uv, 0.0);
}
