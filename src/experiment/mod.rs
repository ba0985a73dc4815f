//! Experiments: sweeps and Monte-Carlo runs over servo laws and calibration
//! errors, their result tables and plots.

pub mod grid;
pub mod hybrid;
pub mod hybrid_report;
pub mod lyapunov;
pub mod output;
pub mod plot;
pub mod report;
pub mod stereo;
