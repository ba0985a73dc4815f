//! The render stage's tests: shaders, projection to the camera model's
//! pixel grid, marker centroids, determinism, threads, row padding, depth,
//! meshes, atomic PNG saving, and one representative frame to look at.
//!
//! Run with `cargo test --release` (WGPU_BACKEND=gl|vulkan picks a backend).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use nalgebra::{Point3, Vector2, Vector3, Vector4};
use servocell::camera::{Intrinsics, PinholeCamera};
use servocell::geometry::Pose;
use servocell::render::{
    DrawInstance, Frame, Lights, MeshHandle, RenderCamera, RenderError, Renderer, RendererOptions,
    Scene, TriangleMesh, clip_from_camera, frame_png_path, save_frame_png, save_png_atomic,
};

// ---------------------------------------------------------------- helpers

/// One renderer for the whole test binary, shared by all test threads
/// (which is itself a test of sharing it).
fn renderer() -> &'static Renderer {
    static RENDERER: OnceLock<Renderer> = OnceLock::new();
    RENDERER.get_or_init(|| {
        let renderer =
            Renderer::new().expect("a render adapter (see the error for what to install)");
        let info = renderer.adapter_info();
        eprintln!(
            "adapter: {} ({:?}, {:?}, driver {} {}), {}x MSAA",
            info.name,
            info.backend,
            info.device_type,
            info.driver,
            info.driver_info,
            renderer.sample_count()
        );
        renderer
    })
}

fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The camera of a test case: name, size, intrinsics, pose.
struct Case {
    name: &'static str,
    camera: RenderCamera,
    marker_radius: f64,
    depths: [f64; 2],
}

fn cases() -> Vec<Case> {
    let stereo = Intrinsics::new(800.0, 800.0, 319.5, 239.5, 0.0).unwrap();
    // Wrist-like: short focal length, skew, principal point off centre.
    let wrist = Intrinsics::new(300.0, 305.0, 210.3, 140.8, 1.5).unwrap();
    // A width that is not a multiple of 64 (4 * 500 = 2000 bytes a row).
    let odd = Intrinsics::new(620.0, 615.0, 247.2, 190.1, 0.0).unwrap();
    vec![
        Case {
            name: "stereo 640x480 f800",
            camera: RenderCamera::new(
                PinholeCamera::look_along(
                    stereo,
                    Point3::new(0.4, -1.6, 1.1),
                    Vector3::new(-0.4, 1.6, -0.6),
                    -Vector3::z(),
                )
                .unwrap(),
                640,
                480,
            )
            .unwrap(),
            marker_radius: 0.025,
            depths: [1.0, 2.5],
        },
        Case {
            name: "wrist 400x300 f300 skew",
            camera: RenderCamera::new(
                PinholeCamera::look_along(
                    wrist,
                    Point3::new(0.0, 0.0, 1.5),
                    Vector3::new(0.1, 0.2, -1.5),
                    -Vector3::z(),
                )
                .unwrap(),
                400,
                300,
            )
            .unwrap(),
            marker_radius: 0.03,
            depths: [1.0, 1.6],
        },
        Case {
            name: "odd 500x375 f620",
            camera: RenderCamera::new(
                PinholeCamera::look_along(
                    odd,
                    Point3::new(-1.2, -1.0, 1.4),
                    Vector3::new(1.4, 1.1, -1.1),
                    -Vector3::z(),
                )
                .unwrap(),
                500,
                375,
            )
            .unwrap(),
            marker_radius: 0.02,
            depths: [1.0, 2.0],
        },
    ]
}

/// The world point imaged at pixel (u, v) at depth Z.
fn point_at_pixel(camera: &PinholeCamera, u: f64, v: f64, depth: f64) -> Point3<f64> {
    let n = camera
        .intrinsics()
        .normalized_from_pixel(&Vector2::new(u, v));
    camera.world_from_camera() * Point3::new(n.x * depth, n.y * depth, depth)
}

/// The exact centroid and area (pixels) of the image of a sphere. Its
/// silhouette is the section of the tangent cone (apex at the camera
/// centre, axis d through the sphere's centre C, half-angle α with
/// sin α = R/|C|) by the image plane: the normalised points q with
/// p = (q, 1) and (p·d)² = cos²α |p|², the conic pᵀ(d dᵀ − cos²α I)p = 0,
/// i.e. qᵀA q + 2bᵀq + c = 0, an ellipse centred at q₀ = −A⁻¹b with area
/// π |bᵀA⁻¹b − c| / √det A. K is affine on the image plane, so it maps
/// that centroid to the pixel centroid exactly and scales the area by
/// fx·fy. (The centroid is NOT the projection of C: the ellipse is
/// stretched away from the principal point.) Cross-checked against the
/// closed form along the major axis, e (tan(θ+α) + tan(θ−α)) / 2.
fn sphere_silhouette(
    camera: &PinholeCamera,
    centre: &Point3<f64>,
    radius: f64,
) -> (Vector2<f64>, f64) {
    let c = camera.point_in_camera(centre).coords;
    let distance = c.norm();
    let d = c / distance;
    let cos2 = 1.0 - (radius / distance).powi(2);
    let m = d * d.transpose() - nalgebra::Matrix3::identity() * cos2;
    let a = m.fixed_view::<2, 2>(0, 0).into_owned();
    let b = m.fixed_view::<2, 1>(0, 2).into_owned();
    let a_inv = a.try_inverse().unwrap();
    let q0 = -(a_inv * b);
    let k = (b.transpose() * a_inv * b)[(0, 0)] - m[(2, 2)];
    let area = std::f64::consts::PI * k.abs() / a.determinant().sqrt();
    // Cross-check: the midpoint of the major axis.
    let alpha = (radius / distance).asin();
    let theta = d.z.clamp(-1.0, 1.0).acos();
    let rho = d.xy().norm();
    let closed_form = if rho < 1e-15 {
        Vector2::zeros()
    } else {
        d.xy() / rho * (0.5 * ((theta + alpha).tan() + (theta - alpha).tan()))
    };
    assert!((closed_form - q0).norm() < 1e-12, "{closed_form} vs {q0}");
    let intrinsics = camera.intrinsics();
    (
        intrinsics.pixel_from_normalized(&q0),
        area * intrinsics.fx * intrinsics.fy,
    )
}

/// Coverage-weighted centroid of a red marker on a pure green background:
/// a pixel's colour is a·marker + (1−a)·green with marker green = 0 under
/// any shading, so its coverage a is exactly 1 − G/255 (to 8-bit
/// rounding). Returns the centroid and the covered area in pixels.
fn coverage_centroid(frame: &Frame) -> (Vector2<f64>, f64) {
    let (mut sum, mut su, mut sv) = (0.0, 0.0, 0.0);
    for (v, row) in frame.rows().enumerate() {
        for (u, px) in row.chunks_exact(4).enumerate() {
            if px[1] < 255 {
                let a = f64::from(255 - px[1]) / 255.0;
                sum += a;
                su += a * u as f64;
                sv += a * v as f64;
            }
        }
    }
    (Vector2::new(su / sum, sv / sum), sum)
}

const RED: [f32; 4] = [1.0, 0.0, 0.0, 1.0];
const GREEN_BACKGROUND: [f32; 4] = [0.0, 1.0, 0.0, 1.0];

// ---------------------------------------------------------------- device

#[test]
fn renderer_is_send_and_sync() {
    fn shareable<T: Send + Sync>() {}
    shareable::<Renderer>();
    shareable::<servocell::render::Views>();
    shareable::<Frame>();
}

#[test]
fn shaders_parse_and_validate() {
    let renderer = renderer();
    renderer
        .validate_wgsl("scene.wgsl", include_str!("../../shaders/scene.wgsl"))
        .expect("the scene shader validates");
    // A syntax error and a type error are both caught, with naga's message.
    let syntax = renderer
        .validate_wgsl("broken.wgsl", "fn main( {")
        .unwrap_err();
    assert!(matches!(syntax, RenderError::Shader { .. }), "{syntax}");
    assert!(syntax.to_string().contains("broken.wgsl"), "{syntax}");
    let types = renderer
        .validate_wgsl(
            "types.wgsl",
            "fn f() -> f32 { return vec2<f32>(1.0, 2.0); }",
        )
        .unwrap_err();
    assert!(matches!(types, RenderError::Shader { .. }), "{types}");
}

#[test]
fn no_adapter_is_a_clear_error_not_a_panic() {
    // Neither backend is compiled in on Linux, so no adapter can exist.
    let error = Renderer::with_options(RendererOptions {
        backends: Some(wgpu::Backends::METAL | wgpu::Backends::DX12),
        ..Default::default()
    })
    .unwrap_err();
    let message = error.to_string();
    assert!(matches!(error, RenderError::NoAdapter { .. }), "{message}");
    for needle in [
        "libegl1",
        "libgl1-mesa-dri",
        "mesa-vulkan-drivers",
        "WGPU_BACKEND",
    ] {
        assert!(message.contains(needle), "{needle} missing from: {message}");
    }
}

#[test]
fn renderers_can_be_created_and_used_in_parallel_threads() {
    let frames: Vec<Frame> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..2)
            .map(|_| {
                s.spawn(|| {
                    let renderer = Renderer::new().unwrap();
                    let (scene, camera) = marker_scene(&renderer, 0.0);
                    renderer.render_frame(&scene, &camera).unwrap()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(frames[0], frames[1]);
}

// ------------------------------------------------------------ projection

#[test]
fn projection_matrix_maps_points_to_model_pixels_plus_half() {
    // In framebuffer coordinates the centre of model pixel (u, v) is
    // (u + 0.5, v + 0.5); the viewport maps NDC to x = (x+1) W/2,
    // y = (1−y) H/2, depth z/w in 0..1.
    for case in cases() {
        let cam = &case.camera;
        let k = cam.camera.intrinsics();
        let m = clip_from_camera(k, cam.width, cam.height, cam.near, cam.far);
        for (i, p) in [
            [0.1, -0.2, 1.3],
            [-0.5, 0.4, 2.0],
            [0.03, 0.07, 0.2],
            [1.0, 1.0, 10.0],
        ]
        .iter()
        .enumerate()
        {
            let p = Point3::from(*p);
            let clip = m * Vector4::new(p.x, p.y, p.z, 1.0);
            let ndc = clip.xyz() / clip.w;
            let x_fb = (ndc.x + 1.0) * f64::from(cam.width) / 2.0;
            let y_fb = (1.0 - ndc.y) * f64::from(cam.height) / 2.0;
            let model = cam.camera.pixel_of_camera_point(&p);
            assert!(
                (x_fb - (model.x + 0.5)).abs() < 1e-9,
                "{} point {i}",
                case.name
            );
            assert!(
                (y_fb - (model.y + 0.5)).abs() < 1e-9,
                "{} point {i}",
                case.name
            );
            assert!(clip.w == p.z);
            assert!((0.0..=1.0).contains(&ndc.z));
        }
        // Near maps to depth 0, far to 1.
        let near = m * Vector4::new(0.0, 0.0, cam.near, 1.0);
        let far = m * Vector4::new(0.0, 0.0, cam.far, 1.0);
        assert!((near.z / near.w).abs() < 1e-12);
        assert!((far.z / far.w - 1.0).abs() < 1e-12);
    }
}

/// A straight edge placed exactly on the boundary between two pixel
/// columns (model u = 99.5) must leave column 99 fully covered and column
/// 100 empty. A half-pixel error in the projection would half-cover one of
/// them, and MSAA would show it as an intermediate value.
#[test]
fn an_edge_on_a_pixel_boundary_covers_whole_pixels() {
    let renderer = renderer();
    let k = Intrinsics::new(500.0, 500.0, 159.5, 119.5, 0.0).unwrap();
    let camera = PinholeCamera::look_along(
        k,
        Point3::origin(),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.0, 1.0, 0.0),
    )
    .unwrap(); // world = camera frame
    let view = RenderCamera::new(camera, 320, 240).unwrap();
    let depth = 2.0;
    // Left edge of a big box face at u = 99.5 and top edge at v = 59.5,
    // both on the principal point's side of the edge, so the slab's side
    // faces are hidden.
    let x_edge = (99.5 - k.cx) / k.fx * depth;
    let y_edge = (59.5 - k.cy) / k.fy * depth;
    let size = 4.0;
    let slab = renderer
        .upload_mesh(&TriangleMesh::cuboid([size, size, 0.01]))
        .unwrap();
    let mut scene = Scene::new();
    scene.background = [0.0, 0.0, 0.0, 1.0];
    scene.lights = Lights::unlit();
    scene.add(
        slab,
        Pose::translation(x_edge + size / 2.0, y_edge + size / 2.0, depth + 0.005),
        [1.0, 1.0, 1.0, 1.0],
    );
    let frame = renderer.render_frame(&scene, &view).unwrap();
    for v in 0..240 {
        let expected_row = v >= 60;
        assert_eq!(frame.pixel(99, v)[0], 0, "row {v} col 99");
        assert_eq!(
            frame.pixel(100, v)[0],
            if expected_row { 255 } else { 0 },
            "row {v} col 100"
        );
    }
    for u in 0..320 {
        let expected_col = u >= 100;
        assert_eq!(frame.pixel(u, 59)[0], 0, "col {u} row 59");
        assert_eq!(
            frame.pixel(u, 60)[0],
            if expected_col { 255 } else { 0 },
            "col {u} row 60"
        );
    }
}

// --------------------------------------------------------------- markers

/// A sphere marker at many known positions across the image (centre up to
/// its radius + 3 px from the border) for three cameras: the
/// coverage-weighted centroid of its pixels is within 0.25 px of the exact
/// centroid of the sphere's silhouette (see `sphere_silhouette`:
/// we compare with the exact ellipse centroid rather than the projection
/// of the centre, whose perspective bias reaches 0.1 px near the borders
/// of the 800 px camera; the bias is printed).
#[test]
fn marker_centroids_match_the_camera_model() {
    marker_centroids(renderer(), true);
}

/// The same with the spheres drawn as triangle meshes (1280 triangles),
/// anti-aliased by 4x MSAA.
#[test]
fn triangle_sphere_centroids_match_the_camera_model_with_msaa() {
    let renderer = msaa_renderer();
    assert_eq!(renderer.sample_count(), 4, "the adapter offers no 4x MSAA");
    marker_centroids(renderer, false);
}

fn msaa_renderer() -> &'static Renderer {
    static RENDERER: OnceLock<Renderer> = OnceLock::new();
    RENDERER.get_or_init(|| {
        Renderer::with_options(RendererOptions {
            msaa_samples: 4,
            ..Default::default()
        })
        .unwrap()
    })
}

fn marker_centroids(renderer: &Renderer, exact: bool) {
    let kind = if exact {
        "exact sphere"
    } else {
        "triangle sphere"
    };
    for case in cases() {
        let cam = &case.camera;
        let mut views = renderer.create_views();
        let id = views.add("marker", *cam).unwrap();
        let mut scene = Scene::new();
        scene.background = GREEN_BACKGROUND;
        let r = case.marker_radius;
        let mesh = if exact {
            TriangleMesh::sphere(r)
        } else {
            TriangleMesh::sphere_with_subdivisions(r, 3)
        };
        assert_eq!(mesh.exact_sphere.is_some(), exact);
        let sphere = renderer.upload_mesh(&mesh).unwrap();
        let marker = scene.add(sphere, Pose::identity(), RED);
        let (w, h) = (f64::from(cam.width), f64::from(cam.height));
        let k = cam.camera.intrinsics();
        let (nu, nv) = (7, 5);
        let mut worst: f64 = 0.0;
        let mut worst_bias: f64 = 0.0;
        let mut sum_sq = 0.0;
        let mut count = 0;
        for j in 0..nv {
            for i in 0..nu {
                let depth =
                    case.depths[0] + (case.depths[1] - case.depths[0]) * ((i + j) % 4) as f64 / 3.0;
                let radius_px = k.fx.max(k.fy) * r / depth * 1.15;
                let margin = radius_px + 3.0;
                let u = margin + (w - 1.0 - 2.0 * margin) * i as f64 / (nu - 1) as f64;
                let v = margin + (h - 1.0 - 2.0 * margin) * j as f64 / (nv - 1) as f64;
                let centre = point_at_pixel(&cam.camera, u, v, depth);
                scene.set_pose(marker, Pose::translation(centre.x, centre.y, centre.z));
                renderer.render(&scene, &mut views).unwrap();
                let frame = views.frame(id);
                // Fully inside: no marker pixel on the border.
                for x in 0..cam.width {
                    assert_eq!(frame.pixel(x, 0)[1], 255, "{} touches the top", case.name);
                    assert_eq!(frame.pixel(x, cam.height - 1)[1], 255);
                }
                for y in 0..cam.height {
                    assert_eq!(frame.pixel(0, y)[1], 255, "{} touches the left", case.name);
                    assert_eq!(frame.pixel(cam.width - 1, y)[1], 255);
                }
                let (measured, area) = coverage_centroid(frame);
                let (exact, expected_area) = sphere_silhouette(&cam.camera, &centre, r);
                let projected = cam.camera.project(&centre).unwrap();
                assert!(
                    (area / expected_area - 1.0).abs() < 0.03,
                    "{}: area {area:.1} px, about {expected_area:.1} expected",
                    case.name
                );
                let error = (measured - exact).norm();
                sum_sq += error * error;
                count += 1;
                worst = worst.max(error);
                worst_bias = worst_bias.max((exact - projected).norm());
                assert!(
                    error < 0.25,
                    "{kind}, {}: marker at ({u:.1}, {v:.1}) depth {depth}: centroid ({:.3}, {:.3}), \
                     silhouette centroid ({:.3}, {:.3}), error {error:.3} px",
                    case.name,
                    measured.x,
                    measured.y,
                    exact.x,
                    exact.y
                );
            }
        }
        eprintln!(
            "{kind}, {}: {count} positions, centroid error max {worst:.3} px, rms {:.3} px; \
             perspective bias of the centre's projection up to {worst_bias:.3} px",
            case.name,
            (sum_sq / f64::from(count)).sqrt()
        );
    }
}

/// Red, green and blue markers keep their hue under Lambert shading (the
/// vision stage tells them apart by colour).
#[test]
fn shaded_markers_keep_their_colours() {
    let renderer = renderer();
    let sphere = renderer.upload_mesh(&TriangleMesh::sphere(0.03)).unwrap();
    let case = &cases()[0];
    let cam = &case.camera;
    let mut scene = Scene::new();
    scene.background = [0.5, 0.5, 0.5, 1.0];
    let colours = [
        [0.9, 0.1, 0.1, 1.0],
        [0.1, 0.8, 0.1, 1.0],
        [0.1, 0.2, 0.9, 1.0],
    ];
    let mut centres = Vec::new();
    for (i, colour) in colours.iter().enumerate() {
        let c = point_at_pixel(&cam.camera, 200.0 + 120.0 * i as f64, 240.0, 1.5);
        scene.add(sphere, Pose::translation(c.x, c.y, c.z), *colour);
        centres.push(cam.camera.project(&c).unwrap());
    }
    let frame = renderer.render_frame(&scene, cam).unwrap();
    for (channel, centre) in centres.iter().enumerate() {
        // Every pixel well inside the marker: its channel dominates.
        for dv in -8i32..=8 {
            for du in -8i32..=8 {
                if du * du + dv * dv > 64 {
                    continue;
                }
                let px = frame.pixel(
                    (centre.x.round() as i32 + du) as u32,
                    (centre.y.round() as i32 + dv) as u32,
                );
                let own = f64::from(px[channel]);
                let others = (0..3).filter(|&c| c != channel).map(|c| f64::from(px[c]));
                for other in others {
                    assert!(own > 2.0 * other, "marker {channel} pixel {px:?}");
                }
                assert!(own > 60.0, "marker {channel} too dark: {px:?}");
            }
        }
    }
}

fn marker_scene(renderer: &Renderer, shift: f64) -> (Scene, RenderCamera) {
    let case = &cases()[0];
    let sphere = renderer.upload_mesh(&TriangleMesh::sphere(0.025)).unwrap();
    let cube = renderer
        .upload_mesh(&TriangleMesh::cuboid([0.1, 0.2, 0.3]))
        .unwrap();
    let mut scene = Scene::new();
    let c = point_at_pixel(&case.camera.camera, 300.0 + shift, 200.0, 1.4);
    scene.add(sphere, Pose::translation(c.x, c.y, c.z), RED);
    scene.add(
        cube,
        Pose::new(
            Vector3::new(0.1, 0.0, 0.4),
            Vector3::new(0.2, 0.3, 0.5 + shift),
        ),
        [0.9, 0.5, 0.1, 1.0],
    );
    (scene, case.camera)
}

#[test]
fn rendering_is_deterministic_and_poses_matter() {
    let renderer = renderer();
    let (scene, camera) = marker_scene(renderer, 0.0);
    let mut views = renderer.create_views();
    let id = views.add("a", camera).unwrap();
    renderer.render(&scene, &mut views).unwrap();
    let first = views.frame(id).clone();
    renderer.render(&scene, &mut views).unwrap();
    assert!(
        first == *views.frame(id),
        "same scene, same camera, different bytes"
    );
    assert_eq!(first, renderer.render_frame(&scene, &camera).unwrap());
    let (moved, _) = marker_scene(renderer, 0.3);
    renderer.render(&moved, &mut views).unwrap();
    assert!(
        first != *views.frame(id),
        "a moved object did not change the image"
    );
    // Moving the camera changes it too; moving it back restores it.
    let pose = *camera.camera.world_from_camera();
    views
        .set_camera(
            id,
            camera
                .camera
                .with_pose(Pose::translation(0.01, 0.0, 0.0) * pose),
        )
        .unwrap();
    renderer.render(&scene, &mut views).unwrap();
    assert!(first != *views.frame(id));
    views.set_camera(id, camera.camera).unwrap();
    renderer.render(&scene, &mut views).unwrap();
    assert!(first == *views.frame(id));
}

#[test]
fn several_threads_render_at_once() {
    let renderer = renderer();
    let shifts = [0.0, 0.05, 0.1, 0.15];
    let reference: Vec<Frame> = shifts
        .iter()
        .map(|&s| {
            let (scene, camera) = marker_scene(renderer, s);
            renderer.render_frame(&scene, &camera).unwrap()
        })
        .collect();
    let parallel: Vec<Vec<Frame>> = std::thread::scope(|scope| {
        let handles: Vec<_> = shifts
            .iter()
            .map(|&s| {
                scope.spawn(move || {
                    let (scene, camera) = marker_scene(renderer, s);
                    let mut views = renderer.create_views();
                    let id = views.add("t", camera).unwrap();
                    (0..10)
                        .map(|_| {
                            renderer.render(&scene, &mut views).unwrap();
                            views.frame(id).clone()
                        })
                        .collect()
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (frames, expected) in parallel.iter().zip(&reference) {
        for frame in frames {
            assert!(frame == expected, "a concurrent render differs");
        }
    }
}

#[test]
fn many_cameras_of_different_sizes_in_one_render() {
    let renderer = renderer();
    let sphere = renderer.upload_mesh(&TriangleMesh::sphere(0.025)).unwrap();
    let mut scene = Scene::new();
    scene.background = GREEN_BACKGROUND;
    let centre = Point3::new(0.05, 0.02, 0.45);
    scene.add(sphere, Pose::translation(centre.x, centre.y, centre.z), RED);
    let mut views = renderer.create_views();
    let ids: Vec<_> = cases()
        .iter()
        .enumerate()
        .map(|(i, c)| views.add(format!("cam{i}"), c.camera).unwrap())
        .collect();
    let stats = renderer.render(&scene, &mut views).unwrap();
    assert_eq!(stats.draw_calls, 3);
    let views_frames: Vec<Frame> = ids.iter().map(|&id| views.frame(id).clone()).collect();
    for (id, case) in ids.iter().zip(cases()) {
        let frame = views.frame(*id);
        assert_eq!(
            (frame.width(), frame.height()),
            (case.camera.width, case.camera.height)
        );
        let (measured, _) = coverage_centroid(frame);
        let (exact, _) = sphere_silhouette(&case.camera.camera, &centre, 0.025);
        assert!(
            (measured - exact).norm() < 0.25,
            "{}: {measured} vs {exact}",
            case.name
        );
    }
    // The zero-copy variant lends the same pixels straight from the mapped
    // atlas page.
    let mut seen = 0;
    renderer
        .render_with(&scene, &mut views, |id, view| {
            let frame = views_frames[id.0].clone();
            assert_eq!(
                (view.width(), view.height()),
                (frame.width(), frame.height())
            );
            assert_eq!(view.stride_bytes() % 256, 0);
            for v in 0..view.height() {
                assert_eq!(view.row(v).unwrap(), frame.row(v), "view {} row {v}", id.0);
            }
            seen += 1;
        })
        .unwrap();
    assert_eq!(seen, 3);
    assert!(views.add("cam0", cases()[0].camera).is_err());
    assert!(views.add("a/b", cases()[0].camera).is_err());
}

#[test]
fn an_unknown_mesh_handle_is_an_error() {
    let renderer = renderer();
    let other = Renderer::with_options(RendererOptions {
        msaa_samples: 1,
        ..Default::default()
    })
    .unwrap();
    assert_eq!(other.sample_count(), 1);
    // Distinct meshes (an equal one would get the first one's handle).
    for size in 1..=300 {
        other
            .upload_mesh(&TriangleMesh::plane(f64::from(size), 1.0))
            .unwrap();
    }
    let foreign = other.upload_mesh(&TriangleMesh::plane(301.0, 1.0)).unwrap();
    let mut scene = Scene::new();
    scene.instances.push(DrawInstance {
        mesh: foreign,
        world_from_mesh: Pose::identity(),
        color: RED,
        emissive: false,
    });
    let camera = cases()[0].camera;
    assert!(
        renderer.mesh_count() <= foreign.index(),
        "upload more meshes to `other`"
    );
    let error = renderer.render_frame(&scene, &camera).unwrap_err();
    assert!(matches!(error, RenderError::UnknownMesh { .. }), "{error}");
    // Without MSAA, triangle meshes have hard edges (coverage 0 or 1)...
    let mut scene = Scene::new();
    scene.background = GREEN_BACKGROUND;
    let s = other
        .upload_mesh(&TriangleMesh::sphere_with_subdivisions(0.03, 3))
        .unwrap();
    let c = point_at_pixel(&camera.camera, 320.0, 240.0, 1.2);
    scene.add(s, Pose::translation(c.x, c.y, c.z), RED);
    let frame = other.render_frame(&scene, &camera).unwrap();
    let greens = |f: &Frame| {
        f.rows()
            .flat_map(|r| r.chunks_exact(4))
            .map(|p| p[1])
            .collect::<Vec<_>>()
    };
    assert!(greens(&frame).iter().all(|&g| g == 0 || g == 255));
    // ...but exact spheres are anti-aliased analytically.
    scene.instances[0].mesh = other.upload_mesh(&TriangleMesh::sphere(0.03)).unwrap();
    let frame = other.render_frame(&scene, &camera).unwrap();
    let partial = greens(&frame)
        .iter()
        .filter(|&&g| g != 0 && g != 255)
        .count();
    assert!(partial > 50, "{partial} anti-aliased edge pixels");
}

// ------------------------------------------------------------- read-back

#[test]
fn padded_rows_round_trip() {
    // Widths whose 4*width is not a multiple of 256.
    for (w, h) in [(37u32, 5u32), (500, 3), (333, 7), (1, 1), (64, 2)] {
        let pixels: Vec<u8> = (0..w * h * 4).map(|i| (i * 7 % 251) as u8).collect();
        let image = image::RgbaImage::from_raw(w, h, pixels).unwrap();
        let frame = Frame::from_rgba_image(&image);
        assert_eq!(frame.stride_bytes() % 256, 0);
        assert!(frame.stride_bytes() >= 4 * w as usize);
        assert_eq!(frame.data().len(), frame.stride_bytes() * h as usize);
        assert_eq!(frame.to_rgba_image(), image);
        for v in 0..h {
            for u in 0..w {
                assert_eq!(frame.pixel(u, v), image.get_pixel(u, v).0);
            }
        }
        let view = frame.rgba_view().unwrap();
        assert_eq!(
            (view.width(), view.height(), view.stride_bytes()),
            (w, h, frame.stride_bytes())
        );
    }
}

/// A rendered frame 333 px wide (1332 bytes a row, padded to 1536): a
/// vertical edge at a known column must be at the same column in every
/// row, and the frame must match the camera-model geometry in the last
/// column too (a wrong stride would shear the image).
#[test]
fn rendered_frames_with_padded_rows_are_not_sheared() {
    let renderer = renderer();
    // The edge lies left of the principal point, so the slab's side face
    // (at the edge, facing away from the axis) is hidden.
    let k = Intrinsics::new(400.0, 400.0, 250.0, 100.0, 0.0).unwrap();
    let camera = PinholeCamera::look_along(
        k,
        Point3::origin(),
        Vector3::new(0.0, 0.0, 1.0),
        Vector3::new(0.0, 1.0, 0.0),
    )
    .unwrap();
    let view = RenderCamera::new(camera, 333, 201).unwrap();
    let slab = renderer
        .upload_mesh(&TriangleMesh::cuboid([4.0, 4.0, 0.01]))
        .unwrap();
    let mut scene = Scene::new();
    scene.background = [0.0, 0.0, 0.0, 1.0];
    scene.lights = Lights::unlit();
    // Left edge on the boundary between columns 210 and 211.
    let x_edge = (210.5 - k.cx) / k.fx * 2.0;
    scene.add(
        slab,
        Pose::translation(x_edge + 2.0, 0.0, 2.005),
        [0.2, 0.4, 1.0, 1.0],
    );
    let frame = renderer.render_frame(&scene, &view).unwrap();
    assert_eq!(frame.stride_bytes(), 1536);
    let expected = [51u8, 102, 255, 255];
    for v in 0..201 {
        assert_eq!(frame.pixel(210, v), [0, 0, 0, 255], "row {v}");
        assert_eq!(frame.pixel(211, v), expected, "row {v}");
        assert_eq!(frame.pixel(332, v), expected, "row {v}");
        let row = frame.row(v);
        assert_eq!(row.len(), 333 * 4);
        assert_eq!(&row[row.len() - 4..], &expected);
    }
    let image = frame.to_rgba_image();
    assert_eq!(image.get_pixel(332, 200).0, expected);
    assert_eq!(image.get_pixel(0, 0).0, [0, 0, 0, 255]);
}

/// A 30 cm cube and a 5 cm ball, uploaded.
fn slab_and_ball(renderer: &Renderer) -> (MeshHandle, MeshHandle) {
    let slab = TriangleMesh::cuboid([0.3, 0.3, 0.3]);
    let ball = TriangleMesh::sphere(0.05);
    (
        renderer.upload_mesh(&slab).unwrap(),
        renderer.upload_mesh(&ball).unwrap(),
    )
}

#[test]
fn depth_read_back_is_metric_depth_along_the_optical_axis() {
    let renderer = renderer();
    let case = &cases()[1]; // skewed wrist camera
    let cam = &case.camera;
    let (slab, sphere) = slab_and_ball(renderer);
    let mut scene = Scene::new();
    // A box face-on to the camera, its near face at depth 1.2.
    let rotation = cam.camera.world_from_camera().rotation;
    let box_centre = point_at_pixel(&cam.camera, 100.0, 150.0, 1.35);
    scene.add(
        slab,
        Pose::from_parts(box_centre.coords.into(), rotation),
        [1.0; 4],
    );
    let sphere_centre = point_at_pixel(&cam.camera, 300.0, 150.0, 1.0);
    scene.add(
        sphere,
        Pose::translation(sphere_centre.x, sphere_centre.y, sphere_centre.z),
        RED,
    );
    let depth = renderer.render_depth(&scene, cam).unwrap();
    assert_eq!((depth.width, depth.height), (400, 300));
    for (u, v) in [(100, 150), (90, 140), (110, 160)] {
        let z = depth.depth(u, v).expect("the box is there");
        assert!(
            (f64::from(z) - 1.2).abs() < 1e-4,
            "box depth {z} at ({u}, {v})"
        );
    }
    // Sphere: the ray through the pixel of its centre meets it at distance
    // |C| - R, i.e. depth (|C| - R) cos(angle to the axis).
    let c = cam.camera.point_in_camera(&sphere_centre).coords;
    let expected = (c.norm() - 0.05) * c.z / c.norm();
    let z = depth.depth(300, 150).unwrap();
    assert!(
        (f64::from(z) - expected).abs() < 2e-3,
        "sphere depth {z} vs {expected}"
    );
    assert_eq!(depth.depth(5, 5), None);
}

/// The segmentation image labels each pixel with the instance its centre
/// sees first: two instances of one mesh (one draw group) apart, an exact
/// sphere in front of a box exactly where the ray through the pixel centre
/// meets it (against the analytic ray-sphere test, f64), a pattern exactly
/// where that ray meets its square, and nothing exactly where the depth
/// image has nothing.
#[test]
fn the_segmentation_image_labels_each_pixel_with_the_instance_it_sees() {
    use servocell::render::CellPattern;
    let renderer = renderer();
    let case = &cases()[1]; // skewed wrist camera
    let cam = &case.camera;
    let (slab, sphere) = slab_and_ball(renderer);
    let pattern = renderer
        .upload_mesh(&TriangleMesh::cell_pattern(CellPattern {
            columns: 4,
            cell_m: 0.02,
            light: (0..16).map(|i| i % 3 == 0).collect(),
            dark_rgba: [0.1, 0.1, 0.1, 1.0],
        }))
        .unwrap();
    let rotation = cam.camera.world_from_camera().rotation;
    let at = |u: f64, v: f64, depth: f64| {
        Pose::from_parts(
            point_at_pixel(&cam.camera, u, v, depth).coords.into(),
            rotation,
        )
    };
    let mut scene = Scene::new();
    let left_box = scene.add(slab, at(100.0, 150.0, 1.35), [1.0; 4]);
    let right_box = scene.add(slab, at(330.0, 150.0, 1.55), [0.5; 4]);
    let sphere_centre = point_at_pixel(&cam.camera, 150.0, 150.0, 1.0);
    let ball = scene.add(
        sphere,
        Pose::translation(sphere_centre.x, sphere_centre.y, sphere_centre.z),
        RED,
    );
    // The pattern faces the camera: its +z towards it.
    let facing = rotation
        * nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let pattern_pose = Pose::from_parts(
        point_at_pixel(&cam.camera, 230.0, 60.0, 0.9).coords.into(),
        facing,
    );
    let tag = scene.add(pattern, pattern_pose, [0.9, 0.9, 0.9, 1.0]);

    let labels = renderer.render_segmentation(&scene, cam).unwrap();
    let depth = renderer.render_depth(&scene, cam).unwrap();
    assert_eq!((labels.width, labels.height), (depth.width, depth.height));
    let c = cam.camera.point_in_camera(&sphere_centre).coords;
    let k = cam.camera.intrinsics();
    let tag_from_camera = pattern_pose.inverse() * cam.camera.world_from_camera();
    let mut seen = std::collections::BTreeMap::new();
    let mut near_the_edge = 0;
    for v in 0..labels.height {
        for u in 0..labels.width {
            let label = labels.instance(u, v);
            assert_eq!(
                label.is_some(),
                depth.depth(u, v).is_some(),
                "pixel ({u}, {v}): label {label:?}, depth {:?}",
                depth.depth(u, v)
            );
            *seen.entry(label).or_insert(0) += 1;
            // The ray through the pixel centre (at integer coordinates),
            // camera frame.
            let y = (f64::from(v) - k.cy) / k.fy;
            let x = (f64::from(u) - k.cx - k.skew * y) / k.fx;
            let ray = Vector3::new(x, y, 1.0).normalize();
            let miss = (c - ray * c.dot(&ray)).norm() - 0.05;
            if miss.abs() < 2e-5 {
                near_the_edge += 1;
                continue;
            }
            if miss < 0.0 {
                assert_eq!(label, Some(ball), "pixel ({u}, {v}) is on the ball");
            } else {
                assert_ne!(label, Some(ball), "pixel ({u}, {v}) misses the ball");
            }
            // Where the ray meets the pattern's plane, in the pattern's
            // frame: on its 8 cm square or not (it is nearer than the rest).
            let origin = tag_from_camera.translation.vector;
            let direction = tag_from_camera.rotation * ray;
            let on_plane = origin - direction * (origin.z / direction.z);
            let outside = on_plane.x.abs().max(on_plane.y.abs()) - 0.04;
            if outside.abs() < 2e-5 {
                near_the_edge += 1;
            } else if outside < 0.0 {
                assert_eq!(label, Some(tag), "pixel ({u}, {v}) is on the pattern");
            } else {
                assert_ne!(label, Some(tag), "pixel ({u}, {v}) misses the pattern");
            }
        }
    }
    for id in [left_box, right_box, ball, tag] {
        assert!(
            seen.get(&Some(id)).copied().unwrap_or(0) > 200,
            "{id:?} labels too few pixels: {seen:?}"
        );
    }
    assert!(seen.get(&None).copied().unwrap_or(0) > 1000, "{seen:?}");
    assert_eq!(
        seen.len(),
        5,
        "only the four instances and nothing: {seen:?}"
    );
    assert!(
        near_the_edge < 40,
        "{near_the_edge} pixels at the ball's edge"
    );
    assert_eq!(labels.instance(5, 5), None);
}

// --------------------------------------------------------------- meshes

fn signed_volume(mesh: &TriangleMesh) -> f64 {
    mesh.indices
        .chunks_exact(3)
        .map(|t| {
            let p = |i: u32| Vector3::from(mesh.positions[i as usize].map(f64::from));
            p(t[0]).dot(&p(t[1]).cross(&p(t[2]))) / 6.0
        })
        .sum()
}

fn bounds(mesh: &TriangleMesh) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

#[test]
fn primitives_are_closed_outward_and_the_right_size() {
    let b = TriangleMesh::cuboid([0.2, 0.4, 0.6]);
    b.validate("box").unwrap();
    assert_eq!(b.triangle_count(), 12);
    assert!((signed_volume(&b) - 0.048).abs() < 1e-6);
    assert_eq!(bounds(&b), ([-0.1, -0.2, -0.3], [0.1, 0.2, 0.3]));

    let c = TriangleMesh::cylinder(0.05, 0.3);
    c.validate("cylinder").unwrap();
    let (lo, hi) = bounds(&c);
    assert!((lo[2] + 0.15).abs() < 1e-7 && (hi[2] - 0.15).abs() < 1e-7);
    assert!((hi[0] - 0.05).abs() < 1e-7);
    let polygon = 0.5 * 48.0 * (std::f64::consts::TAU / 48.0).sin() * 0.05f64.powi(2) * 0.3;
    assert!(
        (signed_volume(&c) - polygon).abs() < 1e-6,
        "{}",
        signed_volume(&c)
    );

    let r = 0.025;
    let s = TriangleMesh::sphere(r);
    s.validate("sphere").unwrap();
    assert_eq!(s.triangle_count(), 1280);
    let sphere_volume = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let v = signed_volume(&s);
    assert!(
        v > 0.0 && (v / sphere_volume - 1.0).abs() < 0.01,
        "{v} vs {sphere_volume}"
    );
    // Roundness: every face's plane lies at least 0.995 r from the centre,
    // so a 10 px marker's silhouette is within 0.05 px of a circle.
    let mut closest = f64::INFINITY;
    for t in s.indices.chunks_exact(3) {
        let p = |i: u32| Vector3::from(s.positions[i as usize].map(f64::from));
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        let n = (b - a).cross(&(c - a)).normalize();
        closest = closest.min(n.dot(&a));
    }
    eprintln!("sphere faces at least {:.5} r from the centre", closest / r);
    assert!(closest / r > 0.995);

    let p = TriangleMesh::plane(2.0, 1.0);
    p.validate("plane").unwrap();
    // Normals agree with the winding (counter-clockwise from outside).
    for mesh in [&b, &c, &s, &p] {
        for t in mesh.indices.chunks_exact(3) {
            let q = |i: u32| Vector3::from(mesh.positions[i as usize].map(f64::from));
            let face = (q(t[1]) - q(t[0])).cross(&(q(t[2]) - q(t[0])));
            let normal = Vector3::from(mesh.normals[t[0] as usize].map(f64::from));
            assert!(face.dot(&normal) > 0.0);
        }
    }
    assert!(
        TriangleMesh::new(vec![[0.0; 3]], vec![[0.0, 0.0, 1.0]], vec![0, 0, 1], false).is_err()
    );
}

#[test]
fn mesh_files_load_with_scale_and_errors_name_the_file() {
    let dir = scratch_dir("meshes");
    let obj = dir.join("tetra.obj");
    std::fs::write(
        &obj,
        "# a tetrahedron\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    )
    .unwrap();
    let stl = dir.join("tetra.stl");
    let facet = |n: [f32; 3], a: [f32; 3], b: [f32; 3], c: [f32; 3]| {
        format!(
            "facet normal {} {} {}\nouter loop\nvertex {} {} {}\nvertex {} {} {}\nvertex {} {} {}\nendloop\nendfacet\n",
            n[0], n[1], n[2], a[0], a[1], a[2], b[0], b[1], b[2], c[0], c[1], c[2]
        )
    };
    let (o, x, y, z) = (
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    );
    let s3 = 1.0 / 3f32.sqrt();
    let stl_text = format!(
        "solid tetra\n{}{}{}{}endsolid tetra\n",
        facet([0.0, 0.0, -1.0], o, y, x),
        facet([0.0, -1.0, 0.0], o, x, z),
        facet([-1.0, 0.0, 0.0], o, z, y),
        facet([s3, s3, s3], x, y, z)
    );
    std::fs::write(&stl, stl_text).unwrap();
    let dae = dir.join("triangle.dae");
    std::fs::write(
        &dae,
        r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tri-mesh" name="tri">
      <mesh>
        <source id="tri-positions">
          <float_array id="tri-positions-array" count="9">0 0 0 100 0 0 0 100 0</float_array>
          <technique_common>
            <accessor source="#tri-positions-array" count="3" stride="3">
              <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="tri-vertices"><input semantic="POSITION" source="#tri-positions"/></vertices>
        <triangles count="1">
          <input semantic="VERTEX" source="#tri-vertices" offset="0"/>
          <p>0 1 2</p>
        </triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene">
      <node id="tri-node"><instance_geometry url="#tri-mesh"/></node>
    </visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##,
    )
    .unwrap();

    for path in [&obj, &stl] {
        let mesh = TriangleMesh::from_file(path, [0.5, 2.0, 1.0]).unwrap();
        assert_eq!(mesh.triangle_count(), 4, "{}", path.display());
        assert!(mesh.double_sided);
        let (lo, hi) = bounds(&mesh);
        assert_eq!((lo, hi), ([0.0; 3], [0.5, 2.0, 1.0]), "{}", path.display());
        // Scaled volume, outward winding.
        assert!(
            (signed_volume(&mesh) - 1.0 / 6.0).abs() < 1e-6,
            "{}",
            path.display()
        );
        renderer().upload_mesh(&mesh).unwrap();
    }
    // Mirroring scale keeps the winding outward.
    let mirrored = TriangleMesh::from_file(&obj, [-1.0, 1.0, 1.0]).unwrap();
    assert!((signed_volume(&mirrored) - 1.0 / 6.0).abs() < 1e-6);

    let tri = TriangleMesh::from_file(&dae, [1.0; 3]).unwrap();
    assert_eq!(tri.triangle_count(), 1);
    let (_, hi) = bounds(&tri);
    assert!((hi[0] - 1.0).abs() < 1e-6, "COLLADA unit applied: {hi:?}");

    let missing = dir.join("missing.stl");
    let error = TriangleMesh::from_file(&missing, [1.0; 3]).unwrap_err();
    assert!(error.to_string().contains("missing.stl"), "{error}");
    let garbage = dir.join("garbage.dae");
    std::fs::write(&garbage, "<COLLADA><not closed").unwrap();
    let error = TriangleMesh::from_file(&garbage, [1.0; 3]).unwrap_err();
    assert!(error.to_string().contains("garbage.dae"), "{error}");
    let empty = dir.join("empty.obj");
    std::fs::write(&empty, "# nothing\n").unwrap();
    let error = TriangleMesh::from_file(&empty, [1.0; 3]).unwrap_err();
    assert!(error.to_string().contains("empty.obj"), "{error}");
    let error = TriangleMesh::from_file(&obj, [1.0, 0.0, 1.0]).unwrap_err();
    assert!(error.to_string().contains("tetra.obj"), "{error}");
}

// ------------------------------------------------------------------ PNG

#[test]
fn atomic_png_saving_leaves_only_the_decodable_png() {
    let renderer = renderer();
    let dir = scratch_dir("png");
    let (scene, camera) = marker_scene(renderer, 0.0);
    let camera = RenderCamera::new(
        camera
            .camera
            .with_intrinsics(Intrinsics::centred(500.0, 500, 375).unwrap()),
        500,
        375,
    )
    .unwrap();
    let mut views = renderer.create_views();
    let id = views.add("left", camera).unwrap();
    renderer.render(&scene, &mut views).unwrap();
    let written = views.save_pngs(&dir, 123).unwrap();
    let expected = dir.join("frames").join("left").join("000123.png");
    assert_eq!(written, vec![expected.clone()]);
    assert_eq!(frame_png_path(&dir, "left", 123).unwrap(), expected);
    let entries: Vec<_> = std::fs::read_dir(expected.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(
        entries,
        vec!["000123.png".to_string()],
        "temporary files left behind"
    );
    let decoded = image::open(&expected).unwrap().to_rgba8();
    assert_eq!(decoded, views.frame(id).to_rgba_image());
    // Overwriting works and still leaves one file.
    save_frame_png(&dir, "left", 123, views.frame(id)).unwrap();
    assert_eq!(
        std::fs::read_dir(expected.parent().unwrap())
            .unwrap()
            .count(),
        1
    );
    // A failure (the parent is a file) is an error naming the path, and
    // leaves nothing behind.
    let blocker = dir.join("blocker");
    std::fs::write(&blocker, b"x").unwrap();
    let error = save_png_atomic(views.frame(id), &blocker.join("x.png")).unwrap_err();
    assert!(error.to_string().contains("blocker"), "{error}");
    assert!(matches!(
        frame_png_path(&dir, "..", 1),
        Err(RenderError::BadViewName { .. })
    ));
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

// ------------------------------------------------------- the cell to look at

/// A representative frame: a table, an arm-like chain of grey boxes and
/// orange cylinders, red/green/blue markers and a target of small spheres,
/// written to `target/render-look/cell-<camera>.png` (default renderer:
/// exact spheres, no MSAA) and `cell-<camera>-msaa4.png` (4x MSAA) to look
/// at.
#[test]
fn representative_cell_frame() {
    for (renderer, suffix) in [(renderer(), ""), (msaa_renderer(), "-msaa4")] {
        cell_frame(renderer, suffix);
    }
}

fn cell_frame(renderer: &Renderer, suffix: &str) {
    let mut scene = Scene::new();
    // The benchmark's workbench (floor, table, target object), and on it
    // an arm-like chain.
    let small = renderer.upload_mesh(&TriangleMesh::sphere(0.012)).unwrap();
    crate::common::add_workbench(renderer, &mut scene, 4.0, small);
    let base = renderer
        .upload_mesh(&TriangleMesh::cylinder(0.09, 0.12))
        .unwrap();
    let joint = renderer
        .upload_mesh(&TriangleMesh::cylinder(0.055, 0.12))
        .unwrap();
    let link = renderer
        .upload_mesh(&TriangleMesh::cuboid([0.07, 0.07, 0.3]))
        .unwrap();
    let flange = renderer
        .upload_mesh(&TriangleMesh::cuboid([0.16, 0.03, 0.03]))
        .unwrap();
    let marker = renderer.upload_mesh(&TriangleMesh::sphere(0.02)).unwrap();
    let grey = [0.62, 0.63, 0.66, 1.0];
    let orange = [0.95, 0.45, 0.08, 1.0];
    scene.add(base, Pose::translation(0.0, 0.0, 0.8), grey);
    // A planar chain: shoulder, upper arm, elbow, forearm, wrist.
    let z_axis_along_y = Pose::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    let mut at = Pose::translation(0.0, 0.0, 0.86);
    for angle in [0.4f64, 1.0, 0.3] {
        scene.add(joint, at * z_axis_along_y, orange);
        at *= Pose::rotation(Vector3::y() * angle);
        scene.add(link, at * Pose::translation(0.0, 0.0, 0.15), grey);
        at *= Pose::translation(0.0, 0.0, 0.3);
    }
    let tool = at;
    scene.add(joint, tool * z_axis_along_y, orange);
    // A flange with three markers on it.
    scene.add(flange, tool * Pose::translation(0.0, 0.0, 0.07), grey);
    for (offset, colour) in [
        ([0.06, 0.0, 0.11], [0.9, 0.05, 0.05, 1.0]),
        ([-0.06, 0.0, 0.11], [0.05, 0.8, 0.1, 1.0]),
        ([0.0, 0.0, 0.16], [0.1, 0.2, 0.95, 1.0]),
    ] {
        scene.add(
            marker,
            tool * Pose::translation(offset[0], offset[1], offset[2]),
            colour,
        );
    }
    // Two stereo cameras looking at the table, image-down towards the floor.
    let stereo = Intrinsics::new(800.0, 800.0, 319.5, 239.5, 0.0).unwrap();
    let table = Point3::new(0.35, 0.0, 0.85);
    let (left, right) = (Point3::new(-0.2, -1.6, 1.5), Point3::new(0.4, -1.6, 1.5));
    let mut views = renderer.create_views();
    views
        .add(
            "left",
            RenderCamera::new(
                PinholeCamera::look_along(stereo, left, table - left, -Vector3::z()).unwrap(),
                640,
                480,
            )
            .unwrap(),
        )
        .unwrap();
    views
        .add(
            "right",
            RenderCamera::new(
                PinholeCamera::look_along(stereo, right, table - right, -Vector3::z()).unwrap(),
                640,
                480,
            )
            .unwrap(),
        )
        .unwrap();
    let stats = renderer.render(&scene, &mut views).unwrap();
    let out = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("target")
        .join("render-look");
    std::fs::create_dir_all(&out).unwrap();
    for id in views.ids() {
        let path = out.join(format!("cell-{}{suffix}.png", views.name(id)));
        save_png_atomic(views.frame(id), &path).unwrap();
        eprintln!("wrote {}", path.display());
    }
    eprintln!(
        "cell: {} draw calls, {} triangles, {:?}",
        stats.draw_calls, stats.triangles, stats
    );
    // The red marker is red where the camera model says it is.
    let left = views.camera(views.find("left").unwrap()).camera;
    let red = tool * Point3::new(0.06, 0.0, 0.11);
    let p = left.project(&red).unwrap();
    let px = views
        .frame(views.find("left").unwrap())
        .pixel(p.x.round() as u32, p.y.round() as u32);
    assert!(
        px[0] > 2 * px[1].max(px[2]) && px[0] > 60,
        "red marker pixel {px:?}"
    );
}

/// Views share atlas pages (stacked vertically, one pass): each must get
/// exactly its own image, with and without MSAA (wgpu's GL backend once
/// resolved only the last view's rectangle).
#[test]
fn views_on_one_atlas_page_get_their_own_images() {
    let one_x = Renderer::with_options(RendererOptions {
        msaa_samples: 1,
        ..Default::default()
    })
    .unwrap();
    for renderer in [&one_x, msaa_renderer()] {
        let k = Intrinsics::new(100.0, 100.0, 31.5, 23.5, 0.0).unwrap();
        let cam =
            PinholeCamera::look_along(k, Point3::origin(), Vector3::z(), Vector3::y()).unwrap();
        let slab = renderer
            .upload_mesh(&TriangleMesh::cuboid([0.2, 0.2, 0.01]))
            .unwrap();
        let mut scene = Scene::new();
        scene.lights = Lights::unlit();
        scene.background = [0.0, 0.0, 1.0, 1.0];
        // A red square imaged at u 11.5..31.5, v 3.5..23.5 by `cam`.
        scene.add(slab, Pose::translation(-0.1, -0.1, 1.005), RED);
        let mut views = renderer.create_views();
        let shifted = cam.with_pose(Pose::translation(-0.3, 0.0, 0.0));
        let a = views
            .add("a", RenderCamera::new(cam, 64, 48).unwrap())
            .unwrap();
        let b = views
            .add("b", RenderCamera::new(shifted, 50, 30).unwrap())
            .unwrap();
        let c = views
            .add("c", RenderCamera::new(cam, 64, 48).unwrap())
            .unwrap();
        renderer.render(&scene, &mut views).unwrap();
        let blue = [0, 0, 255, 255];
        for id in [a, c] {
            let f = views.frame(id);
            assert_eq!(f.pixel(20, 15), [255, 0, 0, 255], "{}", views.name(id));
            assert_eq!(f.pixel(50, 40), blue);
            assert_eq!(f.pixel(0, 0), blue);
            assert_eq!(f.pixel(63, 47), blue);
        }
        // Camera b, 0.3 m to the left, sees the square at u 41.5..61.5:
        // cut by its right border (width 50).
        let f = views.frame(b);
        assert_eq!(f.pixel(20, 15), blue);
        assert_eq!(f.pixel(45, 15), [255, 0, 0, 255]);
        assert_eq!(f.pixel(49, 3), blue);
        assert_eq!(f.pixel(49, 4), [255, 0, 0, 255]);
    }
}

/// The detector on frames from the renderer: the default cell's gripper
/// marker (red) and stereo target (green) are found where the TRUE cameras
/// project their centres. The tolerance (0.3 px) covers the detector's
/// own error (< 0.04 px on shaded discs), the perspective offset of a
/// sphere's silhouette centroid from its centre's projection (< 0.1 px at
/// these positions) and the gripper's box hiding a sliver of the marker.
#[test]
fn the_detector_finds_rendered_markers_where_the_camera_model_says() {
    use servocell::vision::{ColorClass, Detector, DetectorParams};

    let (scenario, cell) = crate::common::default_cell();
    let renderer = servocell::render::Renderer::new().unwrap();
    let crate::common::RenderedCell { poses, views, .. } =
        crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
    let classes = [
        ColorClass::named("red").unwrap(),
        ColorClass::named("green").unwrap(),
    ];
    let mut detector = Detector::new(&classes, DetectorParams::default()).unwrap();
    let stereo = cell.stereo.as_ref().unwrap();
    let [tool, target] = stereo
        .markers
        .map(|i| cell.markers[i].centre(&poses.world_from_link));
    for (index, camera_index) in stereo.cameras.iter().enumerate() {
        let frame = views.views.frame(views.of(*camera_index));
        let image = frame.rgba_view().unwrap();
        let detections = detector.detect(&image);
        let camera = &stereo.rig.cameras[index];
        for (class, centre) in [(0, tool), (1, target)] {
            let status = detections.marker_status(class);
            let blob = status
                .measured()
                .unwrap_or_else(|| panic!("camera {index}, {}: {status:?}", classes[class].name));
            let expected = camera.project(&centre).unwrap();
            let error = ((blob.centroid_px[0] - expected.x).powi(2)
                + (blob.centroid_px[1] - expected.y).powi(2))
            .sqrt();
            assert!(
                error < 0.3,
                "camera {index}, {}: detected {:?}, projected {expected}, error {error} px",
                classes[class].name,
                blob.centroid_px
            );
        }
    }
}

/// The arm at two joint configurations gives two different images; the same
/// configuration, rendered twice, the same bytes, whether the cell is built
/// there or moved there (`CellScene::update`, `CellViews::update`).
#[test]
fn the_cell_renders_the_arm_where_it_is_and_deterministically() {
    let (scenario, cell) = crate::common::default_cell();
    let renderer = servocell::render::Renderer::new().unwrap();
    let render_at = |q: &[f64]| {
        let views = crate::common::render_cell(&renderer, &scenario, &cell, q).views;
        cell.stereo
            .as_ref()
            .unwrap()
            .cameras
            .map(|i| views.views.frame(views.of(i)).to_rgba_image())
    };
    let home = render_at(&cell.initial_joints);
    let again = render_at(&cell.initial_joints);
    let mut moved_q = cell.initial_joints.clone();
    moved_q[1] += 0.3;
    moved_q[2] -= 0.4;
    let moved = render_at(&moved_q);
    let crate::common::RenderedCell {
        mut scene,
        mut views,
        ..
    } = crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
    let poses = crate::common::cell_poses(&cell, &moved_q);
    scene.update(&poses.world_from_link);
    views.update(&cell, &poses.world_from_link).unwrap();
    renderer.render(&scene.scene, &mut views.views).unwrap();
    let pair = cell.stereo.as_ref().unwrap().cameras;
    for (camera, (index, expected)) in pair.iter().zip(&moved).enumerate() {
        assert_eq!(
            views.views.frame(views.of(*index)).to_rgba_image().as_raw(),
            expected.as_raw(),
            "camera {camera}: moving the built cell differs from building it there"
        );
    }
    for camera in 0..2 {
        assert_eq!(
            home[camera].as_raw(),
            again[camera].as_raw(),
            "camera {camera} is not deterministic"
        );
        let changed = home[camera]
            .pixels()
            .zip(moved[camera].pixels())
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            changed > 1000,
            "camera {camera}: only {changed} pixels changed when the arm moved"
        );
    }
}

/// A scenario with four fixed cameras (assets/two-pairs.toml) renders one
/// frame per camera, each its own view of the cell.
#[test]
fn a_scenario_with_four_cameras_renders_four_views() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/two-pairs.toml");
    let scenario = servocell::scenario::Scenario::load(&path).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let renderer = servocell::render::Renderer::new().unwrap();
    let crate::common::RenderedCell { views, .. } =
        crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
    let frames: Vec<_> = cell
        .cameras
        .iter()
        .zip(&views.ids)
        .map(|(camera, id)| {
            assert_eq!(views.views.name(*id), camera.name);
            views.views.frame(*id).to_rgba_image()
        })
        .collect();
    assert_eq!(frames.len(), 4);
    for i in 0..4 {
        for j in 0..i {
            assert_ne!(
                frames[i].as_raw(),
                frames[j].as_raw(),
                "cameras {i} and {j}"
            );
        }
    }
}

/// The default scenario's wrist camera, pitched towards the tool, sees the
/// gripper marker and the cell beyond it at the stereo task's start (along
/// its link's z it saw only the floor).
#[test]
fn the_default_wrist_camera_sees_the_gripper_marker_and_the_cell() {
    use servocell::vision::{ColorClass, Detector, DetectorParams};
    let (scenario, cell) = crate::common::default_cell();
    let renderer = servocell::render::Renderer::new().unwrap();
    let crate::common::RenderedCell { views, .. } =
        crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
    let wrist = cell.cameras.iter().position(|c| c.name == "wrist").unwrap();
    let frame = views.views.frame(views.of(wrist));
    let mut detector = Detector::new(
        &[ColorClass::named("red").unwrap()],
        DetectorParams::default(),
    )
    .unwrap();
    let detections = detector.detect(&frame.rgba_view().unwrap());
    let status = detections.marker_status(0);
    assert!(status.measured().is_some(), "{status:?}");
    let image = frame.to_rgba_image();
    let mut colours: Vec<[u8; 4]> = image.pixels().map(|p| p.0).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(
        colours.len() > 500,
        "{} colours: floor only?",
        colours.len()
    );
}

/// Lens distortion is rendered, not faked on vertices: the view is drawn
/// undistorted at twice the focal length over the wider field, and every
/// output pixel is remapped through the model. Small marker spheres near
/// the corners of a 640×480 image land where OpenCV's `projectPoints`
/// (plumb_bob) and `fisheye::projectPoints` put their centres with the same
/// coefficients, within 0.3 px (figures from scripts/opencv_lens_projection.py
/// in tests/data/opencv_lens_projection.json).
#[test]
fn distorted_views_put_markers_where_opencv_projects_them() {
    use servocell::camera::{Distortion, Intrinsics, PinholeCamera};
    use servocell::render::{RenderCamera, Scene, TriangleMesh};
    use servocell::vision::{ColorClass, Detector, DetectorParams};

    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/opencv_lens_projection.json");
    let data: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let number = |key: &str| data[key].as_f64().unwrap();
    let intrinsics =
        Intrinsics::new(number("fx"), number("fy"), number("cx"), number("cy"), 0.0).unwrap();
    let camera = PinholeCamera::new(intrinsics, servocell::geometry::Pose::identity());
    let renderer = servocell::render::Renderer::new().unwrap();
    let ball = renderer.upload_mesh(&TriangleMesh::sphere(0.01)).unwrap();
    let mut detector = Detector::new(
        &[ColorClass::named("red").unwrap()],
        DetectorParams::default(),
    )
    .unwrap();
    for case in data["cases"].as_array().unwrap() {
        let c: Vec<f64> = case["coefficients"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let distortion = match case["model"].as_str().unwrap() {
            "plumb_bob" => Distortion::PlumbBob {
                k1: c[0],
                k2: c[1],
                p1: c[2],
                p2: c[3],
                k3: c[4],
            },
            _ => Distortion::Fisheye {
                k1: c[0],
                k2: c[1],
                k3: c[2],
                k4: c[3],
            },
        };
        let mut scene = Scene::new();
        for centre in case["centres"].as_array().unwrap() {
            let p: Vec<f64> = centre
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let pose = servocell::geometry::Pose::from_parts(
                nalgebra::Translation3::new(p[0], p[1], p[2]),
                nalgebra::UnitQuaternion::identity(),
            );
            scene.add(ball, pose, [0.9, 0.05, 0.05, 1.0]);
        }
        let view = RenderCamera::new(camera, 640, 480)
            .unwrap()
            .with_distortion(distortion)
            .unwrap();
        let mut views = renderer.create_views();
        let id = views.add("lens", view).unwrap();
        renderer.render(&scene, &mut views).unwrap();
        let detections = detector.detect(&views.frame(id).rgba_view().unwrap());
        let blobs: Vec<[f64; 2]> = detections.blobs_of(0).map(|b| b.centroid_px).collect();
        let expected = case["pixels"].as_array().unwrap();
        assert_eq!(blobs.len(), expected.len(), "{}: {blobs:?}", case["model"]);
        let mut worst: f64 = 0.0;
        for pixel in expected {
            let e = [pixel[0].as_f64().unwrap(), pixel[1].as_f64().unwrap()];
            let error = blobs
                .iter()
                .map(|b| ((b[0] - e[0]).powi(2) + (b[1] - e[1]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(error);
            assert!(
                error < 0.3,
                "{}: OpenCV {e:?}, nearest blob {error} px away",
                case["model"]
            );
        }
        println!("{}: worst centroid error {worst:.3} px", case["model"]);
        // Without the lens the corner markers are elsewhere: the test can fail.
        let mut pinhole = renderer.create_views();
        let id = pinhole
            .add("pinhole", RenderCamera::new(camera, 640, 480).unwrap())
            .unwrap();
        renderer.render(&scene, &mut pinhole).unwrap();
        let detections = detector.detect(&pinhole.frame(id).rgba_view().unwrap());
        let corner = [
            expected[0][0].as_f64().unwrap(),
            expected[0][1].as_f64().unwrap(),
        ];
        assert!(detections.blobs_of(0).all(|b| {
            ((b.centroid_px[0] - corner[0]).powi(2) + (b.centroid_px[1] - corner[1]).powi(2)).sqrt()
                > 5.0
        }));
    }
}

/// The area-of-interest readout: a window's pixels are bit-identical to the
/// same pixels of a full render (the arm moved, so they are new), the
/// frame's other pixels are left as they were, a skipped view is not drawn,
/// and windows at and past the image's edges are clamped.
#[test]
fn a_readout_window_gives_the_full_renders_pixels_and_a_skipped_view_nothing() {
    use servocell::image::PixelWindow;
    use servocell::render::Readout;
    let (scenario, cell) = crate::common::default_cell();
    let renderer = servocell::render::Renderer::new().unwrap();
    let crate::common::RenderedCell {
        mut scene,
        mut views,
        ..
    } = crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
    let ids = views.ids.clone();
    let before: Vec<_> = ids
        .iter()
        .map(|id| views.views.frame(*id).to_rgba_image())
        .collect();
    let mut moved_q = cell.initial_joints.clone();
    moved_q[0] += 0.2;
    moved_q[2] -= 0.3;
    let poses = crate::common::cell_poses(&cell, &moved_q);
    scene.update(&poses.world_from_link);
    views.update(&cell, &poses.world_from_link).unwrap();
    renderer.render(&scene.scene, &mut views.views).unwrap();
    let full: Vec<_> = ids
        .iter()
        .map(|id| views.views.frame(*id).to_rgba_image())
        .collect();

    // Back to the first pose's frames, then only the windows of the moved one.
    scene.update(&crate::common::cell_poses(&cell, &cell.initial_joints).world_from_link);
    views
        .update(
            &cell,
            &crate::common::cell_poses(&cell, &cell.initial_joints).world_from_link,
        )
        .unwrap();
    renderer.render(&scene.scene, &mut views.views).unwrap();
    // The first window is around a pixel the move changed.
    let (u, v, _) = full[0]
        .enumerate_pixels()
        .find(|(u, v, pixel)| *pixel != before[0].get_pixel(*u, *v))
        .expect("the arm moved in camera 0's image");
    let windows = [
        Readout::Window(PixelWindow::around([[f64::from(u), f64::from(v)]], 70.0).unwrap()),
        Readout::Window(PixelWindow {
            u0: 600,
            v0: 400,
            width: 141,
            height: 141,
        }),
        Readout::Skip,
    ];
    for (id, readout) in ids.iter().zip(windows) {
        views.views.set_readout(*id, readout);
    }
    scene.update(&poses.world_from_link);
    views.update(&cell, &poses.world_from_link).unwrap();
    renderer.render(&scene.scene, &mut views.views).unwrap();
    for (camera, (id, readout)) in ids.iter().zip(windows).enumerate() {
        let frame = views.views.frame(*id).to_rgba_image();
        let window = match readout {
            Readout::Window(window) => window.clamped(frame.width(), frame.height()),
            _ => None,
        };
        let inside = |u: u32, v: u32| {
            window.is_some_and(|w| {
                (w.u0..w.u0 + w.width).contains(&u) && (w.v0..w.v0 + w.height).contains(&v)
            })
        };
        let mut changed_inside = 0;
        for (u, v, pixel) in frame.enumerate_pixels() {
            if inside(u, v) {
                assert_eq!(
                    pixel,
                    full[camera].get_pixel(u, v),
                    "camera {camera} ({u}, {v})"
                );
                changed_inside += usize::from(pixel != before[camera].get_pixel(u, v));
            } else {
                assert_eq!(
                    pixel,
                    before[camera].get_pixel(u, v),
                    "camera {camera} ({u}, {v})"
                );
            }
        }
        if camera == 0 {
            assert!(
                changed_inside > 100,
                "the arm moved through the window: {changed_inside} pixels changed"
            );
        }
    }
    // A full readout again gives the full render.
    for id in &ids {
        views.views.set_readout(*id, Readout::Full);
    }
    renderer.render(&scene.scene, &mut views.views).unwrap();
    for (camera, id) in ids.iter().enumerate() {
        assert_eq!(
            views.views.frame(*id).to_rgba_image().as_raw(),
            full[camera].as_raw()
        );
    }
}

#[test]
fn a_mesh_uploaded_twice_is_kept_once() {
    // A sweep builds every run's scene on one renderer: the same cell's
    // meshes must not pile up (they were about 0.2 MB a run).
    let renderer = renderer();
    let before = renderer.mesh_count();
    let sphere = TriangleMesh::sphere(0.0123);
    let first = renderer.upload_mesh(&sphere).unwrap();
    assert_eq!(renderer.upload_mesh(&sphere.clone()).unwrap(), first);
    assert_eq!(renderer.mesh_count(), before + 1);
    let other = renderer.upload_mesh(&TriangleMesh::sphere(0.0124)).unwrap();
    assert_ne!(other, first);
}

/// A flat card square to the optical axis of `camera`, `depth_m` in front
/// of it, filling the view, in `color`.
fn card_scene(renderer: &Renderer, camera: &RenderCamera, color: [f32; 4]) -> Scene {
    let card = renderer
        .upload_mesh(&TriangleMesh::cuboid([4.0, 4.0, 0.01]))
        .unwrap();
    let mut scene = Scene::new();
    let in_front = *camera.camera.world_from_camera() * Pose::translation(0.0, 0.0, 1.0);
    scene.add(card, in_front, color);
    scene
}

/// The photon-transfer method of EMVA 1288 on rendered flat patches: the
/// renderer draws a grey card and a black one filling the view; the
/// sensor exposes the central 128 x 128 px of each, two frames per
/// exposure at 14 exposures; the slope of the temporal variance (half the
/// variance of the two frames' difference, which cancels PRNU and DSNU)
/// against the mean above dark gives K, the dark variance σ_d.
#[test]
fn the_photon_transfer_curve_of_rendered_patches_gives_back_the_gain_and_the_dark_noise() {
    use servocell::camera::sensor::{Sensor, SensorModel};
    const PATCH: u32 = 128;
    let renderer = renderer();
    let camera = cases()[0].camera;
    let patch_of = |color: [f32; 4]| -> Vec<f32> {
        let frame = renderer
            .render_frame(&card_scene(renderer, &camera, color), &camera)
            .unwrap();
        let (u0, v0) = ((frame.width() - PATCH) / 2, (frame.height() - PATCH) / 2);
        (v0..v0 + PATCH)
            .flat_map(|v| (u0..u0 + PATCH).map(move |u| (u, v)))
            .map(|(u, v)| f32::from(frame.pixel(u, v)[0]) / 255.0)
            .collect()
    };
    let grey = patch_of([0.6, 0.6, 0.6, 1.0]);
    let black = patch_of([0.0, 0.0, 0.0, 1.0]);
    assert!(
        grey.iter().all(|&v| v == grey[0]) && grey[0] > 0.2 && grey[0] < 0.9,
        "the grey patch is not flat and mid-grey: {:?}",
        &grey[..4]
    );
    assert!(
        black.iter().all(|&v| v == 0.0),
        "the black patch is not black"
    );

    let model = SensorModel {
        prnu: 0.01,
        dsnu_e: 2.0,
        ..SensorModel::default()
    };
    let mut sensor = Sensor::new(model.clone(), 1288).unwrap();
    let mut two_frames = |patch: &[f32], exposure_s: f64| -> (f64, f64) {
        sensor.set_exposure_s(exposure_s).unwrap();
        let a = sensor.expose_to_dn(patch, PATCH, PATCH).unwrap();
        let b = sensor.expose_to_dn(patch, PATCH, PATCH).unwrap();
        let n = a.len() as f64;
        let mean = a.iter().chain(&b).map(|&y| f64::from(y)).sum::<f64>() / (2.0 * n);
        let (mean_a, mean_b) = (
            a.iter().map(|&y| f64::from(y)).sum::<f64>() / n,
            b.iter().map(|&y| f64::from(y)).sum::<f64>() / n,
        );
        let squares: f64 = a
            .iter()
            .zip(&b)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum();
        (mean, squares / (2.0 * n) - 0.5 * (mean_a - mean_b).powi(2))
    };
    let (dark_mean, dark_variance) = two_frames(&black, model.exposure_s);
    let points: Vec<(f64, f64)> = (1..=14)
        .map(|ms| two_frames(&grey, f64::from(ms) * 1e-3))
        .collect();
    // Below 70 % of the digital range above dark, as the standard fits.
    let top = 0.7 * (f64::from(model.max_dn()) - dark_mean);
    assert!(points.iter().all(|p| p.0 - dark_mean < top), "{points:?}");
    let (xy, xx) = points
        .iter()
        .fold((0.0, 0.0), |(xy, xx), &(mean, variance)| {
            let x = mean - dark_mean;
            (xy + x * (variance - dark_variance), xx + x * x)
        });
    let gain = xy / xx;
    let dark_noise_e = (dark_variance - 1.0 / 12.0).sqrt() / gain;
    for (name, measured, truth) in [
        ("K", gain, model.system_gain_dn_per_e),
        ("σ_d", dark_noise_e, model.dark_noise_e),
    ] {
        assert!(
            (measured / truth - 1.0).abs() < 0.05,
            "{name}: measured {measured}, model {truth}"
        );
        eprintln!("photon transfer of rendered patches: {name} = {measured:.4} (model {truth})");
    }
}

/// Lambert shading makes a lit marker brighter on the side of the light,
/// and the detector's centroid follows the light a little; an emissive
/// marker (`markers[].emissive`, an LED) is a flat disc of its colour
/// whatever the light, so its centroid cannot move. Measured on the
/// gripper marker in the left stereo camera at the default light and at a
/// light from the side (+x, across the image), each against the emissive
/// marker at the default light.
#[test]
fn the_light_moves_a_lit_markers_centroid_and_not_an_emissive_ones() {
    use servocell::vision::{ColorClass, Detector, DetectorParams};
    let renderer = Renderer::new().unwrap();
    let centroid = |overrides: &[&str]| -> Vector2<f64> {
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let scenario =
            servocell::scenario::Scenario::load_with_overrides(None, &overrides).unwrap();
        let cell = scenario.cell(None).unwrap();
        let rendered =
            crate::common::render_cell(&renderer, &scenario, &cell, &cell.initial_joints);
        let frame = rendered.views.views.frame(rendered.views.of(0));
        let mut detector = Detector::new(
            &[ColorClass::named("red").unwrap()],
            DetectorParams::default(),
        )
        .unwrap();
        let detections = detector.detect(&frame.rgba_view().unwrap());
        let blob = detections.marker_status(0).measured().unwrap().clone();
        Vector2::from(blob.centroid_px)
    };
    let side = "lights.direction_to_light=[1.0, 0.0, 0.0]";
    let emissive = "markers.0.emissive=true";
    let reference = centroid(&[emissive]);
    let bias = |overrides: &[&str]| (centroid(overrides) - reference).norm();
    let (lit_default, lit_side) = (bias(&[]), bias(&[side]));
    let emissive_side = bias(&[emissive, side]);
    println!(
        "centroid bias: lit marker {lit_default:.3} px at the default light, {lit_side:.3} px at side light; emissive marker {emissive_side:.4} px at side light"
    );
    // The emissive marker's disc does not change; what is left is its
    // anti-aliased edge's blend with a background the light changes.
    assert!(
        emissive_side < 0.05,
        "the emissive marker moved {emissive_side} px"
    );
    assert!(
        lit_default > 0.05,
        "the lit marker's bias ({lit_default} px) is not seen"
    );
}

/// A camera 1 m (or `height_m`) above the z = 0 plane looking straight
/// down, u along +x and v along −y, f = 800 px, 640×480.
fn camera_above(height_m: f64) -> RenderCamera {
    let intrinsics = Intrinsics::new(800.0, 800.0, 319.5, 239.5, 0.0).unwrap();
    let camera = PinholeCamera::look_along(
        intrinsics,
        Point3::new(0.0, 0.0, height_m),
        -Vector3::z(),
        -Vector3::y(),
    )
    .unwrap();
    RenderCamera::new(camera, 640, 480).unwrap()
}

/// A texture whose texel (column, row) is `texel(column, row)`.
fn texture_from(
    width: u32,
    height: u32,
    texel: impl Fn(u32, u32) -> [u8; 4],
) -> servocell::render::TextureImage {
    servocell::render::TextureImage {
        width,
        height,
        rgba: (0..height)
            .flat_map(|r| (0..width).map(move |c| (c, r)))
            .flat_map(|(c, r)| texel(c, r))
            .collect(),
    }
}

/// A scene of one emissive instance of `mesh` at `pose` (its pixels the
/// texture as it is) and its id.
fn emissive_scene(mesh: MeshHandle, pose: Pose) -> (Scene, servocell::render::InstanceId) {
    let mut scene = Scene::new();
    let id = scene.add(mesh, pose, [1.0; 4]);
    scene.instance_mut(id).emissive = true;
    (scene, id)
}

/// `mesh` tilted by `tilt_deg` about the world's x axis, at the origin,
/// emissive.
fn tilted_scene(mesh: MeshHandle, tilt_deg: f64) -> (Scene, servocell::render::InstanceId) {
    let tilt = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_deg.to_radians());
    emissive_scene(mesh, Pose::from_parts(Vector3::zeros().into(), tilt))
}

/// A texture is drawn on its plane where the camera model puts it, upright
/// (column 0 at −x, row 0 at +y), and magnified bilinearly: every pixel of
/// the plane matches the texture interpolated at the pixel centre's point
/// on the plane, computed here in f64 from the projection alone. Depth and
/// segmentation draw the plane as any mesh.
#[test]
fn a_texture_is_drawn_in_place_and_magnified_bilinearly() {
    let renderer = renderer();
    let (columns, rows, texel_m) = (8u32, 6u32, 0.05);
    let texel = |c: u32, r: u32| -> [u8; 4] {
        [
            (30 * c + 20) as u8,
            (40 * r + 10) as u8,
            ((c * 7 + r * 13) % 9 * 28) as u8,
            255,
        ]
    };
    let texture = texture_from(columns, rows, texel);
    let (size_x, size_y) = (f64::from(columns) * texel_m, f64::from(rows) * texel_m);
    let plane = renderer
        .upload_mesh(&TriangleMesh::textured_plane(
            size_x,
            size_y,
            texture.into(),
        ))
        .unwrap();
    let (scene, id) = emissive_scene(plane, Pose::identity());
    let camera = camera_above(1.0);
    let frame = renderer.render_frame(&scene, &camera).unwrap();
    let background = scene.background.map(|c| (c * 255.0).round() as u8);
    let k = camera.camera.intrinsics();
    let (mut on_plane, mut worst) = (0, 0i32);
    for v in 0..frame.height() {
        for u in 0..frame.width() {
            // The pixel centre's point on the plane, in texels from the
            // texture's top-left corner.
            let x = (f64::from(u) - k.cx) / k.fx;
            let y = -(f64::from(v) - k.cy) / k.fy;
            let (s, t) = ((x + size_x / 2.0) / texel_m, (size_y / 2.0 - y) / texel_m);
            let margin = 0.02; // 1 px of 40 a texel: the silhouette's edge
            let inside = (margin..f64::from(columns) - margin).contains(&s)
                && (margin..f64::from(rows) - margin).contains(&t);
            let outside = !(-margin..f64::from(columns) + margin).contains(&s)
                || !(-margin..f64::from(rows) + margin).contains(&t);
            let got = frame.pixel(u, v);
            if outside {
                assert_eq!(got[..3], background[..3], "pixel ({u}, {v}) off the plane");
                continue;
            }
            if !inside {
                continue;
            }
            on_plane += 1;
            // Bilinear between texel centres, clamped at the edges.
            let (s, t) = ((s - 0.5).max(0.0), (t - 0.5).max(0.0));
            let (c0, r0) = (s.floor() as u32, t.floor() as u32);
            let (c1, r1) = ((c0 + 1).min(columns - 1), (r0 + 1).min(rows - 1));
            let (c0, r0) = (c0.min(columns - 1), r0.min(rows - 1));
            let (fs, ft) = ((s - s.floor()).min(1.0), (t - t.floor()).min(1.0));
            for (channel, &value) in got.iter().take(3).enumerate() {
                let at = |c, r| f64::from(texel(c, r)[channel]);
                let top = at(c0, r0) * (1.0 - fs) + at(c1, r0) * fs;
                let bottom = at(c0, r1) * (1.0 - fs) + at(c1, r1) * fs;
                let expected = top * (1.0 - ft) + bottom * ft;
                let error = (f64::from(value) - expected).abs().round() as i32;
                worst = worst.max(error);
                assert!(
                    error <= 2,
                    "pixel ({u}, {v}) channel {channel}: {value} against {expected:.2}"
                );
            }
        }
    }
    eprintln!("textured plane: {on_plane} pixels, largest error {worst} DN");
    assert!(on_plane > 70_000, "{on_plane} pixels on the plane");
    let labels = renderer.render_segmentation(&scene, &camera).unwrap();
    let depth = renderer.render_depth(&scene, &camera).unwrap();
    assert_eq!(labels.instance(320, 240), Some(id));
    assert!((depth.depth(320, 240).unwrap() - 1.0).abs() < 1e-5);
    assert_eq!(labels.instance(100, 240), None);
}

/// A texture seen from far away, and at a grazing angle, is averaged over
/// each pixel's footprint through its mipmaps, not aliased: a checkerboard
/// of one-texel squares, three or more texels a pixel, is an even grey
/// (it would be black and white speckle if each pixel took one texel).
#[test]
fn a_minified_texture_is_filtered_not_aliased() {
    let renderer = renderer();
    let checker = texture_from(256, 256, |c, r| {
        let v = if (c + r).is_multiple_of(2) { 255 } else { 0 };
        [v, v, v, 255]
    });
    let plane = renderer
        .upload_mesh(&TriangleMesh::textured_plane(0.2, 0.2, checker.into()))
        .unwrap();
    let camera = camera_above(2.0);
    for tilt_deg in [0.0f64, 70.0] {
        let (scene, id) = tilted_scene(plane, tilt_deg);
        let frame = renderer.render_frame(&scene, &camera).unwrap();
        let labels = renderer.render_segmentation(&scene, &camera).unwrap();
        // The pixels whose 3×3 neighbourhood is all plane: no silhouette edge.
        let values: Vec<f64> = (1..frame.height() - 1)
            .flat_map(|v| (1..frame.width() - 1).map(move |u| (u, v)))
            .filter(|&(u, v)| {
                (0..3)
                    .all(|dv| (0..3).all(|du| labels.instance(u + du - 1, v + dv - 1) == Some(id)))
            })
            .map(|(u, v)| f64::from(frame.pixel(u, v)[0]))
            .collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let spread = (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        eprintln!(
            "checkerboard tilted {tilt_deg}°: {n} pixels, mean {mean:.2}, std {spread:.2} DN"
        );
        assert!(n > 1000.0, "{n} pixels");
        assert!((mean - 127.5).abs() < 3.0, "mean {mean}");
        assert!(spread < 3.0, "std {spread}: aliased");
    }
}

/// At a grazing angle a pixel's footprint is long along one axis of the
/// texture and short along the other: stripes across the short axis keep
/// their contrast (filtered anisotropically, along the long axis only),
/// where an isotropic filter at the long axis's mip level would blur them
/// to grey.
#[test]
fn a_texture_at_a_grazing_angle_is_filtered_anisotropically() {
    let renderer = renderer();
    // Stripes along v, 6 texels a period, 512 texels a side: from 2 m
    // a texel along u is about one pixel.
    let stripes = texture_from(512, 512, |c, _| {
        let v = if (c / 3).is_multiple_of(2) { 230 } else { 25 };
        [v, v, v, 255]
    });
    let plane = renderer
        .upload_mesh(&TriangleMesh::textured_plane(1.28, 1.28, stripes.into()))
        .unwrap();
    let camera = camera_above(2.0);
    let contrast = |tilt_deg: f64| {
        let (scene, _) = tilted_scene(plane, tilt_deg);
        let frame = renderer.render_frame(&scene, &camera).unwrap();
        let row: Vec<f64> = (200..440)
            .map(|u| f64::from(frame.pixel(u, 240)[0]))
            .collect();
        let (lo, hi) = row
            .iter()
            .fold((255.0f64, 0.0f64), |(lo, hi), &x| (lo.min(x), hi.max(x)));
        hi - lo
    };
    let (head_on, grazing) = (contrast(0.0), contrast(80.0));
    eprintln!("stripes' contrast: head-on {head_on} DN, at 80° {grazing} DN");
    assert!(head_on > 150.0, "head-on contrast {head_on}");
    assert!(
        grazing > 0.8 * head_on,
        "at 80° the stripes blurred to {grazing} DN"
    );
}

/// `[[planes]]` puts a PNG in the cell: the stereo camera sees the file's
/// pixels on it (its segmentation calls it `plane NAME`), and a file that
/// is missing, not a PNG or too large is refused before anything is
/// built, the error naming the key and the value.
#[test]
fn a_scenario_plane_shows_its_png_and_bad_files_are_refused() {
    let dir = scratch_dir("scenario_plane");
    let write_png = |name: &str, width: u32, height: u32| {
        let image = image::RgbaImage::from_fn(width, height, |x, y| {
            image::Rgba([(x * 255 / width) as u8, (y * 255 / height) as u8, 200, 255])
        });
        image.save(dir.join(name)).unwrap();
    };
    write_png("poster.png", 64, 48);
    write_png("huge.png", servocell::render::MAX_TEXTURE_SIDE + 1, 2);
    let poster = std::fs::read(dir.join("poster.png")).unwrap();
    std::fs::write(dir.join("cut.png"), &poster[..poster.len() / 2]).unwrap();
    std::fs::write(dir.join("text.png"), "not an image").unwrap();
    let scenario_file = |image: &str| {
        let path = dir.join(format!("{image}.toml"));
        std::fs::write(
            &path,
            format!(
                "[[planes]]\nname = \"poster\"\nimage = \"{image}\"\nsize_m = [0.8, 0.6]\n\
                 xyz = [0.2, 0.9, 0.6]\nrpy = [1.5707963, 0.0, 0.0]\nemissive = true\n"
            ),
        )
        .unwrap();
        path
    };
    for (image, problem) in [
        ("missing.png", "No such file"),
        ("text.png", "PNG"),
        ("huge.png", "at most 4096 px"),
        ("cut.png", "end of file"),
    ] {
        let path = scenario_file(image);
        let scenario = servocell::scenario::Scenario::load(&path).unwrap();
        let error = scenario.cell(Some(&path)).unwrap_err().to_string();
        assert!(
            error.contains(&format!("planes[0].image = \"{image}\"")) && error.contains(problem),
            "{image}: {error}"
        );
    }
    let path = scenario_file("poster.png");
    let scenario = servocell::scenario::Scenario::load(&path).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let renderer = renderer();
    let crate::common::RenderedCell { scene, views, .. } =
        crate::common::render_cell(renderer, &scenario, &cell, &cell.initial_joints);
    let plane = scene
        .objects()
        .iter()
        .position(|name| name == "plane poster")
        .expect("the plane among the scene's objects");
    let left = &cell.cameras[0];
    let camera = *views.views.camera(views.ids[0]);
    let labels = renderer.render_segmentation(&scene.scene, &camera).unwrap();
    let frame = views.views.frame(views.ids[0]);
    let seen: Vec<(u32, u32)> = (0..labels.height)
        .flat_map(|v| (0..labels.width).map(move |u| (u, v)))
        .filter(|&(u, v)| labels.instance(u, v).map(|id| id.0) == Some(plane))
        .collect();
    assert!(
        seen.len() > 10_000,
        "{} pixels of the plane in {}",
        seen.len(),
        left.name
    );
    // Emissive: every pixel of it has the file's blue, 200 (its red and
    // green vary across it).
    let blue_off = seen
        .iter()
        .filter(|&&(u, v)| frame.pixel(u, v)[2].abs_diff(200) > 1)
        .count();
    assert!(
        blue_off * 100 < seen.len(),
        "{blue_off} of {} pixels",
        seen.len()
    );
}
