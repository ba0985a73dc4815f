//! Time per physics step (Rapier multibody at 1 kHz, motors on, gravity
//! on): the shipped 6-DOF arm and the 7-DOF KUKA iiwa from PyBullet's data
//! (when installed: scripts/setup.sh --tests). Median and p99 over many steps, and
//! the machine.
//!
//! `cargo bench --bench physics`

#[path = "../tests/integration/common.rs"]
mod common;

use std::path::Path;
use std::time::Instant;

use servocell::geometry::Pose;
use servocell::physics::{ArmSimulation, PhysicsParams};
use servocell::robot::load_urdf;

const STEPS: usize = 20_000;

fn main() {
    println!("machine: {}", servocell::machine::describe());
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut arms = vec![(
        "servocell_arm (6-DOF)".to_owned(),
        root.join("urdf/servocell_arm.urdf"),
    )];
    match common::robot_data_dir_if_installed("pybullet_data") {
        Some(dir) => arms.push((
            "kuka_iiwa (7-DOF)".to_owned(),
            dir.join("kuka_iiwa/model.urdf"),
        )),
        None => println!(
            "kuka_iiwa: skipped (pybullet_data not installed; run scripts/setup.sh --tests)"
        ),
    }
    for (name, file) in arms {
        let model = load_urdf(&file).expect("the URDF loads");
        let q0 = vec![0.3; model.dof()];
        let mut sim = ArmSimulation::new(&model, &Pose::identity(), &q0, PhysicsParams::default())
            .expect("the arm builds");
        let mut micros = Vec::with_capacity(STEPS);
        for step in 0..STEPS {
            let t = step as f64 * sim.dt_s();
            let velocities: Vec<f64> = (0..model.dof())
                .map(|j| 0.2 * (t + j as f64).sin())
                .collect();
            sim.command_velocities(&velocities);
            let started = Instant::now();
            sim.step();
            micros.push(started.elapsed().as_secs_f64() * 1e6);
        }
        micros.sort_by(f64::total_cmp);
        println!(
            "{name}: step median {:.1} µs, p99 {:.1} µs over {STEPS} steps at dt = 1 ms (real-time factor {:.0}x)",
            micros[STEPS / 2],
            micros[STEPS * 99 / 100],
            1000.0 / micros[STEPS / 2]
        );
    }
}
