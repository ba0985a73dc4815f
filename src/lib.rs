//! servocell: a robot workcell simulator with a real-time visual-servoing
//! loop, headless and CPU-only.
//!
//! The modules follow the stages of the loop; see the README for the map,
//! the data flow and the conventions (SI units, z-up world, x-right y-down
//! z-forward cameras, `a_from_b` poses, (v, ω) twists, true versus believed
//! cameras).

/// Display and FromStr for a unit-variant enum, from its serde names: one
/// spelling of every name, in the scenario files, on the command line and
/// in the result files. FromStr's error is serde's, which names the value
/// and every accepted one.
macro_rules! serde_names {
    ($($type:ty),+ $(,)?) => {$(
        serde_plain::derive_display_from_serialize!($type);
        serde_plain::derive_fromstr_from_deserialize!($type, |error| -> String { error.to_string() });
    )+};
}

pub mod camera;
pub mod cancel;
pub mod experiment;
pub mod geometry;
pub mod image;
pub mod machine;
pub mod output;
pub mod physics;
pub mod plot;
pub mod render;
pub mod robot;
pub mod runtime;
pub mod scenario;
pub mod servo;
pub mod vision;
