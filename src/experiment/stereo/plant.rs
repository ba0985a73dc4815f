//! How the gripper point moves: the plant, and the closed-loop field it
//! integrates with RK4.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::outcome::StereoOutcome;
use super::task::StereoSetup;
use crate::servo::kim::KimController;

/// How the gripper point moves: ṙ = u, integrated with classical RK4.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointPlant {
    /// Integration step, s.
    pub dt_s: f64,
    /// Duration of a trajectory, s.
    pub t_max_s: f64,
    /// Cartesian speed limit, m/s: commands faster than this are scaled
    /// down to it (none when `None`).
    pub vmax_m_s: Option<f64>,
}

impl Default for PointPlant {
    fn default() -> Self {
        Self {
            dt_s: 0.02,
            t_max_s: 90.0,
            vmax_m_s: None,
        }
    }
}

/// One classical RK4 step of ṙ = f(r), or the outcome that ends the
/// trajectory when a stage leaves the field's domain.
#[inline]
pub fn rk4_step(
    field: &ClosedLoopField,
    position: &Point3<f64>,
    dt: f64,
) -> Result<Point3<f64>, StereoOutcome> {
    let k1 = field(position)?;
    let k2 = field(&(position + k1 * (dt / 2.0)))?;
    let k3 = field(&(position + k2 * (dt / 2.0)))?;
    let k4 = field(&(position + k3 * dt))?;
    Ok(position + (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (dt / 6.0))
}

/// The closed-loop vector field r ↦ ṙ = sat(u(g(r))), with the TRUE rig
/// imaging the point, or the outcome that ends a trajectory where the field
/// is not defined (the point is behind a true camera, or the law halts).
pub fn closed_loop_field<'a>(
    task: &'a StereoSetup,
    controller: &'a KimController,
    plant: &'a PointPlant,
) -> impl Fn(&Point3<f64>) -> Result<Vector3<f64>, StereoOutcome> + 'a {
    move |position| {
        let image = task
            .rig
            .observe(position)
            .ok_or(StereoOutcome::LeftView { time_s: 0.0 })?;
        let velocity = controller
            .command(&image)
            .map_err(|_| StereoOutcome::Halted { time_s: 0.0 })?;
        Ok(match plant.vmax_m_s {
            Some(vmax) if velocity.norm() > vmax => velocity * (vmax / velocity.norm()),
            _ => velocity,
        })
    }
}

/// The closed-loop vector field r ↦ ṙ, or the outcome that ends the
/// trajectory where it is not defined.
pub(super) type ClosedLoopField<'a> =
    dyn Fn(&Point3<f64>) -> Result<Vector3<f64>, StereoOutcome> + 'a;
