//! servocell: a robot workcell simulator with a real-time visual-servoing
//! loop, headless and CPU-only.
//!
//! The modules follow the stages of the loop; see the README for the map,
//! the data flow and the conventions (SI units, z-up world, x-right y-down
//! z-forward cameras, `a_from_b` poses, (v, ω) twists, true versus believed
//! cameras).

pub mod camera;
pub mod cancel;
pub mod experiment;
pub mod geometry;
pub mod machine;
pub mod physics;
pub mod render;
pub mod robot;
pub mod runtime;
pub mod scenario;
pub mod servo;
pub mod vision;
