//! The servo laws: image errors in, a Cartesian command out.
//!
//! Every law here sees only BELIEVED camera models
//! ([`crate::camera::calibration::Believed`]) and measured image features;
//! the truth stays with the plant.

pub mod classic;
pub mod kim;
pub mod malis;
