//! Between Python values and the crate's: scenario overrides, numpy
//! arrays of vectors, matrices and poses, JSON-shaped results as dicts.

use std::path::Path;

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use servocell::camera::PinholeCamera;
use servocell::geometry::Pose;
use servocell::scenario::Scenario;

use crate::errors::scenario_error;

/// A whole-number argument from Python (`what` names it in the error):
/// from 0 to `u64::MAX`. Taken as a wide integer so that a negative one is
/// a ValueError naming the argument, not a bare OverflowError.
pub fn count(value: i128, what: &str) -> PyResult<u64> {
    u64::try_from(value).map_err(|_| {
        PyValueError::new_err(format!(
            "{what} must be a whole number from 0 to {}, not {value}",
            u64::MAX
        ))
    })
}

/// The `seed` argument ([`count`]).
pub fn seed(seed: Option<i128>) -> PyResult<Option<u64>> {
    seed.map(|seed| count(seed, "seed")).transpose()
}

/// `key=value` overrides from a dict `{"stereo.error_angle_deg": 8}` (values
/// as Python scalars, strings or lists, written as TOML) or a list of
/// `"key=value"` strings (exactly as `--set` takes them); `seed` last.
pub fn overrides(value: Option<&Bound<'_, PyAny>>, seed: Option<u64>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(value) = value.filter(|v| !v.is_none()) {
        if let Ok(dict) = value.cast::<PyDict>() {
            for (key, item) in dict.iter() {
                let key: String = key.extract().map_err(|_| {
                    PyTypeError::new_err("override keys must be strings (dotted scenario keys)")
                })?;
                let toml = to_toml(&key, &item)?;
                out.push(format!("{key}={toml}"));
            }
        } else if let Ok(text) = value.cast::<PyString>() {
            out.push(text.to_cow()?.into_owned());
        } else {
            for item in value.try_iter().map_err(|_| {
                PyTypeError::new_err(
                    "overrides must be a dict {key: value} or a list of \"key=value\" strings",
                )
            })? {
                let item = item?;
                let text: String = item.extract().map_err(|_| {
                    PyTypeError::new_err(format!(
                        "an override in a list must be a \"key=value\" string, got {}",
                        item.repr().map(|r| r.to_string()).unwrap_or_default()
                    ))
                })?;
                out.push(text);
            }
        }
    }
    if let Some(seed) = seed {
        out.push(format!("seed={seed}"));
    }
    Ok(out)
}

/// A Python value as a TOML value, for override `key`.
fn to_toml(key: &str, value: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        let int: i64 = value
            .extract()
            .map_err(|_| PyValueError::new_err(format!("{key}: integer out of range")))?;
        return Ok(toml::Value::Integer(int));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(toml::Value::String(text.to_cow()?.into_owned()));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in dict.iter() {
            let k: String = k.extract()?;
            let inner = to_toml(&format!("{key}.{k}"), &v)?;
            table.insert(k, inner);
        }
        return Ok(toml::Value::Table(table));
    }
    if value.is_instance_of::<PyList>()
        || value.is_instance_of::<PyTuple>()
        || value.hasattr("__array__")? && value.hasattr("tolist")?
    {
        let list = if value.hasattr("tolist")? {
            value.call_method0("tolist")?
        } else {
            value.clone()
        };
        if !(list.is_instance_of::<PyList>() || list.is_instance_of::<PyTuple>()) {
            // A numpy scalar's tolist() is the scalar itself.
            return to_toml(key, &list);
        }
        let items = list
            .try_iter()?
            .map(|item| to_toml(key, &item?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    // Other numbers (numpy scalars): an index is an integer, else a float.
    if let Ok(int) = value
        .call_method0("__index__")
        .and_then(|i| i.extract::<i64>())
    {
        return Ok(toml::Value::Integer(int));
    }
    if let Ok(float) = value.extract::<f64>() {
        return Ok(toml::Value::Float(float));
    }
    Err(PyTypeError::new_err(format!(
        "{key}: cannot write a {} as a scenario value (use a bool, int, float, str or list)",
        value
            .get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_default()
    )))
}

/// Reads and validates a scenario (the built-in default for `None`) with
/// overrides; a deprecated spelling in either is raised as a
/// `FutureWarning`.
pub fn load_scenario(path: Option<&Path>, overrides: &[String]) -> PyResult<Scenario> {
    let loaded = Scenario::load_with_overrides(path, overrides);
    // The notes first, also when the load fails (they may say why).
    Python::attach(crate::warnings::raise_queued)?;
    loaded.map_err(scenario_error)
}

/// A float vector as a 1-D array.
pub fn vector<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

/// A matrix as a 2-D array (row-major).
pub fn matrix<'py>(py: Python<'py>, m: &DMatrix<f64>) -> Bound<'py, PyArray2<f64>> {
    let rows: Vec<f64> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect();
    Array2::from_shape_vec((m.nrows(), m.ncols()), rows)
        .expect("the shape is the matrix's")
        .into_pyarray(py)
}

/// Any fixed-size nalgebra matrix as a 2-D array.
pub fn fixed<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &nalgebra::SMatrix<f64, R, C>,
) -> Bound<'py, PyArray2<f64>> {
    matrix(py, &DMatrix::from_iterator(R, C, m.iter().copied()))
}

/// A pose as its 4×4 homogeneous matrix.
pub fn pose<'py>(py: Python<'py>, pose: &Pose) -> Bound<'py, PyArray2<f64>> {
    fixed(py, &pose.to_homogeneous())
}

/// A camera's parameters: `K` (3×3), `world_from_camera` (4×4, or what
/// the pose means for this camera), `distortion` (5 zeros: a pinhole; the
/// laws get features already undistorted with the believed lens, and
/// `Cell.cameras` overwrites it with each camera's lens), `width`/`height`
/// when known.
pub fn camera<'py>(
    py: Python<'py>,
    camera: &PinholeCamera,
    pose_name: &str,
    size: Option<(u32, u32)>,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("K", fixed::<3, 3>(py, &camera.intrinsics().matrix()))?;
    dict.set_item(pose_name, pose(py, camera.world_from_camera()))?;
    dict.set_item("distortion", vector(py, &[0.0; 5]))?;
    if let Some((w, h)) = size {
        dict.set_item("width", w)?;
        dict.set_item("height", h)?;
    }
    Ok(dict)
}

/// A JSON value as plain Python objects (dicts, lists, floats, ...).
pub fn json<'py>(py: Python<'py>, value: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, json(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// Any serialisable value of the crate as plain Python objects.
pub fn serialised<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_json::to_value(value).map_err(crate::errors::other)?;
    json(py, &value)
}

/// A float array of any shape, flattened, with its shape.
pub fn floats(value: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let array = numpy_floats(value)
        .map_err(|_| PyTypeError::new_err(format!("{what}: expected an array of numbers")))?;
    let shape = array.shape().to_vec();
    let values: Vec<f64> = array.as_array().iter().copied().collect();
    Ok((values, shape))
}

fn numpy_floats<'py>(value: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    let np = value.py().import("numpy")?;
    let array = np.call_method1("asarray", (value, "float64"))?;
    Ok(array.cast_into::<numpy::PyArrayDyn<f64>>()?.readonly())
}

/// A float vector of exactly `n` finite values.
pub fn vector_n(value: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let (values, shape) = floats(value, what)?;
    if values.len() != n || shape.len() > 1 && shape.iter().filter(|&&d| d != 1).count() > 1 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected {n} values, got an array of shape {shape:?}"
        )));
    }
    if let Some(bad) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}[{bad}] = {} is not finite",
            values[bad]
        )));
    }
    Ok(values)
}

/// An (n, 2) array of pixels.
pub fn pixels(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Vector2<f64>>> {
    let (values, shape) = floats(value, what)?;
    if shape.len() != 2 || shape[1] != 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an (n, 2) array of pixels, got shape {shape:?}"
        )));
    }
    Ok(values
        .chunks_exact(2)
        .map(|p| Vector2::new(p[0], p[1]))
        .collect())
}

/// A 3×3 intrinsics matrix K as fx, fy, cx, cy, skew.
pub fn intrinsics(value: &Bound<'_, PyAny>, what: &str) -> PyResult<servocell::camera::Intrinsics> {
    let k = matrix_rc(value, 3, 3, what)?;
    let last_rows = [k[(1, 0)], k[(2, 0)], k[(2, 1)], k[(2, 2)]];
    if !nearly(last_rows, [0.0, 0.0, 0.0, 1.0]) {
        return Err(PyValueError::new_err(format!(
            "{what}: expected [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], got K[1, 0] = {}, K[2] = [{}, {}, {}]",
            last_rows[0], last_rows[1], last_rows[2], last_rows[3]
        )));
    }
    servocell::camera::Intrinsics::new(k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)], k[(0, 1)])
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// Whether `values` are `expected` to 1e-9.
fn nearly<const N: usize>(values: [f64; N], expected: [f64; N]) -> bool {
    values
        .iter()
        .zip(expected)
        .all(|(v, e)| (v - e).abs() <= 1e-9)
}

/// An r×c matrix.
pub fn matrix_rc(
    value: &Bound<'_, PyAny>,
    r: usize,
    c: usize,
    what: &str,
) -> PyResult<DMatrix<f64>> {
    let (values, shape) = floats(value, what)?;
    if shape != [r, c] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a {r}x{c} matrix, got shape {shape:?}"
        )));
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: not every entry is finite"
        )));
    }
    Ok(DMatrix::from_row_slice(r, c, &values))
}

/// A 4×4 rigid transform as a pose (its rotation re-orthonormalised): an
/// orthonormal upper-left block (to 1e-6) of determinant +1 and a last row
/// of [0, 0, 0, 1].
pub fn pose_from(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Pose> {
    let m = matrix_rc(value, 4, 4, what)?;
    let r = Matrix3::from_fn(|i, j| m[(i, j)]);
    if (r.transpose() * r - Matrix3::identity()).abs().max() > 1e-6 || r.determinant() <= 0.0 {
        return Err(PyValueError::new_err(format!(
            "{what}: the upper-left 3x3 block is not a rotation"
        )));
    }
    let last_row = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if !nearly(last_row, [0.0, 0.0, 0.0, 1.0]) {
        return Err(PyValueError::new_err(format!(
            "{what}: the last row is {last_row:?}, not [0, 0, 0, 1]"
        )));
    }
    // The nearest rotation (an iteration from the identity, as
    // `Rotation3::from_matrix` does, stalls on a half turn's symmetric
    // matrix).
    let svd = r.svd(true, true);
    let (u, v_t) = (svd.u.expect("asked for"), svd.v_t.expect("asked for"));
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(u * v_t);
    Ok(Pose::from_parts(
        nalgebra::Translation3::from(Vector3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)])),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}
