//! How the gripper point moves: the plant, and the closed-loop field it
//! integrates with RK4.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::outcome::StereoOutcome;
use super::task::StereoSetup;
use crate::experiment::params::{self, ParamError, ParamProblem};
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
        Self::DEFAULT
    }
}

impl PointPlant {
    /// The plant of Section V: RK4 at 0.02 s for 90 s, no speed limit.
    pub const DEFAULT: PointPlant = PointPlant {
        dt_s: 0.02,
        t_max_s: 90.0,
        vmax_m_s: None,
    };
    /// The shortest step, s.
    pub const MIN_DT_S: f64 = 1e-4;
    /// The longest step, s: the loops settle in about a second, and a
    /// coarser step integrates them wrongly.
    pub const MAX_DT_S: f64 = 0.1;
    /// The longest trajectory, s.
    pub const MAX_T_MAX_S: f64 = 3600.0;
    /// The highest speed limit, m/s.
    pub const MAX_VMAX_M_S: f64 = 1000.0;
    /// The most RK4 steps of a trajectory (`t_max_s / dt_s`).
    pub const MAX_STEPS: f64 = 1e6;

    /// `dt_s` when it is a step the loops integrate correctly
    /// ([`PointPlant::MIN_DT_S`] to [`PointPlant::MAX_DT_S`]); else the
    /// error of parameter `dt`.
    pub fn check_dt(dt_s: f64) -> Result<f64, ParamError> {
        let (min, max) = (Self::MIN_DT_S, Self::MAX_DT_S);
        let problem = ParamProblem::Number {
            min,
            max,
            unit: " s",
            why: ": the step must be much shorter than the loop's time constant (1 s for the normalised gains)",
        };
        params::within("dt", dt_s, min, max, problem)
    }

    /// `t_max_s` when it is positive and at most
    /// [`PointPlant::MAX_T_MAX_S`]; else the error of parameter `t_max`.
    pub fn check_t_max(t_max_s: f64) -> Result<f64, ParamError> {
        if t_max_s.is_finite() && t_max_s > 0.0 && t_max_s <= Self::MAX_T_MAX_S {
            Ok(t_max_s)
        } else {
            Err(ParamError::value(
                "t_max",
                t_max_s,
                ParamProblem::Duration {
                    max: Self::MAX_T_MAX_S,
                },
            ))
        }
    }

    /// `vmax_m_s` when it is positive and at most
    /// [`PointPlant::MAX_VMAX_M_S`]; else the error of parameter `vmax`.
    pub fn check_vmax(vmax_m_s: f64) -> Result<f64, ParamError> {
        if vmax_m_s.is_finite() && vmax_m_s > 0.0 && vmax_m_s <= Self::MAX_VMAX_M_S {
            Ok(vmax_m_s)
        } else {
            Err(ParamError::value(
                "vmax",
                vmax_m_s,
                ParamProblem::Speed {
                    max: Self::MAX_VMAX_M_S,
                },
            ))
        }
    }

    /// An error unless the step, the duration and the speed limit are
    /// within their bounds and a trajectory has at most
    /// [`PointPlant::MAX_STEPS`] steps.
    pub fn validate(&self) -> Result<(), ParamError> {
        Self::check_dt(self.dt_s)?;
        Self::check_t_max(self.t_max_s)?;
        if let Some(vmax) = self.vmax_m_s {
            Self::check_vmax(vmax)?;
        }
        let steps = self.t_max_s / self.dt_s;
        if steps > Self::MAX_STEPS {
            return Err(ParamError::whole(
                "t_max",
                ParamProblem::TooManySteps {
                    t_max_s: self.t_max_s,
                    dt_s: self.dt_s,
                    steps,
                    max: Self::MAX_STEPS,
                },
            ));
        }
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plant_is_bounded_so_no_trajectory_hangs() {
        assert!(PointPlant::DEFAULT.validate().is_ok());
        for dt in [0.0, 1e-9, 0.2, f64::NAN, f64::INFINITY] {
            let error = PointPlant::check_dt(dt).unwrap_err();
            assert_eq!(error.param, "dt");
            assert!(
                error
                    .problem
                    .to_string()
                    .starts_with("not a number from 0.0001 to 0.1 s")
            );
        }
        assert!(PointPlant::check_dt(PointPlant::MIN_DT_S).is_ok());
        assert!(PointPlant::check_dt(PointPlant::MAX_DT_S).is_ok());
        for t_max in [0.0, -1.0, 3600.5, f64::INFINITY] {
            assert_eq!(PointPlant::check_t_max(t_max).unwrap_err().param, "t_max");
        }
        assert!(PointPlant::check_t_max(3600.0).is_ok());
        assert_eq!(PointPlant::check_vmax(0.0).unwrap_err().param, "vmax");
        assert_eq!(PointPlant::check_vmax(1000.5).unwrap_err().param, "vmax");
        let plant = PointPlant {
            vmax_m_s: Some(f64::NAN),
            ..PointPlant::DEFAULT
        };
        assert_eq!(plant.validate().unwrap_err().param, "vmax");
        let long = PointPlant {
            dt_s: 1e-4,
            t_max_s: 3600.0,
            vmax_m_s: None,
        };
        let error = long.validate().unwrap_err();
        assert!(
            matches!(error.problem, ParamProblem::TooManySteps { .. }),
            "{error}"
        );
        let short = PointPlant {
            dt_s: 1e-4,
            t_max_s: 100.0,
            vmax_m_s: None,
        };
        assert!(short.validate().is_ok());
    }
}
