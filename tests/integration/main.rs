//! servocell's integration tests, one module an area, in one test binary:
//! each test binary links wgpu, Rapier and the whole crate, so one binary is
//! one link instead of ten (issue #23). Run one area with its module path as
//! the filter, e.g. `cargo test --release --test integration -- render::`.

mod command;
mod common;

mod benchmark;
mod cli;
mod eye_in_hand_sweep;
mod fiducial;
mod fuzz_regressions;
mod physics;
mod render;
mod robot;
mod runtime;
mod scenario;
mod shutter;
mod stereo;
mod vision;
