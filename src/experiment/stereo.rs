//! The Monte-Carlo experiment of Kim's Section V: the four laws under
//! rotational (and positional) miscalibration of a fixed stereo pair, in
//! kinematic mode (the gripper point integrates its command, ṙ = u).
//!
//! **The 21 types.** A type rotates camera 1's believed frame about one of
//! its signed principal axes and camera 2's about one of its own, by the
//! same angle: 6 × 6 = 36 pairs. The rig is symmetric under the mirror
//! M = diag(−1, 1, 1) in the plane between the cameras, which swaps them
//! (camera 2's axes are −Mx₁, My₁, Mz₁). A reflection turns a rotation
//! about n by α into one about Mn by −α, so a rotation of camera 1 about
//! its +x becomes one of camera 2 about its +x, and ±y, ±z become ∓y, ∓z.
//! The pair (a₁, a₂) is therefore equivalent to (m(a₂), m(a₁)) with
//! m(±x) = ±x, m(±y) = ∓y, m(±z) = ∓z. The six pairs with a₂ = m(a₁) are
//! their own mirror image and the other 30 fall into 15 mirror pairs:
//! 6 + 15 = 21 types ([`MiscalibrationType::representatives`]).
//!
//! **Convergence** (Section V): the point stays in front of both TRUE
//! cameras at every integration stage and ends within the tolerance (1 cm)
//! of the target at `t_max` (90 s).
//!
//! **Early exit** ([`EarlyExit`]). Most of a sweep's trajectories converge,
//! and integrating each to 90 s would cost ten times what deciding it does.
//! A trajectory is counted as converged once it is inside a Lyapunov region
//! of the target ([`LyapunovRegion`], certified for the RK4 step map the
//! simulation iterates: from its linearisation, then grown along the true
//! map by sampling) and the region's contraction brings it within the
//! tolerance by 90 s; as failed once it is inside the linearised
//! region of a stable spurious equilibrium (found by Newton's method while
//! the point moves slowly), or once it leaves the view; as diverged once it
//! is farther than 100 m from the target (forty times the working
//! distance). The regions rest on linearisation and sampling and the last
//! rule is a cut, so the test suite checks that full integration
//! (`--no-early-exit`) gives the same counts on a sample of cases.

use nalgebra::{Matrix3, Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;

use super::Completed;
use super::lyapunov::{LyapunovRegion, rk4_step_matrix};
use crate::camera::calibration::{Believed, Miscalibration};
use crate::camera::calibration::{MiscalibrationType, believed_rig};
use crate::camera::stereo::StereoRig;
use crate::camera::{CameraError, Intrinsics};
use crate::cancel::CancelFlag;
use crate::servo::StereoBelief;
use crate::servo::kim::{KimController, KimLaw, KimSetupError, normalised_gain};

/// The geometry of the task: the true rig, the target and where trajectories
/// start.
#[derive(Clone, Copy, Debug)]
pub struct StereoTask {
    /// The TRUE cameras: they produce the images and judge visibility.
    pub rig: StereoRig,
    /// The target point, world frame.
    pub target: Point3<f64>,
    /// Initial positions are uniform in the ball of this radius about the
    /// target, metres.
    pub start_radius_m: f64,
    /// Converged means within this distance of the target at the end, m.
    pub tolerance_m: f64,
}

impl StereoTask {
    /// Section V: cameras 1 m apart, target midway and 2.5 m in front of
    /// the baseline, starts within 1 m, tolerance 1 cm. `focal_px` is
    /// free: with normalised gains the results do not depend on it.
    pub fn kim_section_v(focal_px: f64) -> Result<Self, CameraError> {
        let intrinsics = Intrinsics::centred(focal_px, 640, 480)?;
        Ok(Self {
            rig: StereoRig::kim_section_v(Point3::origin(), 1.0, intrinsics)?,
            target: StereoRig::kim_target(Point3::origin(), 2.5),
            start_radius_m: 1.0,
            tolerance_m: 0.01,
        })
    }

    /// `count` points uniform in the start ball, from `seed` (rejection
    /// sampling from the enclosing cube, so the stream is reproducible).
    pub fn sample_starts(&self, count: usize, seed: u64) -> Vec<Point3<f64>> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let mut starts = Vec::with_capacity(count);
        while starts.len() < count {
            let offset = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if offset.norm_squared() <= 1.0 {
                starts.push(self.target + offset * self.start_radius_m);
            }
        }
        starts
    }
}

/// How the gripper point moves: ṙ = u, integrated with classical RK4.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct KinematicPlant {
    /// Integration step, s.
    pub dt_s: f64,
    /// Duration of a trajectory, s.
    pub t_max_s: f64,
    /// Cartesian speed limit, m/s: commands faster than this are scaled
    /// down to it (none when `None`).
    pub vmax_m_s: Option<f64>,
}

impl Default for KinematicPlant {
    fn default() -> Self {
        Self {
            dt_s: 0.02,
            t_max_s: 90.0,
            vmax_m_s: None,
        }
    }
}

/// How one trajectory ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Within tolerance at `t_max` (or certified so, at `time_s`).
    Converged {
        /// When the trajectory was known to converge, s.
        time_s: f64,
    },
    /// The point went behind a true camera (depth ≤ 0) at `time_s`.
    LeftView {
        /// When, s.
        time_s: f64,
    },
    /// The law gave no finite command (parallel believed rays).
    Halted {
        /// When, s.
        time_s: f64,
    },
    /// Farther from the target than the divergence radius at `time_s`.
    Diverged {
        /// When, s.
        time_s: f64,
    },
    /// Still visible at `t_max` but farther than the tolerance (or
    /// certified to settle at a spurious equilibrium that far away).
    NotConverged {
        /// Distance to the target at the end, m.
        final_error_m: f64,
    },
}

impl Outcome {
    /// Whether this counts as convergence in Section V's sense.
    pub fn converged(&self) -> bool {
        matches!(self, Outcome::Converged { .. })
    }
}

/// When a trajectory may stop before `t_max` because its outcome is
/// already decided (module docs). [`EarlyExit::none`] integrates every
/// trajectory to the end.
#[derive(Clone, Copy, Debug)]
pub struct EarlyExit {
    /// Converged once inside this region about the target and, at its
    /// certified contraction per step, within the tolerance by `t_max`.
    pub target: Option<LyapunovRegion>,
    /// Failed once inside the linearised region of a stable equilibrium
    /// found farther than the tolerance from the target (searched with
    /// Newton's method once a second while the point moves slowly).
    pub spurious_equilibria: bool,
    /// Failed (diverged) once farther than this from the target, m.
    pub divergence_radius_m: Option<f64>,
}

impl EarlyExit {
    /// No early exit: every trajectory runs to `t_max`.
    pub fn none() -> Self {
        Self {
            target: None,
            spurious_equilibria: false,
            divergence_radius_m: None,
        }
    }

    /// All early exits, for `controller` on `task`: the target region (when
    /// the RK4 map is a contraction there: linearised within half the
    /// tolerance, then grown along the true map up to half the start
    /// radius), spurious
    /// equilibria, and divergence beyond 100 m (forty times the working
    /// distance).
    pub fn certified(
        task: &StereoTask,
        controller: &KimController,
        plant: &KinematicPlant,
    ) -> Self {
        let closed_loop = controller.closed_loop_jacobian(&task.rig.jacobian(&task.target));
        let field = closed_loop_field(task, controller, plant);
        let step = |r: &Point3<f64>| rk4_step(&field, r, plant.dt_s).ok();
        let target = LyapunovRegion::linearised(
            task.target,
            &rk4_step_matrix(&closed_loop, plant.dt_s),
            task.tolerance_m / 2.0,
        )
        .map(|region| region.grown(&step, task.start_radius_m / 2.0));
        Self {
            target,
            spurious_equilibria: true,
            divergence_radius_m: Some(100.0),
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
) -> Result<Point3<f64>, Outcome> {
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
    task: &'a StereoTask,
    controller: &'a KimController,
    plant: &'a KinematicPlant,
) -> impl Fn(&Point3<f64>) -> Result<Vector3<f64>, Outcome> + 'a {
    move |position| {
        let image = task
            .rig
            .observe(position)
            .ok_or(Outcome::LeftView { time_s: 0.0 })?;
        let velocity = controller
            .command(&image)
            .map_err(|_| Outcome::Halted { time_s: 0.0 })?;
        Ok(match plant.vmax_m_s {
            Some(vmax) if velocity.norm() > vmax => velocity * (vmax / velocity.norm()),
            _ => velocity,
        })
    }
}

/// How often (in steps) and below which speed (m/s) the search for a
/// spurious equilibrium runs.
const EQUILIBRIUM_SEARCH_EVERY: usize = 50;
const EQUILIBRIUM_SEARCH_BELOW_SPEED: f64 = 0.02;

/// Integrates one trajectory of the closed loop ṙ = sat(u(g(r))) from
/// `start` with RK4, judging visibility with the TRUE rig.
pub fn simulate(
    task: &StereoTask,
    controller: &KimController,
    plant: &KinematicPlant,
    exit: &EarlyExit,
    start: Point3<f64>,
) -> Outcome {
    let rhs = closed_loop_field(task, controller, plant);
    let steps = (plant.t_max_s / plant.dt_s).round() as usize;
    let dt = plant.dt_s;
    let mut position = start;
    let mut spurious: Option<LyapunovRegion> = None;
    for step in 0..steps {
        let time_s = step as f64 * dt;
        if exit.target.is_some_and(|region| {
            region.certifies_within(&position, steps - step, task.tolerance_m)
        }) {
            return Outcome::Converged { time_s };
        }
        if let Some(region) = spurious.filter(|region| region.contains(&position)) {
            return Outcome::NotConverged {
                final_error_m: (region.fixed_point() - task.target).norm(),
            };
        }
        if exit
            .divergence_radius_m
            .is_some_and(|radius| (position - task.target).norm() > radius)
        {
            return Outcome::Diverged { time_s };
        }
        match rk4_step(&rhs, &position, dt) {
            Ok(next) => {
                if exit.spurious_equilibria
                    && spurious.is_none()
                    && step % EQUILIBRIUM_SEARCH_EVERY == 0
                    && (next - position).norm() < EQUILIBRIUM_SEARCH_BELOW_SPEED * dt
                    && (position - task.target).norm() > task.tolerance_m
                {
                    spurious = find_spurious_equilibrium(task, &rhs, position, dt);
                }
                position = next;
            }
            Err(Outcome::LeftView { .. }) => return Outcome::LeftView { time_s },
            Err(_) => return Outcome::Halted { time_s },
        }
    }
    if !task.rig.sees(&position) {
        return Outcome::LeftView {
            time_s: plant.t_max_s,
        };
    }
    let final_error_m = (position - task.target).norm();
    if final_error_m <= task.tolerance_m {
        Outcome::Converged {
            time_s: plant.t_max_s,
        }
    } else {
        Outcome::NotConverged { final_error_m }
    }
}

/// The closed-loop vector field r ↦ ṙ, or the outcome that ends the
/// trajectory where it is not defined.
type ClosedLoopField<'a> = dyn Fn(&Point3<f64>) -> Result<Vector3<f64>, Outcome> + 'a;

/// Newton's method on the closed-loop field f(r) = 0 from `guess`, with a
/// central-difference Jacobian; the region of the equilibrium found when it
/// is a stable fixed point of the RK4 map and farther than the tolerance
/// (plus the region's radius) from the target.
fn find_spurious_equilibrium(
    task: &StereoTask,
    field: &ClosedLoopField,
    guess: Point3<f64>,
    dt: f64,
) -> Option<LyapunovRegion> {
    const STEP_M: f64 = 1e-6;
    let jacobian = |r: &Point3<f64>| -> Option<Matrix3<f64>> {
        let mut j = Matrix3::zeros();
        for axis in 0..3 {
            let offset = Vector3::ith(axis, STEP_M);
            let forward = field(&(r + offset)).ok()?;
            let backward = field(&(r - offset)).ok()?;
            j.set_column(axis, &((forward - backward) / (2.0 * STEP_M)));
        }
        Some(j)
    };
    let mut r = guess;
    for _ in 0..12 {
        let f = field(&r).ok()?;
        if f.norm() < 1e-12 {
            let radius = task.tolerance_m / 10.0;
            if (r - task.target).norm() <= task.tolerance_m + radius {
                return None;
            }
            return LyapunovRegion::linearised(r, &rk4_step_matrix(&jacobian(&r)?, dt), radius);
        }
        r -= jacobian(&r)?.try_inverse()? * f;
    }
    None
}

/// The counts of one case (one law, one believed rig) over the start points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Trajectories that converged.
    pub converged: usize,
    /// Trajectories that left the view of a true camera.
    pub left_view: usize,
    /// Trajectories on which the law halted (no finite command).
    pub halted: usize,
    /// Trajectories that ran away beyond the divergence radius.
    pub diverged: usize,
    /// Trajectories run.
    pub total: usize,
}

impl std::ops::AddAssign for Counts {
    fn add_assign(&mut self, other: Counts) {
        self.converged += other.converged;
        self.left_view += other.left_view;
        self.halted += other.halted;
        self.diverged += other.diverged;
        self.total += other.total;
    }
}

impl Counts {
    fn add(&mut self, outcome: &Outcome) {
        self.total += 1;
        match outcome {
            Outcome::Converged { .. } => self.converged += 1,
            Outcome::LeftView { .. } => self.left_view += 1,
            Outcome::Halted { .. } => self.halted += 1,
            Outcome::Diverged { .. } => self.diverged += 1,
            Outcome::NotConverged { .. } => {}
        }
    }

    /// Converged share, percent.
    pub fn percent(&self) -> f64 {
        100.0 * self.converged as f64 / self.total.max(1) as f64
    }
}

/// The outcome of one law with one believed rig over all start points, and
/// how stable the loop is at the target.
#[derive(Clone, Copy, Debug)]
pub struct CaseResult {
    /// The counts.
    pub counts: Counts,
    /// The stability of the true closed loop at the target.
    pub stability: LocalStability,
}

/// The stability of the true closed loop linearised at the target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LocalStability {
    /// The continuous loop ṙ = u is exponentially stable there.
    pub continuous: bool,
    /// One RK4 step of it, at the plant's dt, is a contraction there: the
    /// loop as integrated is stable.
    pub integrated: bool,
}

/// The gain of `law` normalised on the rig without calibration error
/// ([`normalised_gain`]), so every case of a sweep runs a law with the same
/// gain and the laws have the same local dynamics in the ideal case (Section
/// V: "the overall gains of both algorithms are comparable").
pub fn nominal_gain(task: &StereoTask, law: KimLaw) -> Result<f64, KimSetupError> {
    normalised_gain(
        law,
        &Believed::assume_exact(task.rig),
        &task.rig.project(&task.target),
    )
}

/// Start points per parallel task.
const START_CHUNK: usize = 50;

/// Runs `law` with the `believed` rig from every start, at its nominal gain:
/// the controller's target image is the TRUE image of the target.
pub fn run_case(
    task: &StereoTask,
    law: KimLaw,
    believed: Believed<StereoRig>,
    plant: &KinematicPlant,
    starts: &[Point3<f64>],
    early_exit: bool,
) -> Result<CaseResult, KimSetupError> {
    let controller = KimController::normalised(
        law,
        &StereoBelief {
            rig: believed,
            nominal: Believed::assume_exact(task.rig),
        },
        task.rig.project(&task.target),
        1.0,
    )?;
    let certified = EarlyExit::certified(task, &controller, plant);
    let closed_loop = controller.closed_loop_jacobian(&task.rig.jacobian(&task.target));
    let exit = if early_exit {
        certified
    } else {
        EarlyExit::none()
    };
    // Chunks of start points are tasks of their own: cases differ in cost
    // by two orders of magnitude, and whole cases alone balance badly.
    let counts = starts
        .par_chunks(START_CHUNK)
        .map(|chunk| {
            let mut counts = Counts::default();
            for start in chunk {
                counts.add(&simulate(task, &controller, plant, &exit, *start));
            }
            counts
        })
        .reduce(Counts::default, |mut total, part| {
            total += part;
            total
        });
    Ok(CaseResult {
        counts,
        stability: LocalStability {
            continuous: crate::geometry::slowest_decay_rate(&closed_loop) > 0.0,
            integrated: certified.target.is_some(),
        },
    })
}

/// The rotational sweep of Section V.
#[derive(Clone, Debug)]
pub struct RotationSweep {
    /// Laws to compare.
    pub laws: Vec<KimLaw>,
    /// Miscalibration types.
    pub types: Vec<MiscalibrationType>,
    /// Rotation angles, degrees.
    pub angles_deg: Vec<f64>,
    /// Start points per case.
    pub points: usize,
    /// Seed of the start points (the same points for every case).
    pub seed: u64,
    /// The plant.
    pub plant: KinematicPlant,
    /// Count certified trajectories as converged early (module docs).
    pub early_exit: bool,
}

/// One row of `results.csv`.
#[derive(Clone, Debug)]
pub struct RotationRow {
    /// The law.
    pub law: KimLaw,
    /// The type, e.g. `+x/-y`.
    pub miscalibration: MiscalibrationType,
    /// The angle, degrees.
    pub angle_deg: f64,
    /// The result.
    pub counts: Counts,
    /// The stability of the loop at the target.
    pub stability: LocalStability,
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A believed camera could not be built.
    #[error("calibration error gives an invalid camera: {0}")]
    Camera(#[from] CameraError),
    /// A controller could not be built.
    #[error("law {law} cannot be set up for {case}: {source}")]
    Setup {
        /// The law.
        law: KimLaw,
        /// The case, in words.
        case: String,
        /// Why.
        source: KimSetupError,
    },
}

impl RotationSweep {
    /// The number of cases (law × type × angle); `on_case_done` is called
    /// once per case.
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.types.len() * self.angles_deg.len()
    }

    /// Runs every case in parallel over all cores; cases not started when
    /// `cancel` is set are left out (see [`Completed`]).
    pub fn run(
        &self,
        task: &StereoTask,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<RotationRow>, SweepError> {
        let starts = task.sample_starts(self.points, self.seed);
        let cases: Vec<(KimLaw, MiscalibrationType, f64)> = self
            .laws
            .iter()
            .flat_map(|&law| {
                self.types.iter().flat_map(move |&miscalibration| {
                    self.angles_deg
                        .iter()
                        .map(move |&angle_deg| (law, miscalibration, angle_deg))
                })
            })
            .collect();
        let rows: Vec<Option<RotationRow>> = cases
            .par_iter()
            .map(|&(law, miscalibration, angle_deg)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let errors = miscalibration.miscalibrations(angle_deg.to_radians());
                let believed = believed_rig(&task.rig, &errors)?;
                let result = run_case(task, law, believed, &self.plant, &starts, self.early_exit)
                    .map_err(|source| SweepError::Setup {
                    law,
                    case: format!("type {miscalibration} at {angle_deg}°"),
                    source,
                })?;
                on_case_done();
                Ok(Some(RotationRow {
                    law,
                    miscalibration,
                    angle_deg,
                    counts: result.counts,
                    stability: result.stability,
                }))
            })
            .collect::<Result<_, SweepError>>()?;
        Ok(Completed::from_options(rows))
    }
}

/// The sweep over errors of the believed camera CENTRES: at each offset
/// magnitude, `directions` random pairs of directions (one per camera).
#[derive(Clone, Debug)]
pub struct OffsetSweep {
    /// Laws to compare.
    pub laws: Vec<KimLaw>,
    /// Offset magnitudes, centimetres.
    pub offsets_cm: Vec<f64>,
    /// Random direction pairs per magnitude.
    pub directions: usize,
    /// Start points per case.
    pub points: usize,
    /// Seed of the start points and of the directions.
    pub seed: u64,
    /// The plant.
    pub plant: KinematicPlant,
    /// Count certified trajectories as converged early.
    pub early_exit: bool,
}

/// One row of `offset_results.csv`: a law at one offset magnitude, summed
/// over the direction pairs.
#[derive(Clone, Debug)]
pub struct OffsetRow {
    /// The law.
    pub law: KimLaw,
    /// The offset of each believed centre, cm.
    pub offset_cm: f64,
    /// The result, over all direction pairs.
    pub counts: Counts,
}

impl OffsetSweep {
    /// The number of cases (law × offset × direction pair).
    pub fn case_count(&self) -> usize {
        self.laws.len() * self.offsets_cm.len() * self.directions
    }

    /// The unit direction pairs, from the seed.
    fn direction_pairs(&self) -> Vec<[Vector3<f64>; 2]> {
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed ^ 0x0ff5e7);
        let mut unit = || loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let norm = v.norm();
            if norm > 1e-3 && norm <= 1.0 {
                return v / norm;
            }
        };
        (0..self.directions).map(|_| [unit(), unit()]).collect()
    }

    /// Runs every case in parallel over all cores; cases not started when
    /// `cancel` is set are left out.
    pub fn run(
        &self,
        task: &StereoTask,
        on_case_done: &(dyn Fn() + Sync),
        cancel: &CancelFlag,
    ) -> Result<Completed<OffsetRow>, SweepError> {
        let starts = task.sample_starts(self.points, self.seed);
        let pairs = self.direction_pairs();
        let cases: Vec<(KimLaw, f64, [Vector3<f64>; 2])> = self
            .laws
            .iter()
            .flat_map(|&law| {
                let pairs = &pairs;
                self.offsets_cm.iter().flat_map(move |&offset_cm| {
                    pairs.iter().map(move |pair| (law, offset_cm, *pair))
                })
            })
            .collect();
        let per_case: Vec<Option<(KimLaw, f64, Counts)>> = cases
            .par_iter()
            .map(|&(law, offset_cm, directions)| {
                if cancel.is_cancelled() {
                    return Ok(None);
                }
                let errors = directions.map(|direction| Miscalibration::Translation {
                    offset_in_world_m: (direction * offset_cm / 100.0).into(),
                });
                let believed = believed_rig(&task.rig, &errors)?;
                let result = run_case(task, law, believed, &self.plant, &starts, self.early_exit)
                    .map_err(|source| SweepError::Setup {
                    law,
                    case: format!("centre offsets of {offset_cm} cm"),
                    source,
                })?;
                on_case_done();
                Ok(Some((law, offset_cm, result.counts)))
            })
            .collect::<Result<_, SweepError>>()?;
        let done = Completed::from_options(per_case);
        let mut rows: Vec<OffsetRow> = Vec::new();
        for (law, offset_cm, counts) in done.rows {
            match rows
                .iter_mut()
                .find(|row| row.law == law && row.offset_cm == offset_cm)
            {
                Some(row) => row.counts += counts,
                None => rows.push(OffsetRow {
                    law,
                    offset_cm,
                    counts,
                }),
            }
        }
        Ok(Completed {
            rows,
            skipped: done.skipped,
        })
    }
}
