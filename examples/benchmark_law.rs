//! A servo law of one's own, benchmarked beside the built-in ones.
//!
//! The law is IBVS at the desired features with its twist saturated (at
//! most 5 cm/s and 0.5 rad/s at the camera), a common practical variant:
//! v_c = −λ L̂⁺(s*, Ẑ*) (s − s*), scaled down as a whole when it is faster
//! than the limits, then moved to the end-effector through the BELIEVED
//! hand-eye. It is written here, outside servocell, against the public
//! API, and handed to the benchmark with a factory
//! ([`BenchmarkLaw::eye_in_hand`]); the report shows it as a row beside
//! malis-transpose and ibvs.
//!
//! ```sh
//! cargo run --release --example benchmark_law [OUT_DIR] [--kinematic]
//! ```

use std::error::Error;
use std::path::PathBuf;

use nalgebra::{DMatrix, DVector, Vector2, Vector3};

use servocell::experiment::benchmark::{self, BenchmarkLaw, BenchmarkMode, LawSource};
use servocell::geometry::Twist;
use servocell::servo::classic::interaction_rows;
use servocell::servo::malis::effector_twist;
use servocell::servo::{
    EyeInHandBelief, EyeInHandFeatures, LawClock, LawCommand, LawHalt, ServoLaw, TwistFrame,
};

/// IBVS at s* with a saturated camera twist.
struct SaturatedIbvs {
    /// λ, s⁻¹.
    gain: f64,
    /// The fastest camera translation, m/s.
    max_speed_m_s: f64,
    /// The fastest camera rotation, rad/s.
    max_rate_rad_s: f64,
}

/// Why the law has no command.
#[derive(Debug)]
struct Singular;

impl std::fmt::Display for Singular {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the interaction matrix lost rank")
    }
}

impl Error for Singular {}

impl ServoLaw for SaturatedIbvs {
    type Features = EyeInHandFeatures;
    type Belief = EyeInHandBelief;

    fn name(&self) -> std::borrow::Cow<'static, str> {
        "saturated-ibvs".into()
    }

    fn command(
        &mut self,
        features: &EyeInHandFeatures,
        believed: &EyeInHandBelief,
        _clock: LawClock,
    ) -> Result<LawCommand, LawHalt> {
        let intrinsics = believed.camera.intrinsics();
        let normalised = |pixel: &Vector2<f64>| intrinsics.normalized_from_pixel(pixel);
        let n = features.ids.len();
        let mut interaction = DMatrix::zeros(2 * n, 6);
        let mut error = DVector::zeros(2 * n);
        for (i, &id) in features.ids.iter().enumerate() {
            let current = normalised(&features.current_px[i]);
            let desired = normalised(&features.reference_px[i]);
            let depth = believed.reference_depths_m[id];
            for (row, l) in interaction_rows(desired.x, desired.y, depth)
                .iter()
                .enumerate()
            {
                interaction.row_mut(2 * i + row).copy_from(&l.transpose());
            }
            error[2 * i] = current.x - desired.x;
            error[2 * i + 1] = current.y - desired.y;
        }
        let pseudo_inverse = interaction
            .pseudo_inverse(1e-9)
            .map_err(|_| LawHalt::custom(Singular))?;
        let v = -self.gain * (pseudo_inverse * &error);
        let linear = Vector3::new(v[0], v[1], v[2]);
        let angular = Vector3::new(v[3], v[4], v[5]);
        let scale = (self.max_speed_m_s / linear.norm())
            .min(self.max_rate_rad_s / angular.norm())
            .min(1.0);
        let camera = Twist {
            linear: linear * scale,
            angular: angular * scale,
        };
        // The camera twist at the end-effector, through the BELIEVED hand-eye.
        let camera_from_effector = believed.camera.world_from_camera().inverse();
        let twist = effector_twist(&camera_from_effector, &camera);
        Ok(LawCommand::new(
            twist,
            TwistFrame::EffectorAtOrigin,
            error.as_slice().to_vec(),
        ))
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = if args.iter().any(|a| a == "--kinematic") {
        BenchmarkMode::Kinematic
    } else {
        BenchmarkMode::Loop
    };
    let out = args
        .iter()
        .find(|a| !a.starts_with("--"))
        .map_or_else(|| PathBuf::from("out/benchmark-law"), PathBuf::from);
    let mut laws =
        BenchmarkLaw::built_in_named(&["malis-transpose".to_owned(), "ibvs".to_owned()])?;
    laws.push(BenchmarkLaw::eye_in_hand(
        "saturated-ibvs",
        LawSource::Rust,
        |scenario| {
            Box::new(SaturatedIbvs {
                gain: scenario.eye_in_hand.classic_gain,
                max_speed_m_s: 0.05,
                max_rate_rad_s: 0.5,
            })
        },
    ));
    // The quick suite's eye-in-hand tasks (its stereo task has no law here).
    let suite = benchmark::Suite::load("quick", &[])?;
    let tasks: Vec<String> = suite
        .tasks
        .iter()
        .filter(|t| t.kind == servocell::scenario::TaskKind::EyeInHand)
        .map(|t| t.entry.name.clone())
        .collect();
    let cancel = servocell::cancel::CancelFlag::on_ctrl_c()?;
    let report = benchmark::run_to_dir("quick", &tasks, laws, mode, &out, &cancel)?;
    println!(
        "benchmark_law: {} of {} runs succeeded ({}); wrote {} to {}",
        report.successes,
        report.runs,
        mode.description(),
        report.files.join(", "),
        out.display()
    );
    Ok(())
}
