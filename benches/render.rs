//! Render benchmark: a representative workcell (floor, table, a 30-part
//! arm-like chain of boxes and cylinders, 3 coloured marker spheres, a
//! 16-sphere target) drawn from three 640x480 cameras with read-back, the
//! arm moving every frame. Prints the machine, the adapter, and median / p99
//! per frame (all three cameras) with where the time goes.
//!
//! `cargo bench --bench render` (WGPU_BACKEND=gl|vulkan picks the backend;
//! FRAMES=n sets the number of timed frames, default 600; MSAA=4 turns on
//! multisampling; SUBDIV=n draws the spheres as n-times subdivided
//! icosphere meshes instead of exact spheres; KEEP=n keeps the first n
//! instances; SCALE=s renders at s times 640x480; SAVE=dir writes the last
//! frame of each camera as PNG).

#[path = "../tests/integration/common.rs"]
mod common;

use std::time::{Duration, Instant};

use nalgebra::{Point3, Vector3};
use servocell::camera::{Intrinsics, PinholeCamera};
use servocell::geometry::Pose;
use servocell::image::PixelWindow;
use servocell::mosaic::{CameraPanel, GifWriter, PanelMarks, compose};
use servocell::render::{
    InstanceId, Readout, RenderCamera, RenderStats, Renderer, RendererOptions, Scene, TriangleMesh,
};

struct Cell {
    scene: Scene,
    /// Instances of the arm, with their pose relative to their link.
    arm: Vec<(InstanceId, usize, Pose)>,
    links: usize,
}

fn build_cell(renderer: &Renderer) -> Cell {
    let up = |m: &TriangleMesh| renderer.upload_mesh(m).unwrap();
    // Exact (ray-cast) spheres unless SUBDIV=n asks for n-times subdivided
    // icosphere meshes.
    let sphere = |r| match std::env::var("SUBDIV").ok().and_then(|s| s.parse().ok()) {
        Some(n) => TriangleMesh::sphere_with_subdivisions(r, n),
        None => TriangleMesh::sphere(r),
    };
    let small = up(&sphere(0.012));
    let mut scene = Scene::new();
    common::add_workbench(renderer, &mut scene, 6.0, small);
    let link_box = up(&TriangleMesh::cuboid([0.07, 0.07, 0.14]));
    let joint = up(&TriangleMesh::cylinder(0.05, 0.1));
    let cover = up(&TriangleMesh::cylinder(0.03, 0.14));
    let marker = up(&sphere(0.02));

    // Six links, five parts each (joint, two boxes, a cover, a flange box):
    // 30 boxes and cylinders, posed from the link frames every frame.
    let grey = [0.62, 0.63, 0.66, 1.0];
    let orange = [0.95, 0.45, 0.08, 1.0];
    let across = Pose::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    let mut arm = Vec::new();
    let links = 6;
    for link in 0..links {
        let parts = [
            (joint, across, orange),
            (link_box, Pose::translation(0.0, 0.0, 0.08), grey),
            (link_box, Pose::translation(0.0, 0.0, 0.2), grey),
            (cover, Pose::translation(0.0, 0.04, 0.14), orange),
            (link_box, Pose::translation(0.0, -0.04, 0.14), grey),
        ];
        for (mesh, link_from_part, color) in parts {
            let id = scene.add(mesh, Pose::identity(), color);
            arm.push((id, link, link_from_part));
        }
    }
    for (offset, color) in [
        ([0.06, 0.0, 0.3], [0.9, 0.05, 0.05, 1.0]),
        ([-0.06, 0.0, 0.3], [0.05, 0.8, 0.1, 1.0]),
        ([0.0, 0.0, 0.35], [0.1, 0.2, 0.95, 1.0]),
    ] {
        let id = scene.add(marker, Pose::identity(), color);
        arm.push((
            id,
            links - 1,
            Pose::translation(offset[0], offset[1], offset[2]),
        ));
    }
    Cell { scene, arm, links }
}

/// Forward kinematics of a toy 6-link chain at time t: the link frames.
fn link_frames(t: f64, links: usize) -> Vec<Pose> {
    let mut at = Pose::translation(0.0, 0.0, 0.76);
    (0..links)
        .map(|i| {
            let q = 0.3 + 0.25 * (t * (0.7 + 0.1 * i as f64)).sin();
            let axis = if i % 2 == 0 {
                Vector3::z()
            } else {
                Vector3::y()
            };
            at *= Pose::rotation(axis * q);
            let frame = at;
            at *= Pose::translation(0.0, 0.0, 0.26);
            frame
        })
        .collect()
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn machine() -> String {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let model = cpuinfo
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split(':').nth(1))
        .map(str::trim)
        .unwrap_or("unknown CPU")
        .to_owned();
    let os = std::fs::read_to_string("/etc/os-release")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("PRETTY_NAME="))
        .map(|l| {
            l.trim_start_matches("PRETTY_NAME=")
                .trim_matches('"')
                .to_owned()
        })
        .unwrap_or_default();
    let threads = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!(
        "{model}, {threads} hardware threads, {os}, load average {}",
        load()
    )
}

/// The 1, 5 and 15 minute load averages (other builds on the machine make
/// the numbers noisy: compare them with these).
fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap_or_default()
        .split_whitespace()
        .take(3)
        .collect::<Vec<_>>()
        .join(" ")
}

fn main() {
    let frames: usize = std::env::var("FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    let mut options = RendererOptions::default();
    if let Some(samples) = std::env::var("MSAA").ok().and_then(|s| s.parse().ok()) {
        options.msaa_samples = samples;
    }
    let renderer = Renderer::with_options(options).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    let info = renderer.adapter_info();
    println!("machine: {}", machine());
    println!(
        "adapter: {} ({:?}, {:?}, driver {} {}), WGPU_BACKEND={}, {}x MSAA",
        info.name,
        info.backend,
        info.device_type,
        info.driver,
        info.driver_info,
        std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "(unset)".into()),
        renderer.sample_count()
    );

    let mut cell = build_cell(&renderer);
    // SCALE=s renders every view at s times 640x480 (to see what scales
    // with the pixel count); default 1.
    let scale: f64 = std::env::var("SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    let (width, height) = ((640.0 * scale) as u32, (480.0 * scale) as u32);
    let centre = |n: u32| (f64::from(n) - 1.0) / 2.0;
    let stereo = Intrinsics::new(
        800.0 * scale,
        800.0 * scale,
        centre(width),
        centre(height),
        0.0,
    )
    .unwrap();
    let wrist_k = Intrinsics::new(
        300.0 * scale,
        300.0 * scale,
        centre(width),
        centre(height),
        0.0,
    )
    .unwrap();
    let mut views = renderer.create_views();
    // The stereo pair looks at the table, image-down towards the floor.
    let table = Point3::new(0.35, 0.0, 0.85);
    let (left, right) = (Point3::new(-0.2, -1.6, 1.5), Point3::new(0.4, -1.6, 1.5));
    let left = PinholeCamera::look_along(stereo, left, table - left, -Vector3::z()).unwrap();
    let right = PinholeCamera::look_along(stereo, right, table - right, -Vector3::z()).unwrap();
    views
        .add("left", RenderCamera::new(left, width, height).unwrap())
        .unwrap();
    views
        .add("right", RenderCamera::new(right, width, height).unwrap())
        .unwrap();
    let wrist = views
        .add("wrist", RenderCamera::new(left, width, height).unwrap())
        .unwrap();

    let update = |cell: &mut Cell, views: &mut servocell::render::Views, t: f64| {
        let frames = link_frames(t, cell.links);
        for &(id, link, link_from_part) in &cell.arm {
            cell.scene.set_pose(id, frames[link] * link_from_part);
        }
        // The wrist camera rides on the last link, looking along its z.
        let flange = frames[cell.links - 1] * Pose::translation(0.0, -0.06, 0.1);
        let camera_in_world = flange * Pose::rotation(Vector3::x() * 2.6);
        views
            .set_camera(wrist, PinholeCamera::new(wrist_k, camera_in_world))
            .unwrap();
    };

    // KEEP=n draws only the first n instances (KEEP=0: clear, copy and
    // read-back only), to see where the time goes.
    if let Some(n) = std::env::var("KEEP")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        cell.scene.instances.truncate(n);
        cell.arm.retain(|(id, _, _)| id.0 < n);
    }
    // Warm-up: the first frames compile the pipelines in llvmpipe.
    for i in 0..20 {
        update(&mut cell, &mut views, i as f64 * 0.01);
        renderer.render(&cell.scene, &mut views).unwrap();
    }
    let mut totals = Vec::with_capacity(frames);
    let mut stages: Vec<RenderStats> = Vec::with_capacity(frames);
    let mut update_times = Vec::with_capacity(frames);
    let run_start = Instant::now();
    for i in 0..frames {
        let t0 = Instant::now();
        update(&mut cell, &mut views, 0.2 + i as f64 / 30.0);
        let t1 = Instant::now();
        let stats = renderer.render(&cell.scene, &mut views).unwrap();
        totals.push(t1.elapsed());
        update_times.push(t1 - t0);
        stages.push(stats);
    }
    let wall = run_start.elapsed();
    let last = stages.last().copied().unwrap_or_default();
    println!(
        "scene: {} instances, {} draw calls and {} triangles per frame over 3 views of {width}x{height}",
        cell.scene.instances.len(),
        last.draw_calls,
        last.triangles
    );
    let report = |name: &str, mut v: Vec<Duration>| {
        v.sort();
        println!(
            "  {name:<34} median {:7.3} ms   p99 {:7.3} ms   max {:7.3} ms",
            ms(percentile(&v, 0.5)),
            ms(percentile(&v, 0.99)),
            ms(*v.last().unwrap())
        );
    };
    println!(
        "{frames} frames (3 cameras each, with read-back), {:.2} s wall:",
        wall.as_secs_f64()
    );
    report("render + read-back, all 3 views", totals);
    report(
        "  encode + submit (CPU)",
        stages.iter().map(|s| s.encode_submit).collect(),
    );
    report(
        "  GPU wait (draw + copy)",
        stages.iter().map(|s| s.gpu_wait).collect(),
    );
    report(
        "  map / read-back copy",
        stages.iter().map(|s| s.readback_copy).collect(),
    );
    report("scene update (poses, wrist camera)", update_times);

    // Zero-copy read-back: the pixels lent straight from the mapped buffer.
    let mut zero_copy = Vec::with_capacity(frames);
    let mut checksum = 0u64;
    for i in 0..frames.min(300) {
        update(&mut cell, &mut views, 0.2 + i as f64 / 30.0);
        let t = Instant::now();
        renderer
            .render_with(&cell.scene, &mut views, |_, view| {
                checksum += u64::from(view.pixel(0, view.height() / 2).map_or(0, |p| p[0]));
            })
            .unwrap();
        zero_copy.push(t.elapsed());
    }
    report("render_with (zero-copy), 3 views", zero_copy);
    std::hint::black_box(checksum);

    if let Ok(dir) = std::env::var("SAVE") {
        let paths = views.save_pngs(&dir, frames as u64).unwrap();
        println!("saved {paths:?}");
    }

    // The lockstep stereo task's cycle (runtime.readout = "windows"): the
    // pair each in a 141×141 window around the gripper marker, the wrist
    // camera skipped; and the pair whole, the wrist skipped.
    let ids: Vec<_> = views.ids().collect();
    let window = PixelWindow::around([[f64::from(width) / 2.0, f64::from(height) / 2.0]], 70.0)
        .expect("a finite centre");
    for (name, pair) in [
        (
            "stereo pair in windows, wrist skipped",
            Readout::Window(window),
        ),
        ("stereo pair whole, wrist skipped", Readout::Full),
    ] {
        views.set_readout(ids[0], pair);
        views.set_readout(ids[1], pair);
        views.set_readout(ids[2], Readout::Skip);
        let mut cycle = Vec::with_capacity(frames);
        for i in 0..frames.min(300) {
            update(&mut cell, &mut views, 0.2 + i as f64 / 30.0);
            let t = Instant::now();
            renderer.render(&cell.scene, &mut views).unwrap();
            cycle.push(t.elapsed());
        }
        report(name, cycle);
    }
    for id in &ids {
        views.set_readout(*id, Readout::Full);
    }

    // What a saved frame set costs the writer threads: its three PNGs
    // (atomic, synced) and its animation frame (the mosaic at half size
    // with a caption and marks, then the GIF frame).
    let dir = std::env::temp_dir().join(format!("servocell-render-bench-{}", std::process::id()));
    let mut pngs = Vec::new();
    for i in 0..frames.min(60) {
        update(&mut cell, &mut views, 0.2 + i as f64 / 30.0);
        renderer.render(&cell.scene, &mut views).unwrap();
        let t = Instant::now();
        views.save_pngs(&dir, i as u64).unwrap();
        pngs.push(t.elapsed());
    }
    let _ = std::fs::remove_dir_all(&dir);
    report("save the 3 views as PNG", pngs);
    let (mut mosaics, mut gif_frames) = (Vec::new(), Vec::new());
    let mut gif: Option<GifWriter<Vec<u8>>> = None;
    for i in 0..frames.min(60) {
        update(&mut cell, &mut views, 0.2 + i as f64 / 30.0);
        renderer.render(&cell.scene, &mut views).unwrap();
        let t = Instant::now();
        let panels: Vec<CameraPanel<'_>> = ids
            .iter()
            .map(|id| CameraPanel {
                name: views.name(*id),
                image: views.frame(*id).rgba_view().unwrap(),
                marks: PanelMarks {
                    tracks: vec![(0..=i).map(|k| (300.0 + k as f64, 200.0)).collect()],
                    measured: vec![(300.0 + i as f64, 200.0)],
                    desired: vec![(320.0, 240.0)],
                },
            })
            .collect();
        let caption = vec![
            format!("bench   t = {:.2} s", i as f64 / 10.0),
            format!(
                "image error {:.2} px   TRUE error {:.2} mm",
                40.0 / (1.0 + i as f64),
                9.0
            ),
            "yellow circle: detected, line: its track   cyan cross: desired".to_owned(),
        ];
        let mosaic = compose(&panels, &caption, 2).unwrap();
        let t1 = Instant::now();
        match &mut gif {
            None => gif = Some(GifWriter::start(Vec::new(), &mosaic, 10).unwrap()),
            Some(gif) => gif.frame(&mosaic).unwrap(),
        }
        mosaics.push(t1 - t);
        gif_frames.push(t1.elapsed());
    }
    report("animation frame: mosaic (half size)", mosaics);
    report("animation frame: GIF encoding", gif_frames);

    // One camera at a time, for the per-view cost.
    for id in views.ids().collect::<Vec<_>>() {
        let mut single = renderer.create_views();
        single.add(views.name(id), *views.camera(id)).unwrap();
        let mut one = Vec::with_capacity(frames);
        for _ in 0..frames.min(200) {
            let t = Instant::now();
            renderer.render(&cell.scene, &mut single).unwrap();
            one.push(t.elapsed());
        }
        report(&format!("one view alone ({})", views.name(id)), one);
    }
    println!("load average at the end: {}", load());
}
