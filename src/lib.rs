//! servocell: a robot workcell simulator with a real-time visual-servoing
//! loop, headless and CPU-only.
//!
//! # The loop
//!
//! ```text
//! scenario ──▶ physics (Rapier arm, 1 kHz) ──arm state──▶ camera stage (wgpu: every camera, 30 Hz)
//!                    ▲                                         │ frames
//!                    │                                         ▼
//!                    │                                   faults (drop, delay, noise)
//!                    │                                         │
//!   joint velocities └── resolution (Jacobian at the ◀── task: perception → features
//!                        measured joints, statuses)          → law (BELIEVED cameras) → twist
//! ```
//!
//! A [`scenario::Scenario`] (TOML, validated) resolves to a
//! [`scenario::Cell`]; [`runtime::Loop`] builds every stage from it and
//! [`runtime::run`] (or [`runtime::run_to_dir`], which also writes the
//! frames, `animation.gif`, `log.csv`, `features.csv`, `summary.json` and
//! the plots) runs it in lockstep or
//! in real time. The sweeps of [`experiment`] reproduce the papers'
//! experiments with the same laws.
//!
//! # Extension points
//!
//! - **A law**: implement [`servo::ServoLaw`] (features and what the law
//!   believes in, a [`servo::FramedTwist`] out) and hand it to a built-in
//!   task with [`Run::stereo_law`] or [`Run::eye_in_hand_law`] (or
//!   [`runtime::Loop::build_with_law`] to drive the loop yourself).
//!   The built-in laws are built by [`servo::kim::KimServo::new`] and
//!   [`servo::eye_in_hand_law`].
//! - **A task**: implement [`runtime::Task`] (perception + law) and its
//!   [`runtime::Convergence`] (the TRUE error and its tolerance) and build
//!   the loop with [`runtime::Loop::build_with_task`].
//! - **Stepping the cell yourself**: [`runtime::Loop::capture`],
//!   [`runtime::Loop::cycle`], [`runtime::Loop::step_for`] and the public
//!   stages ([`runtime::StereoPerception`], [`physics::ArmSimulation`]).
//!
//! `examples/` in the repository shows each: a law of one's own through
//! the full loop (`custom_law`), the cell stepped by hand (`step_cell`),
//! and a user's own convergence test in a crate of its own (`user-tests`).
//!
//! The front door is [`Run`]: a scenario (a shipped one by name, a file, or
//! a [`Scenario`] built in code), optionally a law of one's own, an output
//! folder, and [`Run::run`]. The names a user needs are re-exported at the
//! root and in [`prelude`]. A law of one's own in the stereo task, run
//! through the whole loop:
//!
//! ```no_run
//! use servocell::prelude::*;
//!
//! struct Proportional;
//! impl ServoLaw for Proportional {
//!     type Features = StereoFeatures;
//!     type Belief = StereoBelief;
//!     fn command(&mut self, f: &StereoFeatures, b: &StereoBelief, _: LawClock) -> Result<LawCommand, LawHalt> {
//!         let lost = || LawHalt::MissingFeature("untriangulable".into());
//!         let error = b.rig.triangulate(&f.target).ok_or_else(lost)? - b.rig.triangulate(&f.image).ok_or_else(lost)?;
//!         Ok(LawCommand::new(Twist::linear(error), TwistFrame::WorldAtToolPoint, error.as_slice().to_vec()))
//!     }
//! }
//!
//! fn main() -> Result<(), servocell::RuntimeError> {
//!     let summary = Run::new(Scenario::default())
//!         .stereo_law(Proportional)
//!         .out("out/mine")
//!         .overwrite(true)
//!         .run()?;
//!     assert!(summary.converged);
//!     Ok(())
//! }
//! ```
//!
//! # Layers
//!
//! Modules sit on floors and import only their own floor or below (checked
//! by `scripts/check_layers.py`): the base ([`geometry`], [`image`],
//! [`output`], [`plot`], [`mosaic`], [`cancel`], [`machine`]); [`camera`] and
//! [`robot`]; [`physics`], [`render`] and [`vision`]; [`servo`];
//! [`scenario`]; [`runtime`]; [`experiment`]. Conventions: SI units, z-up
//! world, x-right y-down z-forward cameras, `a_from_b` poses, (v, ω)
//! twists, true versus believed cameras.

/// Display and FromStr for a unit-variant enum, from its serde names: one
/// spelling of every name, in the scenario files, on the command line and
/// in the result files. FromStr's error is serde's ([`serde_plain::Error`]),
/// which names the value and every accepted one.
macro_rules! serde_names {
    ($($type:ty),+ $(,)?) => {$(
        serde_plain::derive_display_from_serialize!($type);
        serde_plain::derive_fromstr_from_deserialize!($type);
    )+};
}

pub mod camera;
pub mod cancel;
mod cli;
pub mod experiment;
pub mod geometry;
pub mod image;
pub(crate) mod input;
pub mod machine;
pub mod mosaic;
pub mod output;
pub mod physics;
pub mod plot;
pub mod render;
pub mod robot;
pub mod runtime;
pub mod scenario;
pub mod servo;
pub mod vision;

/// The `servocell` binary's `main`: the command line is built into the
/// library so that what only it uses stays crate-private. Not API.
#[doc(hidden)]
pub fn cli_main() -> std::process::ExitCode {
    machine::tune_allocator();
    cli::main()
}

pub use cancel::CancelFlag;
pub use geometry::{Pose, Twist};
pub use render::Renderer;
pub use runtime::{Loop, Run, RunSummary, RuntimeError, TaskLaw};
pub use scenario::{Cell, Scenario, ScenarioError};
pub use servo::{
    EyeInHandBelief, EyeInHandFeatures, FramedTwist, LawClock, LawCommand, LawHalt, SavedState,
    ServoLaw, StereoBelief, StereoFeatures, TwistFrame,
};

/// What a user of servocell needs in one import: `use servocell::prelude::*;`
/// brings [`Run`] and the scenario, the law trait with its features,
/// beliefs and commands, and the twist types.
pub mod prelude {
    pub use crate::{
        CancelFlag, EyeInHandBelief, EyeInHandFeatures, FramedTwist, LawClock, LawCommand, LawHalt,
        Pose, Run, RunSummary, RuntimeError, SavedState, Scenario, ServoLaw, StereoBelief,
        StereoFeatures, TaskLaw, Twist, TwistFrame,
    };
}

/// The README and the user guide's chapters, whose Rust samples rustdoc
/// compiles (and runs, unless marked `no_run`) with the crate's doctests.
#[cfg(doctest)]
mod user_guide {
    macro_rules! chapters {
        ($($name:ident = $file:literal),+ $(,)?) => {$(
            #[doc = include_str!($file)]
            pub struct $name;
        )+};
    }
    chapters!(
        Readme = "../README.md",
        Introduction = "../docs/book/src/introduction.md",
        GettingStarted = "../docs/book/src/getting-started.md",
        Cli = "../docs/book/src/cli.md",
        Scenario = "../docs/book/src/scenario.md",
        ScenarioReference = "../docs/book/src/scenario-reference.md",
        Cameras = "../docs/book/src/cameras.md",
        Robots = "../docs/book/src/robots.md",
        Laws = "../docs/book/src/laws.md",
        Tasks = "../docs/book/src/tasks.md",
        Python = "../docs/book/src/python.md",
        Kim = "../docs/book/src/kim.md",
        Malis = "../docs/book/src/malis.md",
        Benchmark = "../docs/book/src/benchmark.md",
        SweepsAndClusters = "../docs/book/src/sweeps-and-clusters.md",
        PhysicsAndVision = "../docs/book/src/physics-and-vision.md",
        Performance = "../docs/book/src/performance.md",
        Design = "../docs/book/src/design.md",
    );
}
