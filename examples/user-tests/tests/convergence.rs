//! A user's convergence test: the shipped stereo scenario, both believed
//! cameras rotated 8° about their own y axes (outward), local Newton, the
//! whole loop (Rapier arm, wgpu-rendered frames, blob detection). It
//! asserts the TRUE error ends within the scenario's 1 cm tolerance.

use std::path::Path;
use std::sync::Arc;

use servocell::cancel::CancelFlag;
use servocell::render::Renderer;
use servocell::runtime::{self, FrameSink, Loop, RunSummary};
use servocell::scenario::Scenario;

#[test]
fn local_newton_converges_with_both_cameras_rotated_8_degrees_outward() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/stereo.toml");
    let overrides = [
        "kim.law=local-newton",
        "kim.error_type=-y/+y",
        "kim.error_angle_deg=8",
    ]
    .map(String::from);
    let scenario = Scenario::load_with_overrides(Some(&file), &overrides).unwrap();
    let cell = scenario.cell(Some(&file)).unwrap();
    let looped = Loop::build(scenario.clone(), cell, Arc::new(Renderer::new().unwrap())).unwrap();

    let record = runtime::run(
        looped,
        scenario.runtime.mode,
        &mut FrameSink::none(),
        &|_| {},
        &CancelFlag::new(),
    )
    .unwrap();
    let summary = RunSummary::new(&scenario, &record, String::new());

    assert!(
        summary.converged,
        "stopped: {} ({})",
        summary.stop_reason, summary.stop_detail
    );
    assert!(summary.final_error_m < scenario.task.tolerance_m);
}
