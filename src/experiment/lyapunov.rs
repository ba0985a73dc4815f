//! Lyapunov regions that let a simulation stop early once its outcome is
//! decided. They are certified for the discrete map the simulation actually
//! iterates (one RK4 step of the closed loop), not for the continuous flow:
//! a loop that is stable in continuous time can be unstable as integrated
//! when its fast modes outrun the step, and Kim's global laws under large
//! miscalibration do exactly that.
//!
//! V(r) = (r − r*)ᵀP(r − r*) about a fixed point r* of the step map F, with P
//! solving the Stein equation MᵀPM − P = −I for the map's linearisation M.

use nalgebra::{Matrix3, Point3, SMatrix, SVector, Vector3};

/// A sublevel set {V ≤ level} on which one step of the map multiplies V by
/// at most `contraction` < 1: a trajectory that enters it stays in it and
/// tends to r*.
#[derive(Clone, Copy, Debug)]
pub struct LyapunovRegion {
    fixed_point: Point3<f64>,
    lyapunov: Matrix3<f64>,
    smallest_eigenvalue: f64,
    level: f64,
    contraction: f64,
}

/// The step map F over a shell of samples, for [`LyapunovRegion::grown`]:
/// F of each, `None` where F is not defined.
pub type ShellMap<'a> = dyn Fn(&[Point3<f64>]) -> Vec<Option<Point3<f64>>> + 'a;

/// How finely [`LyapunovRegion::grown`] samples the map.
const SHELL_DIRECTIONS: usize = 256;
const SHELL_GROWTH: f64 = 1.2;

/// The matrix of one classical RK4 step of ẋ = J x with step `dt`:
/// I + Z + Z²/2 + Z³/6 + Z⁴/24, Z = J dt.
pub fn rk4_step_matrix(jacobian: &Matrix3<f64>, dt: f64) -> Matrix3<f64> {
    let z = jacobian * dt;
    let identity = Matrix3::identity();
    identity + z * (identity + z * (identity * 0.5 + z * (identity / 6.0 + z / 24.0)))
}

impl LyapunovRegion {
    /// The region of the linearised map M (see [`rk4_step_matrix`]): the
    /// level keeps the ellipsoid within `radius_m` of r*, and one step
    /// multiplies V by at most 1 − 1/λ_max(P) (V(Mx) = V(x) − |x|²). `None`
    /// when M is not a contraction in any norm (spectral radius ≥ 1). Keep
    /// `radius_m` small against the scale on which the map bends.
    pub fn linearised(
        fixed_point: Point3<f64>,
        step_matrix: &Matrix3<f64>,
        radius_m: f64,
    ) -> Option<Self> {
        let spectral_radius = step_matrix
            .complex_eigenvalues()
            .iter()
            .map(|lambda| lambda.norm())
            .fold(0.0, f64::max);
        if spectral_radius.is_nan() || spectral_radius >= 1.0 {
            return None;
        }
        let lyapunov = solve_stein(step_matrix)?;
        let eigenvalues = lyapunov.symmetric_eigenvalues();
        let (smallest, largest) = (eigenvalues.min(), eigenvalues.max());
        (smallest > 0.0).then_some(Self {
            fixed_point,
            lyapunov,
            smallest_eigenvalue: smallest,
            level: smallest * radius_m * radius_m,
            contraction: 1.0 - 1.0 / largest,
        })
    }

    /// The region grown along the TRUE nonlinear step map: shells {V = c}
    /// with c growing by 20 % are sampled in 256 directions each, as long as
    /// the map is defined there and V(F(r)) < V(r) at every sample, up to the
    /// shell that reaches `max_radius_m`. The level kept is half the last
    /// good shell's (a margin for what sampling misses), and the contraction
    /// the largest V(F(r))/V(r) seen (at least the linear one).
    ///
    /// `step` maps a shell's samples at once (F of each, `None` where F is
    /// not defined), so that a caller can evaluate them in lockstep; the
    /// samples are then judged in order, as if one at a time.
    pub fn grown(mut self, step: &ShellMap, max_radius_m: f64) -> Self {
        let Some(cholesky) = self.lyapunov.cholesky() else {
            return self;
        };
        let Some(to_shell) = cholesky.l().transpose().try_inverse() else {
            return self;
        };
        let directions = fibonacci_sphere(SHELL_DIRECTIONS);
        let max_level = self.smallest_eigenvalue * max_radius_m * max_radius_m;
        let mut good_level = self.level;
        let mut contraction = self.contraction;
        let mut level = self.level * SHELL_GROWTH;
        'shells: while level <= max_level {
            let shell: Vec<Point3<f64>> = directions
                .iter()
                .map(|direction| self.fixed_point + to_shell * direction * level.sqrt())
                .collect();
            for next in step(&shell) {
                let Some(next) = next else {
                    break 'shells;
                };
                let ratio = self.value(&next) / level;
                if ratio.is_nan() || ratio >= 1.0 {
                    break 'shells;
                }
                contraction = contraction.max(ratio);
            }
            good_level = level;
            level *= SHELL_GROWTH;
        }
        if good_level > self.level {
            self.level = (good_level / 2.0).max(self.level);
            self.contraction = contraction;
        }
        self
    }

    /// The fixed point r*.
    pub fn fixed_point(&self) -> &Point3<f64> {
        &self.fixed_point
    }

    /// The largest distance from r* of a point of the region, m.
    pub fn radius_m(&self) -> f64 {
        (self.level / self.smallest_eigenvalue).sqrt()
    }

    /// Whether `position` is inside the region.
    #[inline]
    pub fn contains(&self, position: &Point3<f64>) -> bool {
        self.value(position) <= self.level
    }

    /// Whether `position` is inside the region and, with V contracting at
    /// the region's rate, within `tolerance_m` of r* after `remaining_steps`
    /// more steps.
    #[inline]
    pub fn certifies_within(
        &self,
        position: &Point3<f64>,
        remaining_steps: usize,
        tolerance_m: f64,
    ) -> bool {
        let value = self.value(position);
        value <= self.level
            && value
                * self
                    .contraction
                    .powi(remaining_steps.min(i32::MAX as usize) as i32)
                <= self.smallest_eigenvalue * tolerance_m * tolerance_m
    }

    #[inline]
    fn value(&self, position: &Point3<f64>) -> f64 {
        let error = position - self.fixed_point;
        error.dot(&(self.lyapunov * error))
    }
}

/// P with MᵀPM − P = −I (vectorised as a 9×9 linear system).
pub fn solve_stein(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    // vec(MᵀPM) = (Mᵀ ⊗ Mᵀ) vec(P), column-major vec.
    let mut system = SMatrix::<f64, 9, 9>::zeros();
    for a in 0..3 {
        for b in 0..3 {
            for c in 0..3 {
                for d in 0..3 {
                    let identity = if (a, b) == (c, d) { 1.0 } else { 0.0 };
                    system[(3 * b + a, 3 * d + c)] = m[(d, b)] * m[(c, a)] - identity;
                }
            }
        }
    }
    let rhs = -SVector::<f64, 9>::from_column_slice(Matrix3::<f64>::identity().as_slice());
    let solution = system.lu().solve(&rhs)?;
    let p = Matrix3::from_column_slice(solution.as_slice());
    Some((p + p.transpose()) * 0.5)
}

/// `count` nearly uniform unit vectors (the Fibonacci lattice).
fn fibonacci_sphere(count: usize) -> Vec<Vector3<f64>> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
            let ring = (1.0 - z * z).sqrt();
            let phi = golden_angle * i as f64;
            Vector3::new(ring * phi.cos(), ring * phi.sin(), z)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stein_equation_is_solved() {
        let m = Matrix3::new(0.5, 0.3, 0.0, -0.2, 0.6, 0.1, 0.05, 0.0, 0.8);
        let p = solve_stein(&m).unwrap();
        let residual = m.transpose() * p * m - p + Matrix3::identity();
        assert!(residual.norm() < 1e-12);
    }

    #[test]
    fn rk4_matrix_matches_the_exponential_for_small_steps() {
        let j = Matrix3::new(-1.0, 0.8, 0.0, -0.3, -2.0, 0.5, 0.1, 0.0, -0.7);
        let dt = 1e-3;
        let series = (0..20).fold(
            (Matrix3::identity(), Matrix3::identity()),
            |(sum, term), k| {
                let term = term * j * dt / (k as f64 + 1.0);
                (sum + term, term)
            },
        );
        assert!((rk4_step_matrix(&j, dt) - series.0).norm() < 1e-14);
    }

    #[test]
    fn a_linear_map_grows_to_the_cap_and_a_bent_one_stops() {
        let j = Matrix3::from_diagonal(&Vector3::new(-1.0, -2.0, -3.0));
        let m = rk4_step_matrix(&j, 0.02);
        let centre = Point3::new(0.0, 2.5, 0.0);
        let region = LyapunovRegion::linearised(centre, &m, 0.005).unwrap();
        let linear = |r: &Point3<f64>| Some(centre + m * (r - centre));
        let grown = region.grown(&|shell| shell.iter().map(linear).collect(), 0.5);
        assert!(grown.radius_m() > 0.2 && grown.radius_m() <= 0.5);
        // A map that pushes outward beyond 5 cm stops the growth there.
        let bent = |r: &Point3<f64>| {
            let e = r - centre;
            Some(centre + if e.norm() > 0.05 { e * 1.01 } else { m * e })
        };
        assert!(
            region
                .grown(&|shell| shell.iter().map(bent).collect(), 0.5)
                .radius_m()
                < 0.05
        );
        // A step too long for the fastest mode is no contraction at all.
        assert!(LyapunovRegion::linearised(centre, &rk4_step_matrix(&j, 1.0), 0.005).is_none());
    }
}
