//! `servocell._servocell`: the Python extension over the servocell crate's
//! public API. The Python package `servocell` (python/servocell) re-exports
//! it with the Gymnasium environment; nothing in the crate knows Python.
//!
//! Conventions at this boundary:
//! - every Rust error becomes a Python exception carrying the crate's
//!   message ([`errors`]): `servocell.ScenarioError` (a `ValueError`) for a
//!   bad scenario key or value, `FileNotFoundError` for a missing file,
//!   `servocell.ServocellError` (a `RuntimeError`) for the rest;
//! - no `unwrap`/`expect` on anything a user passes in, and every call
//!   into Rust work runs under `catch_unwind`, so a panic is a
//!   `ServocellError`, never an abort;
//! - the GIL is released (`Python::detach`) while Rust works; long calls
//!   (runs, sweeps) run on a worker thread while the calling thread polls
//!   `Python::check_signals`, so Ctrl-C raises `KeyboardInterrupt` (after
//!   the work under way stopped cleanly through the crate's `CancelFlag`).

use pyo3::prelude::*;

mod benchmark;
mod blocks;
mod cell;
mod convert;
mod errors;
mod pylaw;
mod sweeps;
mod warnings;
mod work;

pub use errors::{ScenarioError, ServocellError};

/// servocell's Rust core: the cell, whole runs, Python laws in the loop,
/// sweeps, and the building blocks of the laws.
#[pymodule]
fn _servocell(m: &Bound<'_, PyModule>) -> PyResult<()> {
    servocell::machine::tune_allocator();
    warnings::install();
    let py = m.py();
    m.add("ServocellError", py.get_type::<ServocellError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<cell::Cell>()?;
    m.add_class::<cell::CellState>()?;
    m.add_class::<cell::FrameBuffer>()?;
    m.add_function(wrap_pyfunction!(pylaw::run, m)?)?;
    m.add_function(wrap_pyfunction!(benchmark::benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(cell::load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(cell::describe, m)?)?;
    m.add_function(wrap_pyfunction!(cell::step_cells, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_stereo, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_stereo_offset, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_stereo_physics, m)?)?;
    m.add_function(wrap_pyfunction!(sweeps::sweep_eye_in_hand, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::point_interaction_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::kim_g, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::kim_dg, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::kim_a, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::kim_b, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::two_view, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::effector_twist, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::camera_twist, m)?)?;
    m.add_function(wrap_pyfunction!(blocks::resolve_twist, m)?)?;
    Ok(())
}
