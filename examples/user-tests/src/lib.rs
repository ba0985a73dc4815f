//! A user's crate that depends on servocell; its tests are in `tests/`.
