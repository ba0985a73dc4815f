//! Building blocks for prototyping laws in numpy: the point interaction
//! matrix, Kim's g, Dg, A and b, triangulation, the two-view estimate, the
//! camera/effector twist maps and the twist resolution.

use nalgebra::{DMatrix, Point3, Vector3, Vector4};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use servocell::camera::PinholeCamera;
use servocell::camera::calibration::Believed;
use servocell::camera::stereo::StereoRig;
use servocell::geometry::{Pose, Twist};
use servocell::servo::classic::interaction_rows;
use servocell::servo::malis::{self, EstimateSource, MotionEstimate};
use servocell::vision::two_view::theta_u;

use crate::cell::Cell;
use crate::convert;
use crate::pylaw::parse_frame;

/// The interaction matrix of image points (Chaumette & Hutchinson; ViSP's
/// vpFeaturePoint): for normalised points `points` (n, 2) = (x, y) =
/// (X/Z, Y/Z) at depths `depths` (n,) (or one depth for all), the
/// (2n, 6) matrix L with ṡ = L v_c, v_c the camera twist (v, ω) in the
/// camera frame. Rows per point: [−1/Z, 0, x/Z, xy, −(1+x²), y] and
/// [0, −1/Z, y/Z, 1+y², −xy, −x].
#[pyfunction]
pub fn point_interaction_matrix<'py>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    depths: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let points = convert::pixels(points, "points (n, 2) normalised x, y")?;
    let (z, _) = convert::floats(depths, "depths")?;
    let z: Vec<f64> = match z.len() {
        1 => vec![z[0]; points.len()],
        n if n == points.len() => z,
        n => {
            return Err(PyValueError::new_err(format!(
                "depths: {n} values for {} points (give one per point, or one for all)",
                points.len()
            )));
        }
    };
    let mut l = DMatrix::zeros(2 * points.len(), 6);
    for (i, (p, &z)) in points.iter().zip(&z).enumerate() {
        for (r, row) in interaction_rows(p.x, p.y, z).iter().enumerate() {
            l.row_mut(2 * i + r).copy_from(&row.transpose());
        }
    }
    Ok(convert::matrix(py, &l))
}

/// A camera from a dict `{"K": (3, 3), "world_from_camera": (4, 4)}` (as
/// `Cell.cameras()` and a law's belief give them).
fn camera(value: &Bound<'_, PyAny>, what: &str) -> PyResult<PinholeCamera> {
    let get = |key: &str| {
        value.get_item(key).map_err(|_| {
            PyTypeError::new_err(format!(
                "{what}: expected a dict with \"K\" and \"world_from_camera\""
            ))
        })
    };
    let k = convert::intrinsics(&get("K")?, &format!("{what}[\"K\"]"))?;
    let pose = convert::pose_from(
        &get("world_from_camera")?,
        &format!("{what}[\"world_from_camera\"]"),
    )?;
    Ok(PinholeCamera::new(k, pose))
}

/// A stereo rig from two camera dicts (left = Kim's camera 1 first).
fn rig(cameras: &Bound<'_, PyAny>) -> PyResult<StereoRig> {
    let cameras = match cameras.get_item("cameras") {
        Ok(inner) if !cameras.is_instance_of::<PyList>() => inner,
        _ => cameras.clone(),
    };
    let n = cameras.len().unwrap_or(0);
    if n != 2 {
        return Err(PyValueError::new_err(format!(
            "cameras: expected two camera dicts (camera 1, camera 2), got {n}"
        )));
    }
    Ok(StereoRig {
        cameras: [
            camera(&cameras.get_item(0)?, "cameras[0]")?,
            camera(&cameras.get_item(1)?, "cameras[1]")?,
        ],
    })
}

fn point(value: &Bound<'_, PyAny>) -> PyResult<Point3<f64>> {
    let p = convert::vector_n(value, 3, "point (x, y, z), world frame, m")?;
    Ok(Point3::new(p[0], p[1], p[2]))
}

fn theta(value: &Bound<'_, PyAny>) -> PyResult<Vector4<f64>> {
    let t = convert::vector_n(value, 4, "theta (u1, v1, u2, v2), px")?;
    Ok(Vector4::new(t[0], t[1], t[2], t[3]))
}

/// Kim's g (eq. 1): the stereo image θ = (u₁, v₁, u₂, v₂) of a world
/// point through `cameras` (two dicts with "K" and "world_from_camera",
/// or a stereo belief dict).
#[pyfunction]
pub fn kim_g<'py>(
    py: Python<'py>,
    cameras: &Bound<'py, PyAny>,
    point: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(convert::vector(
        py,
        rig(cameras)?.project(&self::point(point)?).as_slice(),
    ))
}

/// Kim's Dg (eq. 2): ∂θ/∂r (4, 3) at a world point, px per metre.
#[pyfunction]
pub fn kim_dg<'py>(
    py: Python<'py>,
    cameras: &Bound<'py, PyAny>,
    point: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(convert::fixed(
        py,
        &rig(cameras)?.jacobian(&self::point(point)?),
    ))
}

/// Kim's A(θ) (eq. 3), (4, 3): A(θ) r = b(θ) for the point r imaged at θ.
#[pyfunction]
pub fn kim_a<'py>(
    py: Python<'py>,
    cameras: &Bound<'py, PyAny>,
    theta: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    Ok(convert::fixed(
        py,
        &rig(cameras)?.a_matrix(&self::theta(theta)?),
    ))
}

/// Kim's b(θ) (eq. 3), (4,).
#[pyfunction]
pub fn kim_b<'py>(
    py: Python<'py>,
    cameras: &Bound<'py, PyAny>,
    theta: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(convert::vector(
        py,
        rig(cameras)?.b_vector(&self::theta(theta)?).as_slice(),
    ))
}

/// Kim's g† (eq. 4): the least-squares point [AᵀA]⁻¹Aᵀb (3,) of a stereo
/// image θ, or None when the two rays are parallel.
#[pyfunction]
pub fn triangulate<'py>(
    py: Python<'py>,
    cameras: &Bound<'py, PyAny>,
    theta: &Bound<'py, PyAny>,
) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
    Ok(rig(cameras)?
        .triangulate(&self::theta(theta)?)
        .map(|p| convert::vector(py, p.coords.as_slice())))
}

/// The motion estimate the hybrid laws use (`servo::malis::measure`) from
/// current and reference pixels (n, 2) with the intrinsics `K` (pass the
/// BELIEVED ones, as a law would). With the believed reference depths
/// `reference_depths` (n,), the rotation and the depth ratios come from
/// the resection the laws use (the paper's R̂ = ÃRÃ⁻¹ as a rotation, and
/// ratios unbiased under intrinsic error); without them, from the two-view
/// estimate (the virtual-plane scheme of `vision::two_view`, or the
/// pure-rotation fit near convergence). Returns `{"rotation": R̂ (3, 3)
/// camera_from_reference, "theta_u": (3,) θu of R̂, "e_omega": (3,) θu of
/// R̂ᵀ, "depth_ratios": (n,) Z/Z*, "current_normalised",
/// "reference_normalised": (n, 3) K⁻¹p, "source": "virtual_plane" |
/// "rotation_only" | "resection", "estimate": "resection" | "two-view"}`.
/// Raises ValueError when the estimate fails (fewer than 8 points,
/// degenerate geometry), with why.
#[pyfunction]
#[pyo3(name = "two_view", signature = (current_px, reference_px, K, reference_depths=None))]
#[allow(non_snake_case)]
pub fn two_view<'py>(
    py: Python<'py>,
    current_px: &Bound<'py, PyAny>,
    reference_px: &Bound<'py, PyAny>,
    K: &Bound<'py, PyAny>,
    reference_depths: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let current = convert::pixels(current_px, "current_px")?;
    let reference = convert::pixels(reference_px, "reference_px")?;
    if current.len() != reference.len() {
        return Err(PyValueError::new_err(format!(
            "current_px has {} points, reference_px {}",
            current.len(),
            reference.len()
        )));
    }
    let intrinsics = convert::intrinsics(K, "K")?;
    let believed = Believed::assume_exact(PinholeCamera::new(intrinsics, Pose::identity()));
    let (depths, ratios) = match reference_depths {
        Some(depths) => (
            convert::vector_n(depths, current.len(), "reference_depths")?,
            MotionEstimate::Resection,
        ),
        None => (vec![1.0; current.len()], MotionEstimate::TwoView),
    };
    let m = malis::measure(&current, &reference, &believed, &depths, ratios);
    let m = m.map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("rotation", convert::fixed(py, m.rotation.matrix()))?;
    d.set_item(
        "theta_u",
        convert::vector(py, theta_u(&m.rotation).as_slice()),
    )?;
    d.set_item("e_omega", convert::vector(py, m.e_omega().as_slice()))?;
    d.set_item("depth_ratios", convert::vector(py, &m.depth_ratios))?;
    let rows = |points: &[Vector3<f64>]| -> PyResult<Bound<'py, PyAny>> {
        let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
        Ok(PyArray1::from_vec(py, flat)
            .reshape([points.len(), 3])?
            .into_any())
    };
    d.set_item("current_normalised", rows(&m.current_normalised)?)?;
    d.set_item("reference_normalised", rows(&m.reference_normalised)?)?;
    d.set_item(
        "source",
        match m.source {
            EstimateSource::VirtualPlane => "virtual_plane",
            EstimateSource::RotationOnly => "rotation_only",
            EstimateSource::Resection => "resection",
        },
    )?;
    d.set_item("estimate", m.estimate.to_string())?;
    Ok(d)
}

fn twist6(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Twist> {
    let t = convert::vector_n(value, 6, what)?;
    Ok(Twist {
        linear: Vector3::new(t[0], t[1], t[2]),
        angular: Vector3::new(t[3], t[4], t[5]),
    })
}

/// v_e = W⁻¹ v_c (Malis (12)-(15)): the end-effector twist (its own
/// frame, its origin) of a camera twist (camera frame, camera origin),
/// given `effector_from_camera` (4, 4), the hand-eye (use the BELIEVED one
/// in a law).
#[pyfunction]
pub fn effector_twist<'py>(
    py: Python<'py>,
    effector_from_camera: &Bound<'py, PyAny>,
    camera_twist: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let pose = convert::pose_from(effector_from_camera, "effector_from_camera")?;
    let twist = twist6(camera_twist, "camera_twist")?;
    Ok(convert::vector(
        py,
        malis::effector_twist(&pose.inverse(), &twist)
            .to_vector6()
            .as_slice(),
    ))
}

/// v_c = W v_e: the camera twist of an end-effector twist (the inverse of
/// `effector_twist`).
#[pyfunction]
pub fn camera_twist<'py>(
    py: Python<'py>,
    effector_from_camera: &Bound<'py, PyAny>,
    effector_twist: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let pose = convert::pose_from(effector_from_camera, "effector_from_camera")?;
    let twist = twist6(effector_twist, "effector_twist")?;
    Ok(convert::vector(
        py,
        malis::camera_twist(&pose.inverse(), &twist)
            .to_vector6()
            .as_slice(),
    ))
}

/// `robot::resolve::resolve_twist` on a cell's arm: the joint velocities
/// for `twist` (6,) in `frame` ("world": world axes at the task's tool
/// point; "effector": end-effector axes at its origin) at joints `q`
/// (default: the measured ones), with the loop's parameters. Returns
/// `{"velocities" (dof,), "statuses": [{"status": "no_warning" | ...,
/// ...}], "condition_number", "halted"}`; nothing is commanded.
#[pyfunction]
#[pyo3(signature = (cell, twist, frame="world", q=None))]
pub fn resolve_twist<'py>(
    py: Python<'py>,
    cell: &Bound<'py, Cell>,
    twist: &Bound<'py, PyAny>,
    frame: &str,
    q: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let framed = servocell::servo::FramedTwist {
        twist: twist6(twist, "twist (vx, vy, vz, wx, wy, wz)")?,
        frame: parse_frame(frame)?,
    };
    cell.get().resolve_at(py, &framed, q)
}
