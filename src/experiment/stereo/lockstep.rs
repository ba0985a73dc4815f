//! The closed-loop field of [`closed_loop_field`] for [`LANES`] points at
//! once, and one RK4 step of it: the sweep's inner loop, with the
//! trajectories of a case integrated in lockstep.
//!
//! The points are a structure of arrays ([`Lanes`]: one `[f64; LANES]` per
//! coordinate), so every arithmetic operation is one loop over the lanes
//! that the compiler turns into SIMD instructions on stable Rust. Each lane
//! performs exactly the operations of the scalar field, in the same order
//! (nalgebra's: a 3-term dot product is `(a + b) + c`, a 4-term one
//! `(a + c) + (b + d)`, a matrix-vector product sums its columns left to
//! right), and Rust never fuses a multiply and an add: a lane's result is
//! bit-identical to [`closed_loop_field`] at that point (tested), so the
//! sweep's counts do not change. What the lockstep form saves is the
//! per-call work of the scalar path: the law is matched once per eight
//! evaluations rather than once per evaluation, the products of camera constants (`fx · x`,
//! `fx · x + skew · y`, ...) are formed once per case, nothing is returned
//! through `Result`s or a `dyn Fn`, and the divisions of eight points
//! overlap.
//!
//! Branches become per-lane statuses: a lane whose point is behind a true
//! camera, or whose command fails, keeps the first such status of the step
//! and its later stages compute values that are thrown away.
//!
//! [`closed_loop_field`]: super::plant::closed_loop_field

use std::ops::{Add, Div, Mul, Sub};

use nalgebra::{Point3, Vector3};

use super::plant::PointPlant;
use super::task::StereoSetup;
use crate::camera::PinholeCamera;
use crate::servo::kim::{KimController, KimLaw};

/// Points integrated in lockstep: eight f64 lanes are four SSE2 or two
/// AVX registers per operation. Measured on the full default sweep, eight
/// lanes were about 10% faster than four, and sixteen 40% slower than
/// eight (the kernel's values no longer fit the registers).
pub(super) const LANES: usize = 8;

/// One scalar per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Lanes(pub(super) [f64; LANES]);

impl Lanes {
    #[inline(always)]
    fn splat(value: f64) -> Self {
        Self([value; LANES])
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for x in &mut out {
            *x = f(*x);
        }
        Self(out)
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt, $op_assign:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $method(self, rhs: Lanes) -> Lanes {
                let mut out = self.0;
                for (o, r) in out.iter_mut().zip(rhs.0) {
                    *o $op_assign r;
                }
                Lanes(out)
            }
        }
        impl $trait<f64> for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Lanes {
                self.map(|x| x $op rhs)
            }
        }
    };
}
lane_op!(Add, add, +, +=);
lane_op!(Sub, sub, -, -=);
lane_op!(Mul, mul, *, *=);
lane_op!(Div, div, /, /=);

/// A point (or vector) per lane, world frame.
pub(super) type LanePoint = [Lanes; 3];

/// `[f(0), f(1), f(2)]`, written out: `array::map` and `array::from_fn`
/// are not inlined here, and a call per coordinate costs more than the
/// arithmetic.
#[inline(always)]
fn each3<T>(f: impl Fn(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}

/// `[f(0), ..., f(LANES - 1)]`, written out (see [`each3`]).
#[inline(always)]
fn each_lane<T>(f: impl Fn(usize) -> T) -> [T; LANES] {
    const { assert!(LANES == 8, "each_lane writes out eight lanes") };
    [f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)]
}

/// `x · y` for a constant vector `x`, in nalgebra's order.
#[inline(always)]
fn dot3(x: &[f64; 3], y: &LanePoint) -> Lanes {
    y[0] * x[0] + y[1] * x[1] + y[2] * x[2]
}

/// `x · y` of two 4-vectors, in nalgebra's order: (x₀y₀ + x₂y₂) + (x₁y₁ + x₃y₃).
#[inline(always)]
fn dot4(x: &[Lanes; 4], y: &[Lanes; 4]) -> Lanes {
    (x[0] * y[0] + x[2] * y[2]) + (x[1] * y[1] + x[3] * y[3])
}

/// A camera's constants, and the products of them that the scalar path
/// forms at every evaluation.
#[derive(Clone, Copy, Debug)]
struct CameraConstants {
    centre: [f64; 3],
    /// The camera's x, y, z axes in the world frame.
    axes: [[f64; 3]; 3],
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    skew: f64,
    /// fx · x and skew · y (rows of A, eq. 3).
    fx_x: [f64; 3],
    skew_y: [f64; 3],
    /// fx · x + skew · y (row u of Dg, eq. 2).
    fx_x_skew_y: [f64; 3],
    /// fy · y (row v of A and of Dg).
    fy_y: [f64; 3],
}

impl CameraConstants {
    fn new(camera: &PinholeCamera) -> Self {
        let m = camera.axes_in_world();
        let axes = [0, 1, 2].map(|k| [m[(0, k)], m[(1, k)], m[(2, k)]]);
        let k = camera.intrinsics();
        let [x, y, _] = axes;
        let fx_x = x.map(|c| k.fx * c);
        let skew_y = y.map(|c| k.skew * c);
        Self {
            centre: camera.centre().coords.into(),
            axes,
            fx: k.fx,
            fy: k.fy,
            cx: k.cx,
            cy: k.cy,
            skew: k.skew,
            fx_x,
            skew_y,
            fx_x_skew_y: each3(|j| fx_x[j] + skew_y[j]),
            fy_y: y.map(|c| k.fy * c),
        }
    }

    /// [`PinholeCamera::point_in_camera`].
    #[inline(always)]
    fn point_in_camera(&self, point: &LanePoint) -> LanePoint {
        let d = each3(|j| point[j] - self.centre[j]);
        each3(|k| dot3(&self.axes[k], &d))
    }

    /// [`PinholeCamera::pixel_of_camera_point`].
    #[inline(always)]
    fn pixel_of_camera_point(&self, p: &LanePoint) -> [Lanes; 2] {
        let (x, y) = (p[0] / p[2], p[1] / p[2]);
        [x * self.fx + y * self.skew + self.cx, y * self.fy + self.cy]
    }

    /// [`PinholeCamera::ray_constraint_normals`]: the two rows of A (eq. 3).
    #[inline(always)]
    fn ray_constraint_normals(&self, u: Lanes, v: Lanes) -> [LanePoint; 2] {
        let (u, v) = (u - self.cx, v - self.cy);
        let z = self.axes[2];
        [
            each3(|j| u * z[j] - self.fx_x[j] - self.skew_y[j]),
            each3(|j| v * z[j] - self.fy_y[j]),
        ]
    }

    /// [`PinholeCamera::projection_jacobian_rows`]: the two rows of Dg (eq. 2).
    #[inline(always)]
    fn projection_jacobian_rows(&self, point: &LanePoint) -> [LanePoint; 2] {
        let p = self.point_in_camera(point);
        let inv_z = Lanes::splat(1.0) / p[2];
        let u_centred = (p[0] * self.fx + p[1] * self.skew) * inv_z;
        let v_centred = p[1] * self.fy * inv_z;
        let z = self.axes[2];
        [
            each3(|j| (Lanes::splat(self.fx_x_skew_y[j]) - u_centred * z[j]) * inv_z),
            each3(|j| (Lanes::splat(self.fy_y[j]) - v_centred * z[j]) * inv_z),
        ]
    }
}

/// The rows of a 4×3 matrix per lane (one row per image coordinate).
type LaneMatrix4x3 = [LanePoint; 4];

/// [`crate::geometry::solve_normal_equations`] per lane: x = (MᵀM)⁻¹Mᵀy
/// by the adjugate, and whether MᵀM was regular enough.
#[inline(always)]
fn solve_normal_equations(m: &LaneMatrix4x3, y: &[Lanes; 4]) -> (LanePoint, [bool; LANES]) {
    let column = |i: usize| [m[0][i], m[1][i], m[2][i], m[3][i]];
    let columns = each3(column);
    let n = |i: usize, j: usize| dot4(&columns[i], &columns[j]);
    let (a, b, c, d, e, f) = (n(0, 0), n(0, 1), n(0, 2), n(1, 1), n(1, 2), n(2, 2));
    let rhs = each3(|i| dot4(&columns[i], y));
    let cofactor = [
        [d * f - e * e, c * e - b * f, b * e - c * d],
        [c * e - b * f, a * f - c * c, b * c - a * e],
        [b * e - c * d, b * c - a * e, a * d - b * b],
    ];
    let determinant = a * cofactor[0][0] + b * cofactor[0][1] + c * cofactor[0][2];
    let bound = a * 1e-12 * d * f;
    // det · 0 is 0 exactly when det is finite: a test the compiler
    // vectorises, unlike `is_finite` lane by lane.
    let mut regular = [false; LANES];
    for (lane, ok) in regular.iter_mut().enumerate() {
        let det = determinant.0[lane];
        *ok = (det > bound.0[lane]) & (det * 0.0 == 0.0);
    }
    let solution = each3(|i| {
        let row = &cofactor[i];
        (row[0] * rhs[0] + row[1] * rhs[1] + row[2] * rhs[2]) / determinant
    });
    (solution, regular)
}

/// [`LaneStatus`] codes inside the kernel.
const CODE_DEFINED: u8 = 0;
const CODE_LEFT_VIEW: u8 = 1;
const CODE_HALTED: u8 = 2;

/// How a lane's field evaluation ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LaneStatus {
    /// The field is defined there.
    Defined,
    /// The point is behind a true camera.
    LeftView,
    /// The law gave no finite command.
    Halted,
}

impl LaneStatus {
    #[inline(always)]
    fn from_code(code: u8) -> Self {
        match code {
            CODE_DEFINED => LaneStatus::Defined,
            CODE_LEFT_VIEW => LaneStatus::LeftView,
            _ => LaneStatus::Halted,
        }
    }
}

/// The closed-loop field ṙ = sat(u(g(r))) of one controller on one task,
/// evaluated for [`LANES`] points at once.
#[derive(Clone, Debug)]
pub(super) struct LockstepField {
    truth: [CameraConstants; 2],
    believed: [CameraConstants; 2],
    law: KimLaw,
    gain: f64,
    target_image: [f64; 4],
    /// Rows of M(θ_d) with the gain, for the local laws.
    gain_matrix: [[f64; 4]; 3],
    vmax_m_s: Option<f64>,
    /// Whether the CPU has AVX ([`LockstepField::rk4_step`]).
    #[cfg(target_arch = "x86_64")]
    avx: bool,
}

impl LockstepField {
    pub(super) fn new(task: &StereoSetup, controller: &KimController, plant: &PointPlant) -> Self {
        let rig = controller.believed_rig();
        let m = controller.gain_matrix_at_target();
        let t = controller.target_image();
        Self {
            truth: task.rig.cameras.each_ref().map(CameraConstants::new),
            believed: rig.cameras.each_ref().map(CameraConstants::new),
            law: controller.law(),
            gain: controller.gain(),
            target_image: [t[0], t[1], t[2], t[3]],
            gain_matrix: each3(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)], m[(i, 3)]]),
            vmax_m_s: plant.vmax_m_s,
            #[cfg(target_arch = "x86_64")]
            avx: std::arch::is_x86_feature_detected!("avx"),
        }
    }

    /// The field at `points`, with each lane's status.
    #[cfg(test)]
    fn eval(&self, points: &LanePoint) -> (LanePoint, [LaneStatus; LANES]) {
        let (velocity, codes) = self.eval_codes(points);
        (velocity, codes.map(LaneStatus::from_code))
    }

    /// The field at `points`, with each lane's status code.
    #[inline(always)]
    fn eval_codes(&self, points: &LanePoint) -> (LanePoint, [u8; LANES]) {
        // Observe with the TRUE rig (StereoRig::observe).
        let p1 = self.truth[0].point_in_camera(points);
        let p2 = self.truth[1].point_in_camera(points);
        let [u1, v1] = self.truth[0].pixel_of_camera_point(&p1);
        let [u2, v2] = self.truth[1].pixel_of_camera_point(&p2);
        let error = [
            Lanes::splat(self.target_image[0]) - u1,
            Lanes::splat(self.target_image[1]) - v1,
            Lanes::splat(self.target_image[2]) - u2,
            Lanes::splat(self.target_image[3]) - v2,
        ];
        let mut regular = [true; LANES];
        let velocity = match self.law {
            KimLaw::GlobalNewton | KimLaw::GlobalGradient => {
                // Triangulate with the BELIEVED rig (StereoRig::triangulate).
                let [a0, a1] = self.believed[0].ray_constraint_normals(u1, v1);
                let [a2, a3] = self.believed[1].ray_constraint_normals(u2, v2);
                let (c1, c2) = (&self.believed[0].centre, &self.believed[1].centre);
                let b = [dot3(c1, &a0), dot3(c1, &a1), dot3(c2, &a2), dot3(c2, &a3)];
                let (position, triangulated) = solve_normal_equations(&[a0, a1, a2, a3], &b);
                // Dĝ at the believed position (StereoRig::jacobian).
                let [j0, j1] = self.believed[0].projection_jacobian_rows(&position);
                let [j2, j3] = self.believed[1].projection_jacobian_rows(&position);
                let dg = [j0, j1, j2, j3];
                if self.law == KimLaw::GlobalNewton {
                    let (v, solved) = solve_normal_equations(&dg, &error);
                    for lane in 0..LANES {
                        regular[lane] = triangulated[lane] && solved[lane];
                    }
                    each3(|i| v[i] * self.gain)
                } else {
                    regular = triangulated;
                    each3(|i| dot4(&[dg[0][i], dg[1][i], dg[2][i], dg[3][i]], &error) * self.gain)
                }
            }
            KimLaw::LocalNewton | KimLaw::LocalGradient => each3(|i| {
                let row = &self.gain_matrix[i];
                error[0] * row[0] + error[1] * row[1] + error[2] * row[2] + error[3] * row[3]
            }),
        };
        // Status codes (`CODE_*`), branch-free so that they vectorise.
        let mut status = [CODE_DEFINED; LANES];
        for lane in 0..LANES {
            let visible = (p1[2].0[lane] > 0.0) & (p2[2].0[lane] > 0.0);
            let finite =
                velocity[0].0[lane] * 0.0 + velocity[1].0[lane] * 0.0 + velocity[2].0[lane] * 0.0
                    == 0.0;
            let halted = !(regular[lane] & finite);
            status[lane] =
                u8::from(!visible) * CODE_LEFT_VIEW + u8::from(visible & halted) * CODE_HALTED;
        }
        let velocity = match self.vmax_m_s {
            None => velocity,
            Some(vmax) => {
                let norm = (velocity[0] * velocity[0]
                    + velocity[1] * velocity[1]
                    + velocity[2] * velocity[2])
                    .map(f64::sqrt);
                let scale = Lanes(each_lane(|lane| {
                    if norm.0[lane] > vmax {
                        vmax / norm.0[lane]
                    } else {
                        1.0
                    }
                }));
                // Unscaled lanes multiply by one, which is exact.
                each3(|i| velocity[i] * scale)
            }
        };
        (velocity, status)
    }

    /// One classical RK4 step (as [`super::plant::rk4_step`]) of every lane,
    /// and each lane's status: the first stage at which its field was not
    /// defined, if any. On a CPU with AVX the same code runs compiled for
    /// it (one 256-bit operation per four lanes instead of two 128-bit
    /// ones; no fused multiply-adds, so the same bits).
    #[inline]
    pub(super) fn rk4_step(
        &self,
        position: &LanePoint,
        dt: f64,
    ) -> (LanePoint, [LaneStatus; LANES]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `new` checked that the CPU has AVX.
            return unsafe { self.rk4_step_avx(position, dt) };
        }
        self.rk4_step_portable(position, dt)
    }

    /// The field at each of `points` into `values`, `None` where it is not
    /// defined (as [`super::plant::closed_loop_field`]`(..).ok()`).
    pub(super) fn eval_points(&self, points: &[Point3<f64>], values: &mut [Option<Vector3<f64>>]) {
        for (group, out) in points.chunks(LANES).zip(values.chunks_mut(LANES)) {
            // Lanes past the last point repeat the group's first.
            let lanes = each_lane(|lane| *group.get(lane).unwrap_or(&group[0]));
            let (velocity, codes) = self.eval_points_avx_or_not(&to_lanes(&lanes));
            for (index, value) in out.iter_mut().enumerate() {
                *value = (codes[index] == CODE_DEFINED).then(|| lane(&velocity, index).coords);
            }
        }
    }

    #[inline]
    fn eval_points_avx_or_not(&self, points: &LanePoint) -> (LanePoint, [u8; LANES]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `new` checked that the CPU has AVX.
            return unsafe { self.eval_codes_avx(points) };
        }
        self.eval_codes(points)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn eval_codes_avx(&self, points: &LanePoint) -> (LanePoint, [u8; LANES]) {
        self.eval_codes(points)
    }

    /// One RK4 step from each of `points`, `None` where a stage leaves
    /// the field's domain (as [`super::plant::rk4_step`]`(..).ok()`).
    pub(super) fn rk4_steps(&self, points: &[Point3<f64>], dt: f64) -> Vec<Option<Point3<f64>>> {
        let mut next = Vec::with_capacity(points.len());
        for group in points.chunks(LANES) {
            // Lanes past the last point repeat the group's first.
            let lanes = each_lane(|lane| *group.get(lane).unwrap_or(&group[0]));
            let (stepped, status) = self.rk4_step(&to_lanes(&lanes), dt);
            next.extend((0..group.len()).map(|index| {
                (status[index] == LaneStatus::Defined).then(|| lane(&stepped, index))
            }));
        }
        next
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    fn rk4_step_avx(&self, position: &LanePoint, dt: f64) -> (LanePoint, [LaneStatus; LANES]) {
        self.rk4_step_portable(position, dt)
    }

    #[inline(always)]
    fn rk4_step_portable(&self, position: &LanePoint, dt: f64) -> (LanePoint, [LaneStatus; LANES]) {
        // No closures here: a closure is a function of its own, compiled
        // without AVX and not inlined into `rk4_step_avx`.
        let (k1, s1) = self.eval_codes(position);
        let (k2, s2) = self.eval_codes(&along(position, &k1, dt / 2.0));
        let (k3, s3) = self.eval_codes(&along(position, &k2, dt / 2.0));
        let (k4, s4) = self.eval_codes(&along(position, &k3, dt));
        let mut next = *position;
        for j in 0..3 {
            next[j] = position[j] + (k1[j] + k2[j] * 2.0 + k3[j] * 2.0 + k4[j]) * (dt / 6.0);
        }
        // The first stage's code that is not CODE_DEFINED (zero).
        let mut code = s1;
        for later in [s2, s3, s4] {
            for lane in 0..LANES {
                code[lane] += u8::from(code[lane] == CODE_DEFINED) * later[lane];
            }
        }
        let status = each_lane(|lane| LaneStatus::from_code(code[lane]));
        (next, status)
    }
}

/// `position + k h`, the point of an RK4 stage.
#[inline(always)]
fn along(position: &LanePoint, k: &LanePoint, h: f64) -> LanePoint {
    let mut point = *position;
    for j in 0..3 {
        point[j] = position[j] + k[j] * h;
    }
    point
}

/// Points as lanes.
pub(super) fn to_lanes(points: &[Point3<f64>; LANES]) -> LanePoint {
    each3(|j| Lanes(each_lane(|lane| points[lane][j])))
}

/// Lane `lane` of `point`.
pub(super) fn lane(point: &LanePoint, lane: usize) -> Point3<f64> {
    Point3::new(point[0].0[lane], point[1].0[lane], point[2].0[lane])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::calibration::{Miscalibration, MiscalibrationType, believed_rig};
    use crate::experiment::stereo::StereoOutcome;
    use crate::experiment::stereo::{closed_loop_field, rk4_step};

    /// Every law on believed rigs rotated (up to 60°) and shifted, with and
    /// without a speed limit, at points in the start ball, beyond it and
    /// behind the cameras: each lane is bit-identical to the scalar field
    /// and RK4 step, and fails where they fail, with the same outcome.
    #[test]
    fn lanes_are_bit_identical_to_the_scalar_field() {
        let task = StereoSetup::kim_section_v(800.0).unwrap();
        let mut points = task.sample_starts(64, 7);
        points.extend(
            task.sample_starts(32, 8)
                .iter()
                .map(|p| task.target + (p - task.target) * 3.0),
        );
        points.push(Point3::new(0.0, -0.5, 0.0));
        points.push(Point3::new(0.3, 0.0, 0.1));
        let mut beliefs: Vec<[Miscalibration; 2]> = MiscalibrationType::representatives()
            .into_iter()
            .flat_map(|t| [2.0, 20.0, 60.0].map(|deg: f64| t.miscalibrations(deg.to_radians())))
            .collect();
        beliefs.push(
            [
                Vector3::new(0.05, -0.02, 0.01),
                Vector3::new(-0.03, 0.04, 0.02),
            ]
            .map(|offset| Miscalibration::Translation {
                offset_in_world_m: offset.into(),
            }),
        );
        let mut compared = [0usize; 3];
        for law in KimLaw::ALL {
            for errors in &beliefs {
                let believed = believed_rig(&task.rig, errors).unwrap();
                let Ok(controller) = task.controller(law, believed) else {
                    continue;
                };
                for vmax_m_s in [None, Some(0.3)] {
                    let plant = PointPlant {
                        vmax_m_s,
                        ..PointPlant::default()
                    };
                    let scalar = closed_loop_field(&task, &controller, &plant);
                    let field = LockstepField::new(&task, &controller, &plant);
                    // The slice forms, with a last group of fewer than
                    // LANES points.
                    let mut values = vec![None; points.len()];
                    field.eval_points(&points, &mut values);
                    let bits = |p: [f64; 3]| p.map(f64::to_bits);
                    let scalar_bits = |v: Option<[f64; 3]>| v.map(bits);
                    for ((point, value), stepped) in points
                        .iter()
                        .zip(&values)
                        .zip(field.rk4_steps(&points, plant.dt_s))
                    {
                        assert_eq!(
                            scalar_bits(scalar(point).ok().map(Into::into)),
                            scalar_bits(value.map(Into::into))
                        );
                        assert_eq!(
                            scalar_bits(
                                rk4_step(&scalar, point, plant.dt_s)
                                    .ok()
                                    .map(|p| p.coords.into())
                            ),
                            scalar_bits(stepped.map(|p| p.coords.into()))
                        );
                    }
                    for group in points.chunks_exact(LANES) {
                        let group: [Point3<f64>; LANES] = group.try_into().unwrap();
                        let (velocity, status) = field.eval(&to_lanes(&group));
                        let (next, step_status) = field.rk4_step(&to_lanes(&group), plant.dt_s);
                        for (index, point) in group.iter().enumerate() {
                            let want = scalar(point);
                            match (want, status[index]) {
                                (Ok(v), LaneStatus::Defined) => assert_eq!(
                                    bits(v.into()),
                                    bits(lane(&velocity, index).coords.into()),
                                    "{law} {errors:?} at {point}"
                                ),
                                (Err(StereoOutcome::LeftView { .. }), LaneStatus::LeftView)
                                | (Err(StereoOutcome::Halted { .. }), LaneStatus::Halted) => {}
                                (want, got) => {
                                    panic!("{law} {errors:?} at {point}: {want:?} vs {got:?}")
                                }
                            }
                            let want = rk4_step(&scalar, point, plant.dt_s);
                            match (want, step_status[index]) {
                                (Ok(p), LaneStatus::Defined) => {
                                    compared[0] += 1;
                                    assert_eq!(
                                        bits(p.coords.into()),
                                        bits(lane(&next, index).coords.into()),
                                        "{law} {errors:?} step from {point}"
                                    )
                                }
                                (Err(StereoOutcome::LeftView { .. }), LaneStatus::LeftView) => {
                                    compared[1] += 1
                                }
                                (Err(StereoOutcome::Halted { .. }), LaneStatus::Halted) => {
                                    compared[2] += 1
                                }
                                (want, got) => panic!(
                                    "{law} {errors:?} step from {point}: {want:?} vs {got:?}"
                                ),
                            }
                        }
                    }
                }
            }
        }
        // The comparison covered steps of every kind.
        assert!(compared.iter().all(|&n| n > 0), "{compared:?}");
    }
}
