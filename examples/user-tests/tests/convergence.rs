//! A user's convergence test: the shipped stereo scenario, both believed
//! cameras rotated 8° about their own y axes (outward), local Newton, the
//! whole loop (Rapier arm, wgpu-rendered frames, blob detection). It
//! asserts the TRUE error ends within the scenario's 1 cm tolerance.

use std::path::Path;

use servocell::Run;

#[test]
fn local_newton_converges_with_both_cameras_rotated_8_degrees_outward() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/stereo.toml");
    let run = Run::load(
        &file,
        &[
            "stereo.law=local-newton",
            "stereo.error_type=-y/+y",
            "stereo.error_angle_deg=8",
        ],
    )
    .unwrap();
    let tolerance_m = run.scenario().task.tolerance_m;
    let summary = run.run().unwrap();

    assert!(
        summary.converged,
        "stopped: {} ({})",
        summary.stop_reason, summary.stop_detail
    );
    assert!(summary.final_error_m < tolerance_m);
}
