//! The closed loop end to end: physics, rendering, detection, the servo
//! laws and the motors, in lockstep (and once in realtime).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::Vector2;
use servocell::cancel::CancelFlag;
use servocell::render::Renderer;
use servocell::runtime::{self, FrameSink, Loop, RunRecord, RunSummary, StopReason};
use servocell::scenario::Scenario;

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

/// Runs `file` with `overrides` to its end, saving nothing.
fn run(file: &str, overrides: &[&str]) -> (RunRecord, RunSummary) {
    let path = asset(file);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let mode = scenario.runtime.mode;
    let looped = Loop::build(scenario.clone(), cell, Arc::new(Renderer::new().unwrap())).unwrap();
    let record = runtime::run(
        looped,
        mode,
        &mut FrameSink::none(),
        &|_| {},
        &CancelFlag::new(),
    )
    .unwrap();
    let summary = RunSummary::new(&scenario, &record, String::new());
    println!(
        "{file} {overrides:?}: {} after {:.2} s ({}), final error {:.2} mm, {:.2}x real time, p2c {:?}",
        if summary.converged {
            "converged"
        } else {
            "not converged"
        },
        summary.sim_time_s,
        summary.stop_reason,
        summary.final_error_m * 1e3,
        summary.real_time_factor,
        summary.latency_ms.get("perception_to_command"),
    );
    (record, summary)
}

#[test]
fn stereo_local_newton_converges_where_global_newton_fails_under_outward_rotation() {
    // Both believed cameras rotated 11° outward (assets/stereo.toml): from
    // this start the kinematic loop at 30 Hz loses global Newton (the
    // believed rays meet far behind the target and it runs away) and keeps
    // local Newton, whose gain is fixed at the target image.
    let (_, local) = run("stereo.toml", &[]);
    assert!(local.converged, "local Newton: {local:?}");
    assert!(local.final_error_m < 0.01);
    let (record, global) = run("stereo.toml", &["stereo.law=global-newton"]);
    assert!(!global.converged, "global Newton converged: {global:?}");
    let closest = record
        .rows
        .iter()
        .map(|row| row.error_m)
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest > 0.05,
        "global Newton came within {closest} m of the target"
    );
}

#[test]
fn wrist_converges_under_the_papers_calibration_errors() {
    // 50 % intrinsic errors, 20° and 20 cm of hand-eye error, 20 % depth
    // error (assets/wrist.toml); success as in the paper: 1 mm and 0.1°.
    let (_, summary) = run("wrist.toml", &[]);
    let rotation_deg = summary.final_rotation_error_deg.unwrap();
    println!(
        "final error {:.3} mm ({:.1}x under 1 mm), {:.4} deg ({:.1}x under 0.1 deg)",
        summary.final_error_m * 1e3,
        1e-3 / summary.final_error_m,
        rotation_deg,
        0.1 / rotation_deg
    );
    assert!(summary.converged, "{summary:?}");
    assert!(summary.final_error_m < 1e-3 && rotation_deg < 0.1);
}

#[test]
fn the_same_scenario_and_seed_give_identical_logs() {
    let overrides = [
        "task.duration_s=1.5",
        "faults.pixel_noise_std=3",
        "faults.drop_probability=0.2",
    ];
    let (first, _) = run("stereo.toml", &overrides);
    let (second, _) = run("stereo.toml", &overrides);
    assert_eq!(first.rows.len(), second.rows.len());
    for (a, b) in first.rows.iter().zip(&second.rows) {
        // Bit for bit: compare the formatted rows (NaN = NaN there).
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
    assert!(first.frames_dropped > 0, "the drop fault was exercised");
}

/// The lockstep readout modes change what is drawn, not what the loop
/// sees: rendering the task's cameras only in their perception windows
/// (the default), only the task's cameras, or every camera whole give the
/// same log bit for bit, on both tasks, through acquisition, tracking and
/// the windows that miss (which are rendered whole again), with a sensor
/// on a camera too.
#[test]
fn every_readout_mode_gives_the_same_log() {
    // The sensors too: a pixel's noise is its capture's, however read, and
    // an exposure's instants do not depend on which cameras are read (the
    // wrist camera, moving with the arm, is skipped in two of the modes).
    let sensors: &[&str] = &[
        "task.duration_s=2.5",
        "cameras.0.sensor={ prnu = 0.01 }",
        "cameras.2.sensor={ exposure_s = 0.02 }",
    ];
    // A tool tag is read in a window around where it was, whole when
    // the window misses its ring.
    let tool_tag: Vec<&str> = crate::common::TOOL_TAG
        .iter()
        .copied()
        .chain(["task.duration_s=2.5"])
        .collect();
    for (file, settings) in [
        ("stereo.toml", &["task.duration_s=2.5"][..]),
        ("wrist.toml", &["task.duration_s=3"][..]),
        ("stereo.toml", sensors),
        ("stereo.toml", &tool_tag[..]),
    ] {
        let logs: Vec<(RunRecord, RunSummary)> = ["full", "task-cameras", "windows"]
            .iter()
            .map(|mode| {
                let readout = format!("runtime.readout={mode}");
                let mut sets: Vec<&str> = settings.to_vec();
                sets.push(&readout);
                run(file, &sets)
            })
            .collect();
        for (record, _) in &logs[1..] {
            assert_eq!(record.rows.len(), logs[0].0.rows.len(), "{file}");
            for (a, b) in record.rows.iter().zip(&logs[0].0.rows) {
                assert_eq!(format!("{a:?}"), format!("{b:?}"), "{file}");
            }
        }
        let windows = &logs[2].1.latency_ms;
        let steady = windows["perception_to_command_steady"].samples;
        let acquisition = windows
            .get("perception_to_command_acquisition")
            .map_or(0, |l| l.samples);
        println!("{file}: {steady} steady cycles, {acquisition} acquisition cycles");
        assert!(
            steady > 10 * acquisition,
            "{file}: {steady} steady, {acquisition} acquisition"
        );
        assert!(!logs[0].1.latency_ms.contains_key("render_whole"));
    }
}

/// Four fixed cameras, two stereo pairs (assets/two-pairs.toml): the
/// stereo task converges on the pair it names, and on Kim's pair it is the
/// run of assets/stereo.toml bit for bit (the other cameras are drawn but
/// not looked at).
#[test]
fn the_stereo_task_runs_on_the_pair_it_names_among_four_cameras() {
    let path = asset("two-pairs.toml");
    let cell = Scenario::load(&path).unwrap().cell(Some(&path)).unwrap();
    let names: Vec<&str> = cell.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        ["stereo_left", "stereo_right", "high_left", "high_right"]
    );
    assert_eq!(cell.stereo.unwrap().cameras, [2, 3]);
    let (high, summary) = run("two-pairs.toml", &[]);
    assert!(summary.converged, "the high pair: {summary:?}");
    assert!(summary.final_error_m < 0.01);
    let (kim, summary) = run(
        "two-pairs.toml",
        &["stereo.cameras=[\"stereo_left\", \"stereo_right\"]"],
    );
    assert!(summary.converged);
    let (alone, _) = run("stereo.toml", &[]);
    assert_eq!(kim.rows.len(), alone.rows.len());
    for (a, b) in kim.rows.iter().zip(&alone.rows) {
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }
    // The two pairs see the marker differently: the image errors differ.
    assert_ne!(high.rows[0].image_error_px, kim.rows[0].image_error_px);
}

/// A lens-distortion error is one more calibration error: the true lenses
/// are pinholes, the believed ones barrel-distorted (k1 = -0.3, k2 = 0.05;
/// k1 = -0.3 alone folds back inside the image and is refused), and the
/// stereo task undistorts what it measures with the BELIEVED lenses before
/// the law sees it. The law's commands change (the twist of the first
/// cycle differs), and local Newton still converges.
#[test]
fn a_believed_lens_distortion_is_an_injected_calibration_error() {
    let lens = "{ model = \"plumb_bob\", k1 = -0.3, k2 = 0.05 }";
    let sets = [0, 1].map(|i| format!("cameras.{i}.believed.intrinsics.distortion={lens}"));
    let (distorted, summary) = run("stereo.toml", &[&sets[0], &sets[1]]);
    assert!(summary.converged, "{summary:?}");
    assert!(summary.final_error_m < 0.01);
    let (exact, _) = run("stereo.toml", &["task.duration_s=0.1"]);
    assert_eq!(
        distorted.rows[0].image_error_px, exact.rows[0].image_error_px,
        "the same pixels were measured"
    );
    assert_ne!(
        distorted.rows[0].twist_in_world, exact.rows[0].twist_in_world,
        "the law saw undistorted features"
    );
}

/// Real lenses on the stereo pair (barrel distortion, rendered by the lens
/// pass): undistorting with the believed lenses (here the true ones) the
/// task converges as with pinholes. Believing them pinholes it converges
/// too, to the same point (the image error is zero where the marker covers
/// the target in both images, whatever the belief: Kim's robustness), on
/// another path.
#[test]
fn distorted_stereo_cameras_converge_when_the_lenses_are_believed() {
    let lens = "{ model = \"plumb_bob\", k1 = -0.2, k2 = 0.05 }";
    let truth = [0, 1].map(|i| format!("cameras.{i}.intrinsics.distortion={lens}"));
    let (believed, summary) = run("stereo.toml", &[&truth[0], &truth[1]]);
    assert!(summary.converged, "{summary:?}");
    assert!(summary.final_error_m < 0.01);
    let pinhole = [0, 1]
        .map(|i| format!("cameras.{i}.believed.intrinsics.distortion={{ model = \"plumb_bob\" }}"));
    let (wrong, wrong_summary) = run(
        "stereo.toml",
        &[&truth[0], &truth[1], &pinhole[0], &pinhole[1]],
    );
    assert!(wrong_summary.converged, "{wrong_summary:?}");
    assert!(wrong_summary.final_error_m < 0.01);
    // The paths differ by more than a millimetre somewhere.
    let apart_m = believed
        .rows
        .iter()
        .zip(&wrong.rows)
        .map(|(a, b)| (a.error_m - b.error_m).abs())
        .fold(0.0, f64::max);
    assert!(apart_m > 1e-3, "the paths are {apart_m} m apart at most");
}

#[test]
fn rows_carry_every_feature_measured_and_desired_and_the_effector_pose() {
    for (file, cameras, per_camera) in [
        ("stereo.toml", &["stereo_left", "stereo_right"][..], 1),
        ("wrist.toml", &["wrist"][..], 16),
    ] {
        let (record, _) = run(file, &["task.duration_s=1.0"]);
        let path = asset(file);
        let cell = Scenario::load_with_overrides(Some(&path), &[])
            .unwrap()
            .cell(Some(&path))
            .unwrap();
        let servoing: Vec<_> = record
            .rows
            .iter()
            .filter(|row| row.status == "servoing")
            .collect();
        assert!(servoing.len() > 20, "{file}: {} cycles", servoing.len());
        for row in servoing {
            assert_eq!(row.features.len(), cameras.len() * per_camera, "{file}");
            for camera in cameras {
                let seen = row.features.iter().filter(|f| f.camera == *camera).count();
                assert_eq!(seen, per_camera, "{file} {camera}");
            }
            // The image error the law saw, from the logged features: ‖θ_d − θ‖
            // for the stereo task, the RMS distance to s* for the wrist.
            let squares: Vec<f64> = row
                .features
                .iter()
                .filter_map(|f| Some((f.measured_px? - f.desired_px?).norm_squared()))
                .collect();
            let sum: f64 = squares.iter().sum();
            let from_features = if file == "wrist.toml" {
                (sum / squares.len() as f64).sqrt()
            } else {
                sum.sqrt()
            };
            assert!(
                (from_features - row.image_error_px).abs() < 1e-9,
                "{file} at {}: {from_features} vs {}",
                row.t_s,
                row.image_error_px
            );
            // The effector pose is the physics' link pose: forward
            // kinematics at the measured joints agrees to a fraction of a mm.
            let fk = cell
                .robot
                .forward_kinematics(&row.q, &cell.world_from_base)
                .unwrap()
                .world_from_link[cell.effector_link.0];
            let offset = fk.inverse() * row.world_from_effector;
            assert!(
                offset.translation.vector.norm() < 5e-4 && offset.rotation.angle() < 1e-3,
                "{file} at {}: {offset:?}",
                row.t_s
            );
        }
        let moved = record
            .rows
            .first()
            .unwrap()
            .world_from_effector
            .translation
            .vector
            - record
                .rows
                .last()
                .unwrap()
                .world_from_effector
                .translation
                .vector;
        assert!(moved.norm() > 0.01, "{file}: the effector moved {moved}");
    }
}

#[test]
fn an_occluded_camera_makes_the_loop_hold_then_converge() {
    let (record, summary) = run(
        "stereo.toml",
        &[
            "faults.occlusion_start_s=0.6",
            "faults.occlusion_duration_s=1.0",
        ],
    );
    assert!(summary.converged, "{summary:?}");
    // Once the held command has timed out (0.1 s), the arm is at rest until
    // the card is gone.
    let held: Vec<_> = record
        .rows
        .iter()
        .filter(|row| row.t_s > 1.0 && row.t_s < 1.6)
        .collect();
    assert!(!held.is_empty());
    for row in held {
        assert_eq!(row.status, "no_measurement", "t = {}", row.t_s);
        assert!(row.held);
        let speed = row.q_dot.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(speed < 0.02, "t = {}: joint speed {speed} rad/s", row.t_s);
    }
}

#[test]
fn a_target_out_of_view_stops_the_run_with_no_motion() {
    let (record, summary) = run(
        "stereo.toml",
        &[
            "markers.1.xyz=[2.0, 0.55, 0.5]",
            // The start of assets/stereo.toml: the offset is from the target.
            "stereo.start_offset_m=[-1.72, -0.04, -0.26]",
            "task.duration_s=5",
        ],
    );
    assert_eq!(
        record.stop,
        StopReason::FeaturesLost(record_stop_detail(&record),)
    );
    assert!(!summary.converged);
    // The detail says how each camera saw the target (out of view).
    assert!(
        summary
            .stop_detail
            .contains("waiting_for_target: target marker: stereo_left not_seen"),
        "{}",
        summary.stop_detail
    );
    assert!(
        record
            .rows
            .iter()
            .all(|row| row.status == "waiting_for_target")
    );
    let first = &record.rows[0].q;
    let last = &record.rows.last().unwrap().q;
    let moved = first
        .iter()
        .zip(last)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(moved < 1e-3, "the arm moved {moved} rad");
}

fn record_stop_detail(record: &RunRecord) -> String {
    match &record.stop {
        StopReason::FeaturesLost(detail) => detail.clone(),
        other => panic!("stopped for {other:?}"),
    }
}

#[test]
fn dropped_delayed_and_noisy_frames_slow_the_loop_but_it_converges() {
    // At 8° the local Newton loop's fastest eigenvalue is -3.4 s⁻¹, slow
    // against 30 Hz, so two frames of delay, a fifth of the frames lost and
    // noise of 4 grey levels only slow it down.
    let (_, summary) = run(
        "stereo.toml",
        &[
            "stereo.error_angle_deg=8",
            "faults.drop_probability=0.2",
            "faults.delay_frames=2",
            "faults.pixel_noise_std=4",
        ],
    );
    assert!(summary.converged, "{summary:?}");
    assert!(summary.frames_dropped > 0);
}

#[test]
fn one_frame_of_delay_destabilises_local_newton_at_eleven_degrees() {
    // At 11° outward the loop linearised at the target has an eigenvalue of
    // -36 s⁻¹ (the believed depth is that ill-conditioned): λT = 1.2 at
    // 30 Hz, stable without delay (λT < 2) but not with one frame of delay
    // (x' = x - λT x₋₁ needs λT < 1). The closed loop shows exactly that.
    let (_, prompt) = run("stereo.toml", &[]);
    assert!(prompt.converged);
    let (record, delayed) = run(
        "stereo.toml",
        &["faults.delay_frames=1", "task.duration_s=6"],
    );
    assert!(!delayed.converged, "{delayed:?}");
    let last_second: Vec<f64> = record
        .rows
        .iter()
        .filter(|row| row.t_s > delayed.sim_time_s - 1.0)
        .map(|row| row.twist_in_world[1])
        .filter(|v| v.is_finite())
        .collect();
    let sign_changes = last_second
        .windows(2)
        .filter(|w| w[0].signum() != w[1].signum())
        .count();
    let amplitude = last_second.iter().map(|v| v.abs()).fold(0.0, f64::max);
    println!("last second: {sign_changes} sign changes, amplitude {amplitude} m/s");
    // A sustained oscillation: several periods, not a decaying transient.
    assert!(
        sign_changes >= 6 && amplitude > 0.2,
        "the depth command should oscillate: {sign_changes} sign changes, {amplitude} m/s"
    );
}

#[test]
fn perception_to_command_is_timed_once_every_cycle() {
    // How long it takes is for `cargo bench --bench closed_loop` (no
    // wall-clock bound outside a benchmark, issue #26); this checks that it
    // is measured: one sample per cycle (no faults: every frame set reaches
    // control), each cycle either steady or acquisition.
    let (record, summary) = run("stereo.toml", &["task.duration_s=2"]);
    let cycles = record.rows.len();
    assert!(cycles > 1, "{cycles} cycles");
    let latency = summary.latency_ms["perception_to_command"];
    assert_eq!(latency.samples, cycles);
    assert!(
        0.0 <= latency.median && latency.median <= latency.p99 && latency.p99 <= latency.max,
        "{latency:?}"
    );
    let samples = |stage: &str| summary.latency_ms.get(stage).map_or(0, |l| l.samples);
    assert_eq!(
        samples("perception_to_command_steady") + samples("perception_to_command_acquisition"),
        cycles
    );
}

#[test]
fn the_realtime_mode_keeps_pace_with_the_wall_clock() {
    let (record, summary) = run(
        "stereo.toml",
        &[
            "runtime.mode=realtime",
            "task.duration_s=2",
            "task.settle_s=0",
        ],
    );
    println!(
        "realtime: {} cycles, deadline misses {:?}",
        record.rows.len(),
        summary.deadline_misses_by_stage
    );
    // Paced to the wall clock: never ahead of it (how far behind depends on
    // the machine's load: the figures are in the benchmark).
    assert!(
        summary.real_time_factor <= 1.05,
        "real-time factor {}",
        summary.real_time_factor
    );
    // Frame sets reach control (latest-wins may skip some on a busy
    // machine).
    assert!(record.rows.len() >= 10, "{} cycles", record.rows.len());
    assert!(record.rows.iter().any(|row| row.status == "servoing"));
}

#[test]
fn every_eye_in_hand_law_runs_in_the_loop_and_ibvs_and_pbvs_converge() {
    // The wrist scenario carries the paper's Section 4 calibration errors.
    for law in ["ibvs", "pbvs"] {
        let (_, summary) = run("wrist.toml", &[&format!("eye_in_hand.law={law}")]);
        assert_eq!(summary.law, law);
        assert!(summary.converged, "{law}: {summary:?}");
        assert!(summary.final_error_m < 1e-3);
    }
    let (_, planned) = run(
        "wrist.toml",
        &[
            "eye_in_hand.law=malis-transpose-planned",
            "task.duration_s=3",
        ],
    );
    assert_eq!(planned.law, "malis-transpose-planned");
    assert_eq!(planned.cycles.get("law_halted"), None, "{planned:?}");
}

#[test]
fn a_law_of_the_wrong_kind_is_refused_naming_the_task() {
    let path = asset("wrist.toml");
    let scenario = Scenario::load(&path).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let law = runtime::TaskLaw::Stereo(Box::new(servocell::servo::kim::KimServo::new(
        servocell::servo::kim::KimLaw::LocalNewton,
        1.0,
    )));
    let error = Loop::build_with_law(scenario, cell, Arc::new(Renderer::new().unwrap()), law)
        .err()
        .expect("a stereo law cannot run the eye-in-hand task");
    assert!(error.to_string().starts_with("task.kind:"), "{error}");
}

/// A task that commands the flange to move along world x for its first
/// `commands` cycles and then measures nothing: the hold and lost timers
/// are all that moves the arm after that.
struct CommandThenSilence {
    flange: servocell::robot::LinkId,
    commands: usize,
    convergence: Arc<dyn runtime::Convergence>,
}

impl runtime::Task for CommandThenSilence {
    fn cameras(&self) -> Vec<String> {
        Vec::new()
    }
    fn law_name(&self) -> String {
        "command-then-silence".into()
    }
    fn cycle(
        &mut self,
        _capture: &runtime::Capture,
        _now: &runtime::ArmState,
    ) -> Result<runtime::TaskCycle, runtime::RuntimeError> {
        let mut cycle = runtime::TaskCycle {
            status: runtime::CycleStatus::NoMeasurement("silent".into()),
            twist_in_world: None,
            law_command: None,
            image_error_px: f64::NAN,
            features: Vec::new(),
            detection_time: Default::default(),
            law_time: Default::default(),
        };
        if self.commands > 0 {
            self.commands -= 1;
            let point = servocell::robot::resolve::ServoPoint {
                link: self.flange,
                point_in_link: nalgebra::Point3::origin(),
            };
            let twist = nalgebra::Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0);
            cycle.status = runtime::CycleStatus::Servoing(String::new());
            cycle.twist_in_world = Some((point, twist));
        }
        Ok(cycle)
    }
    fn convergence(&self) -> Arc<dyn runtime::Convergence> {
        self.convergence.clone()
    }
}

/// Runs the stereo scenario with `overrides` and a [`CommandThenSilence`]
/// task.
fn run_silent(commands: usize, overrides: &[&str]) -> RunRecord {
    let path = asset("stereo.toml");
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let renderer = Arc::new(Renderer::new().unwrap());
    let looped = Loop::build_with_task(scenario.clone(), cell, renderer, |context| {
        let convergence = runtime::TaskLaw::from_scenario(context.scenario);
        // The stereo task's own TRUE error, from a stereo task built for it.
        let runtime::TaskLaw::Stereo(law) = convergence else {
            unreachable!("a stereo scenario")
        };
        let stereo =
            runtime::task::StereoTask::new(context.scenario, context.cell, context.camera, law)?;
        Ok(Box::new(CommandThenSilence {
            flange: context.cell.effector_link,
            commands,
            convergence: runtime::Task::convergence(&stereo),
        }))
    })
    .unwrap();
    runtime::run(
        looped,
        scenario.runtime.mode,
        &mut FrameSink::none(),
        &|_| {},
        &CancelFlag::new(),
    )
    .unwrap()
}

#[test]
fn a_command_is_held_for_the_command_timeout_on_the_physics_clock() {
    // Frames every 0.25 s: the one command of t = 0 must be acted on for
    // runtime.command_timeout_s = 0.1 s, not until the next frame.
    let record = run_silent(1, &["runtime.camera_hz=4", "task.duration_s=1"]);
    let moved = |row: &servocell::runtime::LogRow| {
        (row.q.iter().zip(&record.rows[0].q))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let commanded = record.rows[0]
        .command
        .iter()
        .map(|c| c.abs())
        .fold(0.0, f64::max);
    // 0.1 s of the command, give or take the motors' lag; 0.25 s would be
    // 2.5 times as far.
    let ratio = moved(&record.rows[1]) / (commanded * 0.1);
    println!(
        "moved {ratio:.2} x (command x 0.1 s) by t = {}",
        record.rows[1].t_s
    );
    assert!((0.6..1.4).contains(&ratio), "ratio {ratio}");
    assert!(record.rows[1].held);
    // Held at rest afterwards: no further motion between later frames.
    assert!((moved(&record.rows[2]) - moved(&record.rows[1])).abs() < 0.2 * commanded * 0.1);
}

#[test]
fn the_lost_timeout_fires_on_the_physics_clock_between_frames() {
    // One frame every 5 s: with no command at all the run stops 2 s
    // (runtime.lost_timeout_s) into it, not at the next frame.
    let record = run_silent(0, &["runtime.camera_hz=0.2", "task.duration_s=10"]);
    assert!(
        matches!(record.stop, StopReason::FeaturesLost(_)),
        "{:?}",
        record.stop
    );
    assert!(
        (2.0..2.01).contains(&record.sim_time_s),
        "stopped at {} s",
        record.sim_time_s
    );
}

/// Runs a shipped scenario of a stock pybullet_data URDF through the binary,
/// with `SERVOCELL_PACKAGE_PATH` at the folder holding pybullet_data, and
/// returns its summary; `None` (the reason printed) when pybullet_data is
/// not installed (scripts/setup.sh --tests installs it, as CI does).
fn run_stock(file: &str, sets: &[&str]) -> Option<serde_json::Value> {
    let Some(data) = crate::common::robot_data_dir_if_installed("pybullet_data") else {
        eprintln!("skipped: pybullet_data is not installed (scripts/setup.sh --tests installs it)");
        return None;
    };
    let out = std::env::temp_dir().join(format!(
        "servocell-runtime-{}-{file}-{}",
        std::process::id(),
        sets.len()
    ));
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_servocell"));
    command
        .env("SERVOCELL_PACKAGE_PATH", data.parent().unwrap())
        .args(["run", asset(file).to_str().unwrap(), "--overwrite", "--out"])
        .arg(&out)
        .args(["--set", "runtime.frame_stride=0"]);
    for set in sets {
        command.args(["--set", set]);
    }
    let result = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{file} {sets:?}: {stdout}{stderr}");
    println!("{file} {sets:?}: {stdout}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    Some(serde_json::from_str(&summary).unwrap())
}

/// The stock KUKA iiwa of pybullet_data, its URDF unedited (the marker and
/// the wrist camera attached in assets/iiwa-stereo.toml): Kim's task
/// converges under the 11° outward error, and so does Malis's task on the
/// same cell.
#[test]
fn the_stock_iiwa_converges_in_both_tasks_with_markers_and_camera_from_the_scenario() {
    let Some(stereo) = run_stock("iiwa-stereo.toml", &[]) else {
        return;
    };
    assert_eq!(stereo["converged"], true, "{stereo}");
    assert!(stereo["final_error_m"].as_f64().unwrap() < 0.01);
    let wrist = run_stock(
        "iiwa-stereo.toml",
        &["task.kind=eye-in-hand", "task.duration_s=20"],
    )
    .unwrap();
    assert_eq!(wrist["converged"], true, "{wrist}");
    assert!(wrist["final_error_m"].as_f64().unwrap() < 0.01);
}

/// The stock Franka Panda of pybullet_data (assets/panda-wrist.toml: the
/// wrist camera attached to its hand in the scenario): Malis's task
/// converges under the paper's Section 4 errors to its 1 mm and 0.1°, and
/// Kim's task on the marker the scenario puts beyond its fingertips.
#[test]
fn the_stock_panda_converges_in_both_tasks_with_camera_and_marker_from_the_scenario() {
    let Some(wrist) = run_stock("panda-wrist.toml", &[]) else {
        return;
    };
    assert_eq!(wrist["converged"], true, "{wrist}");
    assert!(wrist["final_error_m"].as_f64().unwrap() < 0.001);
    assert!(wrist["final_rotation_error_deg"].as_f64().unwrap() < 0.1);
    let stereo = run_stock(
        "panda-wrist.toml",
        &[
            "task.kind=stereo",
            "task.duration_s=10",
            "task.tolerance_m=0.01",
            "task.tolerance_deg=1",
        ],
    )
    .unwrap();
    assert_eq!(stereo["converged"], true, "{stereo}");
    assert!(stereo["final_error_m"].as_f64().unwrap() < 0.01);
}

/// A stereo law that takes `spin` of CPU time and `sleep` of the wall
/// clock every call, and commands no motion.
struct SlowLaw {
    spin: std::time::Duration,
    sleep: std::time::Duration,
}

impl servocell::servo::ServoLaw for SlowLaw {
    type Features = servocell::servo::StereoFeatures;
    type Belief = servocell::servo::StereoBelief;

    fn command(
        &mut self,
        _: &Self::Features,
        _: &Self::Belief,
        _: servocell::servo::LawClock,
    ) -> Result<servocell::servo::LawCommand, servocell::servo::LawHalt> {
        let until = std::time::Instant::now() + self.spin;
        while std::time::Instant::now() < until {
            std::hint::spin_loop();
        }
        std::thread::sleep(self.sleep);
        Ok(servocell::servo::LawCommand::new(
            servocell::geometry::Twist::default(),
            servocell::servo::TwistFrame::WorldAtToolPoint,
            vec![],
        ))
    }
}

#[test]
fn a_law_over_its_time_budget_stops_the_run_with_a_law_error_blamed_on_the_law() {
    let quiet = ["runtime.frame_stride=0", "runtime.animation_stride=0"];
    let run_with = |law: SlowLaw, overrides: &[&str]| {
        let overrides: Vec<&str> = quiet.iter().chain(overrides).copied().collect();
        servocell::Run::load(asset("stereo.toml"), &overrides)
            .unwrap()
            .stereo_law(law)
            .run()
            .unwrap()
    };
    let ms = std::time::Duration::from_millis;
    // Lockstep: the budget is on the law's CPU time. 20 ms of work against
    // 5 ms: the third call in a row over it stops the run, at once.
    let busy = run_with(
        SlowLaw {
            spin: ms(20),
            sleep: ms(0),
        },
        &["runtime.law_budget_s=0.005"],
    );
    assert_eq!(busy.stop_reason, "law_error", "{busy:?}");
    assert!(
        busy.stop_detail.contains("CPU time") && busy.stop_detail.contains("budget of 5.0 ms"),
        "{}",
        busy.stop_detail
    );
    assert!(!busy.converged && busy.sim_time_s < 0.2, "{busy:?}");
    // Each of its cycles is a deadline miss of the law's stage.
    assert!(busy.deadline_misses_by_stage.law >= 3, "{busy:?}");
    // A law that sleeps uses no CPU time: in lockstep it only slows the run
    // (here for 0.3 s of simulated time), which stays deterministic.
    let asleep = run_with(
        SlowLaw {
            spin: ms(0),
            sleep: ms(10),
        },
        &["runtime.law_budget_s=0.005", "task.duration_s=0.3"],
    );
    assert_eq!(asleep.stop_reason, "duration", "{asleep:?}");
    assert!(asleep.deadline_misses_by_stage.law >= 5, "{asleep:?}");
    // Realtime: the wall clock, and the sleeping law is stopped.
    let realtime = run_with(
        SlowLaw {
            spin: ms(0),
            sleep: ms(20),
        },
        &["runtime.law_budget_s=0.005", "runtime.mode=\"realtime\""],
    );
    assert_eq!(realtime.stop_reason, "law_error", "{realtime:?}");
    assert!(
        realtime.stop_detail.contains("wall clock"),
        "{}",
        realtime.stop_detail
    );
    assert!(realtime.sim_time_s < 1.0, "{realtime:?}");
}

/// A camera with a sensor (`[[cameras]] sensor = {...}`) hands perception
/// what its sensor reads: the same run twice is bit-identical (the noise
/// is seeded), the features move off the noiseless run's by a fraction
/// of a pixel, and the stereo task still converges.
#[test]
fn cameras_with_a_sensor_see_seeded_noise_and_the_loop_still_converges() {
    let with_sensor = [
        "cameras.0.sensor={ exposure_s = 0.008, prnu = 0.01 }",
        "cameras.1.sensor={}",
        "task.duration_s=6",
    ];
    let (noisy, summary) = run("stereo.toml", &with_sensor);
    let (again, _) = run("stereo.toml", &with_sensor);
    let (clean, clean_summary) = run("stereo.toml", &["task.duration_s=6"]);
    assert!(summary.converged && clean_summary.converged);
    let pixels = |record: &RunRecord| -> Vec<Vector2<f64>> {
        record
            .rows
            .iter()
            .flat_map(|row| row.features.iter().filter_map(|f| f.measured_px))
            .collect()
    };
    assert_eq!(
        pixels(&noisy),
        pixels(&again),
        "the sensor's noise is seeded"
    );
    let (noisy_first, clean_first) = (&noisy.rows[0].features, &clean.rows[0].features);
    assert_eq!(noisy_first.len(), clean_first.len());
    let mut moved = Vec::new();
    for (noisy, clean) in noisy_first.iter().zip(clean_first) {
        let (Some(a), Some(b)) = (noisy.measured_px, clean.measured_px) else {
            continue;
        };
        moved.push((a - b).norm());
    }
    println!("first frame: features moved by the sensor {moved:?} px");
    assert!(moved.iter().any(|&d| d > 0.0), "the sensor changed nothing");
    assert!(moved.iter().all(|&d| d < 0.5), "{moved:?} px");
}

/// Issue #27: the eye-in-hand task servos on the corners of four AprilTags
/// (16 points, identified by their codes) seen through the default sensor
/// at a 3 ms exposure, and converges to the paper's tolerance.
#[test]
fn the_wrist_task_converges_on_tag_corners_with_the_sensor_on() {
    let (record, summary) = run(
        "wrist.toml",
        &[
            "object.tags={}",
            "object.markers=4",
            "object.min_separation_m=0.1",
            "eye_in_hand.reference_point=0",
            "cameras.2.sensor={ exposure_s = 0.003 }",
        ],
    );
    assert!(summary.converged, "{summary:?}");
    let first = &record.rows[0].features;
    assert_eq!(first.len(), 16);
    assert_eq!(first[5].name, "tag1.corner1");
    assert!(first.iter().all(|f| f.measured_px.is_some()));
}

/// The stereo task on tag centres: a tool tag servoed to where the pair
/// saw it at the goal (teaching by showing), and the gripper ball onto a
/// target tag in the world. Both converge as the balls do.
#[test]
fn the_stereo_task_converges_on_a_taught_tool_tag_and_onto_a_target_tag() {
    let quiet = ["runtime.frame_stride=0", "runtime.animation_stride=0"];
    let tool: Vec<&str> = crate::common::TOOL_TAG
        .iter()
        .chain(&quiet)
        .copied()
        .collect();
    let (record, summary) = run("stereo.toml", &tool);
    assert!(summary.converged, "{summary:?}");
    let first = &record.rows[0].features;
    assert_eq!(first.len(), 2);
    assert!(
        first
            .iter()
            .all(|f| f.measured_px.is_some() && f.desired_px.is_some()),
        "{first:?}"
    );
    // The taught target is a place, not drawn, and nothing to look for.
    let path = asset("stereo.toml");
    let overrides: Vec<String> = crate::common::TOOL_TAG
        .iter()
        .map(|s| s.to_string())
        .collect();
    let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let renderer = Arc::new(Renderer::new().unwrap());
    let looped = Loop::build(scenario.clone(), cell.clone(), renderer.clone()).unwrap();
    let objects = looped.scene_objects();
    assert!(objects.iter().any(|o| o == "marker gripper"), "{objects:?}");
    assert!(!objects.iter().any(|o| o == "marker target"), "{objects:?}");
    let refused = runtime::StereoPerception::of_cell(&cell, [0, 1])
        .err()
        .unwrap()
        .to_string();
    assert!(
        refused.contains("stereo.target") && refused.contains("taught"),
        "{refused}"
    );
    // Taught where the pair cannot see the tool: refused, naming the place.
    let mut hidden = overrides.clone();
    hidden.extend([
        "markers.1.xyz=[0.0, 0.9, 0.2]".into(),
        "stereo.start_offset_m=[0.0, 0.0, 0.0]".into(),
    ]);
    let scenario = Scenario::load_with_overrides(Some(&path), &hidden).unwrap();
    let cell = scenario.cell(Some(&path)).unwrap();
    let refused = Loop::build(scenario, cell, renderer)
        .err()
        .unwrap()
        .to_string();
    assert!(
        refused.contains("stereo.target") && refused.contains("[0.0, 0.9, 0.2]"),
        "{refused}"
    );
    let target = [
        "markers.1={ name = \"target\", xyz = [0.0, 0.55, 0.5], rpy = [1.5708, 0.0, 0.0], tag = { family = \"tag36h11\", id = 1, size_m = 0.06 } }",
    ];
    let target: Vec<&str> = target.iter().chain(&quiet).copied().collect();
    let (_, summary) = run("stereo.toml", &target);
    assert!(summary.converged, "{summary:?}");
}

/// Steps `looped` through `cycles` camera cycles as the lockstep loop does
/// (physics to the next camera instant, capture through the faults,
/// perception and law in windows, the command applied), from the camera
/// instant `next_capture_s`; one line per cycle: the time, the joints, what
/// was delivered, the status and the command, every number to the bit.
fn step_cycles(looped: &mut Loop, next_capture_s: &mut f64, cycles: usize) -> Vec<String> {
    let period_s = 1.0 / looped.scenario().runtime.camera_hz;
    let bits = |values: &[f64]| values.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    (0..cycles)
        .map(|_| {
            while looped.time_s() + 1e-9 < *next_capture_s {
                looped.step();
            }
            *next_capture_s += period_s;
            let state = looped.state();
            let readouts = looped.readouts(false);
            let (delivery, delivered) = looped
                .capture_through_faults(state.clone(), readouts)
                .unwrap();
            let mut line = format!(
                "{} {:?} {}",
                state.t_s.to_bits(),
                bits(state.q.as_slice()),
                delivery.name()
            );
            if let Some(mut capture) = delivered {
                let output = looped
                    .cycle_in_windows(&mut capture, &state, &mut runtime::Timings::default())
                    .unwrap()
                    .output;
                line += &format!(" {} {}", output.status.name(), output.status.detail());
                if let Some(command) = &output.command {
                    looped.command_velocities(command.velocities.as_slice());
                    line += &format!(" {:?}", bits(command.velocities.as_slice()));
                }
            }
            line
        })
        .collect()
}

/// A saved loop goes on, once restored, exactly as it went on from the
/// save, to the bit: in the loop that saved it (twice over) and in another
/// loop built from the same scenario; with a sensor, an exposure over the
/// motion, every fault that draws or queues frames, and laws that keep
/// state (Kim's latched controller, Malis's planned path).
#[test]
fn a_restored_loop_goes_on_exactly_as_it_did_from_the_save() {
    let cases: [(&str, &[&str]); 4] = [
        (
            "stereo.toml",
            &[
                "cameras.0.sensor={ exposure_s = 0.008 }",
                "faults.drop_probability=0.1",
                "faults.delay_frames=1",
                "faults.feature_noise_px=0.2",
                "faults.seed=7",
            ],
        ),
        // Read in windows (no delay or pixel noise), both cameras with a
        // sensor, one integrating its exposure over the motion.
        (
            "stereo.toml",
            &[
                "cameras.0.sensor={ exposure_s = 0.008 }",
                "cameras.1.sensor={}",
                "faults.drop_probability=0.1",
            ],
        ),
        (
            "wrist.toml",
            &[
                "eye_in_hand.law=\"malis-transpose-planned\"",
                "faults.feature_noise_px=0.2",
                "faults.drop_probability=0.1",
            ],
        ),
        (
            "wrist.toml",
            &[
                "object.tags={}",
                "object.markers=4",
                "object.min_separation_m=0.1",
                "eye_in_hand.reference_point=0",
                "runtime.features=\"projected\"",
                "faults.feature_noise_px=0.2",
            ],
        ),
    ];
    let renderer = Arc::new(Renderer::new().unwrap());
    for (file, overrides) in cases {
        let path = asset(file);
        let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        let scenario = Scenario::load_with_overrides(Some(&path), &overrides).unwrap();
        let build = || {
            let cell = scenario.cell(Some(&path)).unwrap();
            Loop::build(scenario.clone(), cell, renderer.clone()).unwrap()
        };
        let mut looped = build();
        let mut next_capture_s = 0.0;
        step_cycles(&mut looped, &mut next_capture_s, 25);
        let saved = looped.save().unwrap();
        let saved_next_s = next_capture_s;
        let after_save = step_cycles(&mut looped, &mut next_capture_s, 40);
        assert!(
            after_save.iter().any(|line| line.contains("servoing")),
            "{file}: {after_save:#?}"
        );
        for again in 0..2 {
            looped.restore(&saved).unwrap();
            let mut next_s = saved_next_s;
            let restored = step_cycles(&mut looped, &mut next_s, 40);
            assert_eq!(restored, after_save, "{file}, restore {again}");
        }
        let mut other = build();
        other.restore(&saved).unwrap();
        let mut next_s = saved_next_s;
        assert_eq!(
            step_cycles(&mut other, &mut next_s, 40),
            after_save,
            "{file}, restored into another loop"
        );
        // A state of another scenario is refused, and nothing changes.
        let stereo = Scenario::load_with_overrides(Some(&asset("stereo.toml")), &[]).unwrap();
        let mut elsewhere = Loop::build(
            stereo.clone(),
            stereo.cell(Some(&asset("stereo.toml"))).unwrap(),
            renderer.clone(),
        )
        .unwrap();
        let before = elsewhere.state();
        let refused = elsewhere.restore(&saved).unwrap_err().to_string();
        assert!(refused.contains("another scenario"), "{refused}");
        assert_eq!(elsewhere.state().q, before.q);
    }
}

/// A loop whose law cannot be saved refuses to save, naming the law.
#[test]
fn a_loop_whose_law_keeps_an_unsaveable_state_refuses_to_save_naming_it() {
    let scenario = Scenario::load_with_overrides(Some(&asset("stereo.toml")), &[]).unwrap();
    let cell = scenario.cell(Some(&asset("stereo.toml"))).unwrap();
    let law = runtime::TaskLaw::Stereo(Box::new(SlowLaw {
        spin: std::time::Duration::ZERO,
        sleep: std::time::Duration::ZERO,
    }));
    let looped =
        Loop::build_with_law(scenario, cell, Arc::new(Renderer::new().unwrap()), law).unwrap();
    let refused = looped.save().unwrap_err().to_string();
    assert!(
        refused.contains("SlowLaw") && refused.contains("ServoLaw::save"),
        "{refused}"
    );
}

/// With `runtime.features = "projected"` the task's features are the TRUE
/// geometry's projections, with no image rendered for perception: at the
/// start they agree with those detected in the rendered images to a
/// fraction of a pixel, both tasks converge, and the run says which source
/// it used. The faults that act on pixels are refused with it.
#[test]
fn projected_features_agree_with_the_detected_ones_render_nothing_and_converge() {
    let renderer = Arc::new(Renderer::new().unwrap());
    // A lit sphere's image centroid is off its projected centre by its
    // shading (0.10 px for the gripper marker at the default light) and by
    // the perspective: up to 0.29 px in the stereo pair (the small target)
    // and 0.22 px in the wrist camera here, the target or reference
    // included.
    // The tags' corners and centres are not offset: they agree closer.
    let tags = [
        "object.tags={}",
        "object.markers=4",
        "object.min_separation_m=0.1",
        "eye_in_hand.reference_point=0",
    ];
    for (file, extra, bound_px) in [
        ("stereo.toml", &[][..], 0.35),
        ("stereo.toml", &crate::common::TOOL_TAG[..], 0.1),
        ("wrist.toml", &[][..], 0.3),
        ("wrist.toml", &tags[..], 0.05),
    ] {
        let overrides = |features: &str| {
            let mut overrides: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
            overrides.push(format!("runtime.features=\"{features}\""));
            overrides
        };
        let first_features = |features: &str| {
            let path = asset(file);
            let scenario =
                Scenario::load_with_overrides(Some(&path), &overrides(features)).unwrap();
            let cell = scenario.cell(Some(&path)).unwrap();
            let mut looped = Loop::build(scenario, cell, renderer.clone()).unwrap();
            let state = looped.state();
            let readouts = looped.readouts(false);
            let (_, capture) = looped
                .capture_through_faults(state.clone(), readouts)
                .unwrap();
            let mut capture = capture.unwrap();
            let output = looped
                .cycle_in_windows(&mut capture, &state, &mut runtime::Timings::default())
                .unwrap()
                .output;
            (capture, output.features)
        };
        let (detected_capture, detected) = first_features("detected");
        let (projected_capture, projected) = first_features("projected");
        assert!(detected_capture.render_time > std::time::Duration::ZERO);
        assert_eq!(projected_capture.render_time, std::time::Duration::ZERO);
        assert!(
            projected_capture
                .readouts
                .iter()
                .all(|r| *r == servocell::render::Readout::Skip),
            "{:?}",
            projected_capture.readouts
        );
        assert_eq!(detected.len(), projected.len(), "{file}");
        let worst = detected
            .iter()
            .zip(&projected)
            .map(|(d, p)| {
                assert_eq!((&d.camera, &d.name), (&p.camera, &p.name));
                // The target or reference too: latched, taught or
                // rendered at the goal.
                let desired = (d.desired_px.unwrap() - p.desired_px.unwrap()).norm();
                (d.measured_px.unwrap() - p.measured_px.unwrap())
                    .norm()
                    .max(desired)
            })
            .fold(0.0, f64::max);
        println!(
            "{file} {extra:?}: detected and projected features at the start, worst {worst:.3} px"
        );
        assert!(worst < bound_px, "{file} {extra:?}: {worst} px");
        let mut quiet = overrides("projected");
        quiet.extend([
            "runtime.frame_stride=0".into(),
            "runtime.animation_stride=0".into(),
        ]);
        let quiet: Vec<&str> = quiet.iter().map(String::as_str).collect();
        let summary = servocell::Run::load(asset(file), &quiet)
            .unwrap()
            .renderer(renderer.clone())
            .run()
            .unwrap();
        assert!(summary.converged, "{file}: {summary:?}");
        assert_eq!(
            summary.features,
            servocell::scenario::FeatureSource::Projected
        );
    }
    for (fault, key) in [
        ("faults.pixel_noise_std=2", "faults.pixel_noise_std"),
        ("faults.occlusion_start_s=1", "faults.occlusion_start_s"),
        ("cameras.1.sensor={}", "cameras[1].sensor"),
    ] {
        let refused = Scenario::load_with_overrides(
            Some(&asset("stereo.toml")),
            &[
                "runtime.features=\"projected\"".to_owned(),
                fault.to_owned(),
            ],
        )
        .unwrap_err()
        .to_string();
        assert!(
            refused.contains(key) && refused.contains("projected"),
            "{refused}"
        );
    }
}
