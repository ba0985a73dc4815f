//! The eye-in-hand half: two-view geometry, Malis's laws and the baselines,
//! against analytic values, finite differences and closed-loop runs.

use nalgebra::{Point3, Rotation3, Unit, UnitQuaternion, Vector2, Vector3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

use servocell::camera::calibration::Believed;
use servocell::camera::{Intrinsics, PinholeCamera};
use servocell::experiment::eye_in_hand::{
    BelievedCalibration, EyeInHandOutcome, EyeInHandScene, EyeInHandSweep, PosePlant,
    SUCCESS_ROTATION_RAD, SUCCESS_TRANSLATION_M, exp_twist, section4_calibration, simulate,
};
use servocell::geometry::{Pose, Twist, pose_from_parts};
use servocell::servo::malis::{
    MalisGains, MotionEstimate, camera_twist, effector_twist, l_nu, l_nu_omega, l_omega,
    l_omega_as_printed, measure, stability_condition,
};
use servocell::servo::{EyeInHandLaw, EyeInHandSettings};
use servocell::vision::two_view::{
    self, TwoViewError, essential, homography, theta_u, virtual_plane,
};

fn intrinsics() -> Intrinsics {
    Intrinsics::centred(800.0, 640, 480).unwrap()
}

/// Points in the reference frame and a motion `camera_from_reference`.
fn two_views(
    points: &[Point3<f64>],
    camera_from_reference: &Pose,
    noise_px: f64,
    seed: u64,
) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let k = intrinsics();
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut noisy = |p: Vector2<f64>| {
        p + Vector2::new(
            rng.random_range(-1.0..1.0) * noise_px,
            rng.random_range(-1.0..1.0) * noise_px,
        )
    };
    let project = |x: &Point3<f64>| k.pixel_from_normalized(&(x.coords.xy() / x.z));
    let reference = points.iter().map(|x| noisy(project(x))).collect();
    let current = points
        .iter()
        .map(|x| noisy(project(&(camera_from_reference * x))))
        .collect();
    (current, reference)
}

fn scene_points() -> Vec<Point3<f64>> {
    EyeInHandScene::section4().unwrap().points
}

fn motion() -> Pose {
    pose_from_parts(
        Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -1.0, 0.4)), 0.6),
        Point3::new(0.25, -0.1, 0.3),
    )
}

#[test]
fn two_view_recovers_the_motion_exactly_with_perfect_calibration() {
    let points = scene_points();
    let c_from_r = motion();
    let (current, reference) = two_views(&points, &c_from_r, 0.0, 1);
    let truth_r = c_from_r.rotation.to_rotation_matrix();
    let truth_t = c_from_r.translation.vector.normalize();
    let ratio = |i: usize| (c_from_r * points[i]).z / points[i].z;

    let e = essential(&current, &reference, &intrinsics()).unwrap();
    assert!(
        e.rotation.angle_to(&truth_r) < 1e-9,
        "{}",
        e.rotation.angle_to(&truth_r)
    );
    assert!((e.translation_direction.into_inner() - truth_t).norm() < 1e-9);
    assert_eq!(e.in_front, points.len());
    for (i, r) in e.depth_ratios.iter().enumerate() {
        assert!(
            (r - ratio(i)).abs() < 1e-9,
            "point {i}: {r} vs {}",
            ratio(i)
        );
    }

    let v = virtual_plane(&current, &reference, &intrinsics()).unwrap();
    assert!(v.rotation.angle_to(&truth_r) < 1e-9);
    assert!((v.translation_direction.into_inner() - truth_t).norm() < 1e-9);
    assert!((v.depth_ratios[8] - ratio(8)).abs() < 1e-9);

    // What the controller measures (point 9), through `measure`, with
    // either depth-ratio estimate.
    let believed = Believed::assume_exact(PinholeCamera::new(intrinsics(), Pose::identity()));
    let depths: Vec<f64> = points.iter().map(|p| p.z).collect();
    for ratios in [MotionEstimate::Resection, MotionEstimate::TwoView] {
        let m = measure(&current, &reference, &believed, &depths, ratios).unwrap();
        assert_eq!(m.estimate, ratios);
        for (i, r) in m.depth_ratios.iter().enumerate() {
            assert!((r - ratio(i)).abs() < 1e-9, "{ratios} point {i}");
        }
        assert!((m.e_omega() - theta_u(&truth_r.inverse())).norm() < 1e-9);
    }
}

#[test]
fn the_resection_removes_the_depth_ratio_bias_of_intrinsic_error() {
    // Section 4's calibration (fx +50 %, fy −40 %, principal point
    // +50 %/−40 %, depth +20 %): the two-view ratios carry the bias
    // −log σ₂(ÃHÃ⁻¹) of the rotation (docs/research/depth-ratio), the
    // resection against the believed reference points is exact and its
    // rotation is the paper's, at the paper's start and along the way to
    // the goal.
    let scene = EyeInHandScene::section4().unwrap();
    let calibration = section4_calibration(&scene).unwrap();
    let believed_depths: Vec<f64> = scene
        .reference_depths()
        .iter()
        .map(|z| z * calibration.depth_scale)
        .collect();
    let reference = scene.reference_image();
    let goal = Pose::identity();
    let start = scene.section4_initial_pose();
    let mut largest_two_view_bias = 0f64;
    for fraction in [1.0, 0.5, 0.25, 0.1] {
        let rotation = goal.rotation.slerp(&start.rotation, fraction);
        let centre = goal
            .translation
            .vector
            .lerp(&start.translation.vector, fraction);
        let camera = scene.camera_at(&Pose::from_parts(centre.into(), rotation));
        let pixels: Vec<Vector2<f64>> = scene
            .points
            .iter()
            .map(|p| camera.pixel_of_camera_point(&camera.point_in_camera(p)))
            .collect();
        let true_w: Vec<f64> = scene
            .points
            .iter()
            .zip(scene.reference_depths())
            .map(|(p, z_star)| (camera.point_in_camera(p).z / z_star).ln())
            .collect();
        let w = |ratios| -> Vec<f64> {
            let m = measure(
                &pixels,
                &reference,
                &calibration.believed,
                &believed_depths,
                ratios,
            )
            .unwrap();
            assert_eq!(m.estimate, ratios);
            m.depth_ratios.iter().map(|r| r.ln()).collect()
        };
        for (j, (resected, truth)) in w(MotionEstimate::Resection).iter().zip(&true_w).enumerate() {
            assert!(
                (resected - truth).abs() < 1e-8,
                "fraction {fraction}, point {j}: ŵ {resected} vs w {truth}"
            );
        }
        // The paper's R̂ (Section 2.2): θ̂ = θ about û = Ãu/‖Ãu‖, Ã = Â⁻¹K.
        let resected = measure(
            &pixels,
            &reference,
            &calibration.believed,
            &believed_depths,
            MotionEstimate::Resection,
        )
        .unwrap();
        let camera_from_reference = camera.world_from_camera().inverse().rotation;
        let a_tilde = calibration
            .believed
            .intrinsics()
            .matrix()
            .try_inverse()
            .unwrap()
            * scene.mounted.intrinsics().matrix();
        let true_axis = camera_from_reference.axis().unwrap().into_inner();
        let paper_axis = (a_tilde * true_axis).normalize();
        let estimated = resected.rotation.axis_angle().unwrap();
        assert!(
            (estimated.1 - camera_from_reference.angle()).abs() < 1e-8,
            "fraction {fraction}: θ̂ {} vs θ {}",
            estimated.1,
            camera_from_reference.angle()
        );
        assert!(
            (estimated.0.into_inner() - paper_axis).norm() < 1e-8,
            "fraction {fraction}: û {:?} vs Ãu/|Ãu| {paper_axis:?}",
            estimated.0
        );
        let two_view = w(MotionEstimate::TwoView)[scene.reference_point];
        largest_two_view_bias =
            largest_two_view_bias.max((two_view - true_w[scene.reference_point]).abs());
    }
    // The research model's figure at this start is −0.58; servocell's scene
    // differs, so only ask for a bias well above the resection's 1e-8.
    assert!(largest_two_view_bias > 0.05, "{largest_two_view_bias}");
}

#[test]
fn the_resection_needs_six_points_off_a_plane_and_positive_depths() {
    let m: Vec<Vector3<f64>> = scene_points().iter().map(|p| p.coords / p.z).collect();
    let depths: Vec<f64> = scene_points().iter().map(|p| p.z).collect();
    let options = Default::default();
    assert_eq!(
        two_view::affine_resection(&m[..5], &m[..5], &depths[..5], &options),
        Err(TwoViewError::TooFewPoints { needed: 6, got: 5 })
    );
    assert!(matches!(
        two_view::affine_resection(&m, &m, &depths[1..], &options),
        Err(TwoViewError::DepthCount { .. })
    ));
    let mut negative = depths.clone();
    negative[3] = -1.0;
    assert_eq!(
        two_view::affine_resection(&m, &m, &negative, &options),
        Err(TwoViewError::BadDepth {
            index: 3,
            depth: -1.0
        })
    );
    // Points on the plane z = 1.
    let flat: Vec<f64> = vec![1.0; m.len()];
    assert_eq!(
        two_view::affine_resection(&m, &m, &flat, &options),
        Err(TwoViewError::Coplanar)
    );
    let exact = two_view::affine_resection(&m, &m, &depths, &options).unwrap();
    assert!(exact.depth_ratios.iter().all(|r| (r - 1.0).abs() < 1e-9));
    assert!((exact.infinite_homography - nalgebra::Matrix3::identity()).norm() < 1e-9);
    assert!(exact.outliers.is_empty());
    // A marker taken for another: its image is left out, and every ratio,
    // its own included, still comes out exact.
    let mut swapped = m.clone();
    swapped.swap(2, 5);
    let robust = two_view::affine_resection(&swapped, &m, &depths, &options).unwrap();
    let mut outliers = robust.outliers.clone();
    outliers.sort_unstable();
    assert_eq!(outliers, vec![2, 5]);
    assert!(robust.depth_ratios.iter().all(|r| (r - 1.0).abs() < 1e-9));
    // Too few points left that fit one camera.
    let scrambled: Vec<Vector3<f64>> = m.iter().rev().cloned().collect();
    assert!(matches!(
        two_view::affine_resection(&scrambled, &m, &depths, &options),
        Err(TwoViewError::Inconsistent { .. })
    ));
}

#[test]
fn homography_of_a_plane_decomposes_to_the_true_motion() {
    // Points on the plane z = 1 + 0.3 x (reference frame).
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let points: Vec<Point3<f64>> = (0..10)
        .map(|_| {
            let x = rng.random_range(-0.2..0.2);
            let y = rng.random_range(-0.2..0.2);
            Point3::new(x, y, 1.0 + 0.3 * x)
        })
        .collect();
    let c_from_r = motion();
    let (current, reference) = two_views(&points, &c_from_r, 0.0, 1);
    let h = homography(&current, &reference, &intrinsics()).unwrap();
    assert!(h.rms_residual < 1e-12);
    let m_ref = two_view::normalise(&reference, &intrinsics());
    let motions = h.decompose(&m_ref).unwrap();
    let truth_r = c_from_r.rotation.to_rotation_matrix();
    // n*ᵀ X* = d* with n* ∝ (−0.3, 0, 1): d* = 1/|(−0.3, 0, 1)|.
    let normal = Vector3::new(-0.3, 0.0, 1.0).normalize();
    let d = normal.dot(&Vector3::new(0.0, 0.0, 1.0));
    let best = motions
        .iter()
        .min_by(|a, b| {
            a.rotation
                .angle_to(&truth_r)
                .total_cmp(&b.rotation.angle_to(&truth_r))
        })
        .unwrap();
    assert!(best.rotation.angle_to(&truth_r) < 1e-9);
    assert!((best.normal.into_inner() - normal).norm() < 1e-9);
    assert!((best.translation_over_distance - c_from_r.translation.vector / d).norm() < 1e-9);
    for (i, r) in h.depth_ratios.iter().enumerate() {
        let truth = (c_from_r * points[i]).z / points[i].z;
        assert!((r - truth).abs() < 1e-9);
    }
    let picked = h.closest_to_normal(&m_ref, &Vector3::z()).unwrap();
    assert!(picked.rotation.angle_to(&truth_r) < 1e-9);
}

#[test]
fn two_view_degrades_gracefully_with_pixel_noise() {
    let points = scene_points();
    let c_from_r = motion();
    let truth_r = c_from_r.rotation.to_rotation_matrix();
    let truth_ratio = (c_from_r * points[8]).z / points[8].z;
    // Median over 20 noise draws at 0.5 px and 2 px.
    let mut report = Vec::new();
    for noise in [0.5, 2.0] {
        let mut rotation_errors = Vec::new();
        let mut ratio_errors = Vec::new();
        for seed in 0..20 {
            let (current, reference) = two_views(&points, &c_from_r, noise, seed);
            let e = essential(&current, &reference, &intrinsics()).unwrap();
            rotation_errors.push(e.rotation.angle_to(&truth_r).to_degrees());
            ratio_errors.push((e.depth_ratios[8] / truth_ratio - 1.0).abs());
        }
        rotation_errors.sort_by(f64::total_cmp);
        ratio_errors.sort_by(f64::total_cmp);
        report.push((noise, rotation_errors[10], ratio_errors[10]));
    }
    println!("noise px, median rotation error deg, median ratio error: {report:?}");
    let (_, rot_half, ratio_half) = report[0];
    let (_, rot_two, ratio_two) = report[1];
    assert!(rot_half < 5.0 && ratio_half < 0.02, "{report:?}");
    assert!(rot_two < 15.0 && ratio_two < 0.08, "{report:?}");
    assert!(rot_two > rot_half, "error grows with noise: {report:?}");
}

#[test]
fn degenerate_two_view_inputs_report_errors() {
    let k = intrinsics();
    let points = scene_points();
    let (current, reference) = two_views(&points, &motion(), 0.0, 1);
    assert!(matches!(
        essential(&current[..7], &reference[..7], &k),
        Err(TwoViewError::TooFewPoints { needed: 8, got: 7 })
    ));
    assert!(matches!(
        essential(&current, &reference[..10], &k),
        Err(TwoViewError::MismatchedLengths { .. })
    ));
    let mut bad = current.clone();
    bad[3].x = f64::NAN;
    assert_eq!(
        essential(&bad, &reference, &k),
        Err(TwoViewError::NotFinite)
    );
    // Zero translation: a pure rotation.
    let pure = pose_from_parts(
        Rotation3::from_axis_angle(&Vector3::y_axis(), 0.4),
        Point3::origin(),
    );
    let (c, r) = two_views(&points, &pure, 0.0, 1);
    assert!(matches!(
        essential(&c, &r, &k),
        Err(TwoViewError::ZeroTranslation { .. })
    ));
    assert!(matches!(
        virtual_plane(&c, &r, &k),
        Err(TwoViewError::ZeroTranslation { .. })
    ));
    // ... for which the rotation-only fit is exact.
    let fit = two_view::rotation_only(&c, &r, &k).unwrap();
    assert!((fit.rotation.matrix() - pure.rotation.to_rotation_matrix().matrix()).norm() < 1e-10);
    // Coplanar points.
    let planar: Vec<Point3<f64>> = points.iter().map(|p| Point3::new(p.x, p.y, 1.0)).collect();
    let (c, r) = two_views(&planar, &motion(), 0.0, 1);
    assert_eq!(essential(&c, &r, &k), Err(TwoViewError::Coplanar));
    // Collinear points for the homography.
    let line: Vec<Point3<f64>> = (0..6)
        .map(|i| Point3::new(0.05 * f64::from(i), 0.02 * f64::from(i), 1.0))
        .collect();
    let (c, r) = two_views(&line, &motion(), 0.0, 1);
    assert!(matches!(
        homography(&c, &r, &k),
        Err(TwoViewError::Degenerate { .. })
    ));
    assert!(matches!(
        homography(&c[..3], &r[..3], &k),
        Err(TwoViewError::TooFewPoints { needed: 4, got: 3 })
    ));
}

/// θu of `reference_from_camera` after the camera turns by ω (its own
/// frame) for `h` seconds.
fn theta_u_after(
    reference_from_camera: &Rotation3<f64>,
    omega: &Vector3<f64>,
    h: f64,
) -> Vector3<f64> {
    theta_u(&(reference_from_camera * Rotation3::from_scaled_axis(omega * h)))
}

#[test]
fn l_omega_matches_finite_differences_and_the_printed_one_does_not() {
    let h = 1e-6;
    for (axis, angle) in [
        (Vector3::new(0.2, -0.5, 1.0), 2.1),
        (Vector3::new(1.0, 0.3, 0.1), 0.7),
        (Vector3::new(-0.4, 1.0, 0.6), 2.9),
    ] {
        let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), angle);
        let e = theta_u(&r);
        let mut fd = nalgebra::Matrix3::zeros();
        for i in 0..3 {
            let w = Vector3::ith(i, 1.0);
            fd.set_column(
                i,
                &((theta_u_after(&r, &w, h) - theta_u_after(&r, &w, -h)) / (2.0 * h)),
            );
        }
        let err = (l_omega(&e) - fd).norm();
        assert!(err < 1e-6, "corrected L_omega off by {err} at {angle} rad");
        let printed = (l_omega_as_printed(&e) - fd).norm();
        assert!(
            printed > 0.1,
            "printed (11) unexpectedly matches ({printed})"
        );
        // And the printed one is not the Jacobian of θu of camera_from_reference
        // either, with either overall sign.
        let e_inv = theta_u(&r.inverse());
        let mut fd_inv = nalgebra::Matrix3::zeros();
        for i in 0..3 {
            let w = Vector3::ith(i, 1.0);
            let f = |s: f64| theta_u(&(r * Rotation3::from_scaled_axis(w * s)).inverse());
            fd_inv.set_column(i, &((f(h) - f(-h)) / (2.0 * h)));
        }
        assert!((l_omega_as_printed(&e_inv) + fd_inv).norm() > 0.1);
        assert!((l_omega_as_printed(&e_inv) - fd_inv).norm() > 0.1);
    }
}

#[test]
fn e_omega_sign_law_18_converges_only_with_theta_u_of_r_transpose() {
    // Law (18) with perfect calibration: ω_c = −λ e_ω. With e_ω = θu of
    // reference_from_camera θ decays; with θu of camera_from_reference it grows.
    let r0 = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, 1.0, -0.2)), 1.0);
    let dt = 0.01;
    let (mut good, mut bad) = (r0, r0);
    for _ in 0..100 {
        let w_good = -theta_u(&good);
        good *= Rotation3::from_scaled_axis(w_good * dt);
        let w_bad = -theta_u(&bad.inverse());
        bad *= Rotation3::from_scaled_axis(w_bad * dt);
    }
    assert!(good.angle() < 0.4 * r0.angle(), "{}", good.angle());
    assert!(bad.angle() > 1.5 * r0.angle(), "{}", bad.angle());
}

#[test]
fn e_nu_jacobian_matches_finite_differences() {
    // A camera at `pose` (world_from_camera) sees a point; d(x, y, log Z)/dt
    // for the camera twist v_c (camera frame) is L_ν (v/Z + [m]×ᵀ ω).
    let pose = pose_from_parts(
        Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 0.4, 0.2)), 0.5),
        Point3::new(0.1, -0.2, -0.3),
    );
    let point = Point3::new(0.15, 0.1, 1.1);
    let features = |p: &Pose| {
        let x = p.inverse() * point;
        Vector3::new(x.x / x.z, x.y / x.z, x.z.ln())
    };
    let x = pose.inverse() * point;
    let m = Vector3::new(x.x / x.z, x.y / x.z, 1.0);
    let h = 1e-6;
    for i in 0..6 {
        let mut twist = Twist::default();
        if i < 3 {
            twist.linear[i] = 1.0;
        } else {
            twist.angular[i - 3] = 1.0;
        }
        let plus = pose * exp_twist(&twist, h);
        let minus = pose * exp_twist(&twist, -h);
        let fd = (features(&plus) - features(&minus)) / (2.0 * h);
        let analytic = l_nu(&m) * (twist.linear / x.z + l_nu_omega(&m) * twist.angular);
        assert!(
            (fd - analytic).norm() < 1e-6,
            "column {i}: {fd} vs {analytic}"
        );
    }
}

#[test]
fn w_maps_the_effector_twist_to_the_camera_twist() {
    let effector_from_camera = pose_from_parts(
        Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(1.0, 2.0, 0.0)), 0.5),
        Point3::new(0.05, 0.0, 0.12),
    );
    let camera_from_effector = effector_from_camera.inverse();
    let v_e = Twist {
        linear: Vector3::new(0.1, -0.2, 0.3),
        angular: Vector3::new(-0.4, 0.2, 0.5),
    };
    let v_c = camera_twist(&camera_from_effector, &v_e);
    // Finite difference of the camera pose when the effector moves.
    let h = 1e-6;
    let moved = exp_twist(&v_e, h) * effector_from_camera;
    let delta = effector_from_camera.inverse() * moved;
    let linear = delta.translation.vector / h;
    let angular = delta.rotation.scaled_axis() / h;
    assert!(
        (linear - v_c.linear).norm() < 1e-5,
        "{linear} vs {}",
        v_c.linear
    );
    assert!((angular - v_c.angular).norm() < 1e-5);
    let back = effector_twist(&camera_from_effector, &v_c);
    assert!((back.linear - v_e.linear).norm() < 1e-12);
    assert!((back.angular - v_e.angular).norm() < 1e-12);
}

#[test]
fn stability_condition_for_perfect_and_bad_calibrations() {
    let scene = EyeInHandScene::section4().unwrap();
    let exact = Believed::assume_exact(scene.mounted);
    let c = stability_condition(
        scene.mounted.intrinsics(),
        scene.effector_from_camera(),
        &exact,
    );
    assert!((c.rotation_min_eigenvalue - 1.0).abs() < 1e-12 && c.holds());
    let paper = section4_calibration(&scene).unwrap();
    let c = stability_condition(
        scene.mounted.intrinsics(),
        scene.effector_from_camera(),
        &paper.believed,
    );
    assert!(c.holds(), "{c:?}");
    assert!((c.hand_eye_angle_rad.to_degrees() - 20.0).abs() < 1e-9);
    // A 100° hand-eye error breaks R̃ > 0 and with it the condition.
    let mut rotated = *scene.effector_from_camera();
    rotated.rotation *= UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 100f64.to_radians());
    let believed = servocell::camera::calibration::believe(
        &scene.mounted,
        &[servocell::camera::calibration::Miscalibration::Rotation {
            axis: servocell::camera::calibration::SignedAxis::PlusX,
            angle_rad: 100f64.to_radians(),
        }],
    )
    .unwrap();
    let c = stability_condition(
        scene.mounted.intrinsics(),
        scene.effector_from_camera(),
        &believed,
    );
    assert!(!c.holds(), "{c:?}");
}

#[test]
fn every_law_converges_with_perfect_calibration_from_moderate_displacements() {
    let scene = EyeInHandScene::section4().unwrap();
    let exact = BelievedCalibration {
        believed: Believed::assume_exact(scene.mounted),
        depth_scale: 1.0,
    };
    let mut sweep = EyeInHandSweep::new(4, vec![0.0], 7);
    sweep.max_translation_m = 0.4;
    sweep.max_rotation_rad = 45f64.to_radians();
    for trial in 0..4 {
        let (pose, _) = sweep.trial(&scene, trial).unwrap();
        for law in EyeInHandLaw::ALL {
            let run = simulate(
                &scene,
                &exact,
                law,
                &EyeInHandSettings::default(),
                &PosePlant::default(),
                &pose,
                true,
                false,
            );
            assert!(
                run.outcome.success(),
                "trial {trial} {law}: {:?}",
                run.outcome
            );
        }
    }
}

/// One of the paper's Section 4 runs: its scene, calibration errors and
/// initial pose, recorded, with `law` and `settings`.
fn section4_run(
    law: EyeInHandLaw,
    settings: &EyeInHandSettings,
) -> servocell::experiment::eye_in_hand::RunResult {
    let scene = EyeInHandScene::section4().unwrap();
    let calibration = section4_calibration(&scene).unwrap();
    let initial = scene.section4_initial_pose();
    simulate(
        &scene,
        &calibration,
        law,
        settings,
        &PosePlant::default(),
        &initial,
        false,
        true,
    )
}

#[test]
fn law_26_converges_under_the_papers_calibration_errors() {
    let scene = EyeInHandScene::section4().unwrap();
    let initial = scene.section4_initial_pose();
    assert!((initial.translation.vector.norm() - 1.0).abs() < 1e-9);
    assert!((initial.rotation.angle().to_degrees() - 120.0).abs() < 0.1);
    let run = section4_run(EyeInHandLaw::MalisTranspose, &EyeInHandSettings::default());
    assert!(
        matches!(run.outcome, EyeInHandOutcome::Converged { .. }),
        "{:?}",
        run.outcome
    );
    // The final error is at least a thousand times below the thresholds.
    let margin_t = SUCCESS_TRANSLATION_M / run.final_translation_m;
    let margin_r = SUCCESS_ROTATION_RAD / run.final_rotation_rad;
    println!(
        "law (26), Section 4: final {:.2e} m, {:.2e} deg; {margin_t:.1e}× and {margin_r:.1e}× below the thresholds",
        run.final_translation_m,
        run.final_rotation_rad.to_degrees()
    );
    assert!(margin_t > 1e3 && margin_r > 1e3, "{margin_t} {margin_r}");

    // The switching rule: rotation frozen exactly while ‖e_ν‖ > δ.
    let delta = EyeInHandSettings::default().gains.delta;
    let frozen: Vec<bool> = run.samples.iter().map(|s| s.e_nu.norm() > delta).collect();
    assert!(frozen[0], "the paper's start has ‖e_ν‖ > δ");
    for (s, f) in run.samples.iter().zip(&frozen) {
        assert_eq!(s.rotation_frozen, *f);
        if *f {
            assert_eq!(s.twist.angular, Vector3::zeros(), "t = {}", s.t_s);
        }
    }
    // While frozen the true rotation error does not change.
    let first_free = frozen.iter().position(|f| !f).unwrap();
    let r0 = run.samples[0].world_from_camera.rotation;
    let r1 = run.samples[first_free].world_from_camera.rotation;
    assert!(r0.angle_to(&r1) < 1e-9);

    // With path planning: converges too, and tracks its planned reference
    // s*(t) (24)-(25) within δ all the way, so the switching rule never
    // freezes the rotation: it turns while it translates.
    let planned = section4_run(
        EyeInHandLaw::MalisTransposePlanned,
        &EyeInHandSettings::default(),
    );
    assert!(planned.outcome.success(), "{:?}", planned.outcome);
    let largest_tracking_error = planned
        .samples
        .iter()
        .map(|s| s.e_nu.norm())
        .fold(0f64, f64::max);
    let start = planned.samples[0].pixels[8];
    let end = scene.reference_image()[8];
    let direction = (end - start).normalize();
    let off_line = |samples: &[servocell::experiment::eye_in_hand::TrajectorySample]| {
        samples
            .iter()
            .map(|s| {
                let d = s.pixels[8] - start;
                (d - direction * d.dot(&direction)).norm()
            })
            .sum::<f64>()
            / samples.len() as f64
    };
    println!(
        "planned: largest |e_nu - s*(t)| {largest_tracking_error:.4} (delta {delta}); point 9 off the straight \
         line on average: planned {:.1} px, unplanned {:.1} px, of a {:.0} px path",
        off_line(&planned.samples),
        off_line(&run.samples),
        (end - start).norm()
    );
    assert!(largest_tracking_error < delta);
    assert!(planned.samples.iter().all(|s| !s.rotation_frozen));
}

#[test]
fn early_exit_classifies_like_full_integration() {
    // Stopping a run once its error is a hundredth of the thresholds must
    // not change any count: every law, three levels, a few trials.
    let scene = EyeInHandScene::section4().unwrap();
    let mut sweep = EyeInHandSweep::new(6, vec![0.0, 0.5, 1.0], 11);
    let cancel = servocell::cancel::CancelFlag::new();
    sweep.early_exit = true;
    let early = sweep.run(&scene, &|| {}, &cancel).unwrap();
    sweep.early_exit = false;
    let full = sweep.run(&scene, &|| {}, &cancel).unwrap();
    assert_eq!(early.skipped, 0);
    assert_eq!(full.skipped, 0);
    for (e, f) in early.rows.iter().zip(&full.rows) {
        println!(
            "{} s = {}: {}/{}",
            e.law, e.level, e.counts.success, e.counts.total
        );
        assert_eq!((e.law, e.level), (f.law, f.level));
        assert_eq!(e.counts, f.counts, "{} at level {}", e.law, e.level);
    }
}

#[test]
fn section4_commands_do_not_chatter_between_the_two_decompositions() {
    // Issue #6: choosing between the two Euclidean decompositions of the
    // virtual plane's homography at every image flipped between them under
    // the paper's calibration errors, and ω and ν jumped from one step to
    // the next (60 and 254 jumps of ω over 0.05 rad/s in Figs. 3 and 4).
    // A flip is a jump and a jump back: the second difference of the
    // command, where a smooth decay (ν starts at 1.8 m/s and falls by
    // up to 0.07 m/s a step) stays near zero. Steps where the switching rule
    // freezes or releases the rotation are left out: ω jumps there by design.
    for law in [
        EyeInHandLaw::MalisTranspose,
        EyeInHandLaw::MalisTransposePlanned,
    ] {
        let run = section4_run(law, &EyeInHandSettings::default());
        assert!(run.outcome.success(), "{law}: {:?}", run.outcome);
        let (mut omega_jumps, mut nu_jumps) = (0, 0);
        let (mut max_omega, mut max_nu) = (0f64, 0f64);
        for triple in run.samples.windows(3) {
            if triple
                .iter()
                .any(|s| s.rotation_frozen != triple[0].rotation_frozen)
            {
                continue;
            }
            let second = |f: fn(&Twist) -> Vector3<f64>| {
                (f(&triple[2].twist) - 2.0 * f(&triple[1].twist) + f(&triple[0].twist)).norm()
            };
            let d_omega = second(|t| t.angular);
            let d_nu = second(|t| t.linear);
            omega_jumps += usize::from(d_omega > 0.05);
            nu_jumps += usize::from(d_nu > 0.05);
            max_omega = max_omega.max(d_omega);
            max_nu = max_nu.max(d_nu);
        }
        println!(
            "{law}: {omega_jumps} steps with |Δ²ω| > 0.05 rad/s (max {max_omega:.4}), \
             {nu_jumps} with |Δ²ν| > 0.05 m/s (max {max_nu:.4})"
        );
        assert_eq!((omega_jumps, nu_jumps), (0, 0), "{law}");
    }
}

#[test]
fn a_ramp_below_delta_removes_the_switching_rules_toggling() {
    // The paper's rule (λ_ω = 0 while ‖e_ν‖ > δ) slides on ‖e_ν‖ = δ in
    // discrete time when the loop holds ‖e_ν‖ there: ω toggles between
    // zero and its value step after step. The two-view depth ratios' bias
    // holds it there in Section 4; the resection's do much less. Fading the
    // rotation in over δ/2 below δ removes the toggling, and both Section 4
    // runs still converge.
    let jumps = |ramp: f64, law, motion_estimate| {
        let defaults = EyeInHandSettings::default();
        let settings = EyeInHandSettings {
            gains: MalisGains {
                delta_ramp: ramp,
                ..defaults.gains
            },
            motion_estimate,
            ..defaults
        };
        let run = section4_run(law, &settings);
        let toggles = run
            .samples
            .windows(2)
            .filter(|w| (w[1].twist.angular - w[0].twist.angular).norm() > 0.05)
            .count();
        (run.outcome.success(), toggles)
    };
    for motion_estimate in [MotionEstimate::TwoView, MotionEstimate::Resection] {
        for law in [
            EyeInHandLaw::MalisTranspose,
            EyeInHandLaw::MalisTransposePlanned,
        ] {
            let (paper_success, paper_toggles) = jumps(0.0, law, motion_estimate);
            let (ramp_success, ramp_toggles) = jumps(0.05, law, motion_estimate);
            println!(
                "{law}, {motion_estimate} estimate: |Δω| > 0.05 rad/s on {paper_toggles} steps with the step, {ramp_toggles} with the ramp"
            );
            assert!(paper_success && ramp_success, "{law}");
            if motion_estimate == MotionEstimate::TwoView {
                assert!(
                    paper_toggles > 100,
                    "{law}: the step toggled only {paper_toggles} times"
                );
                assert_eq!(ramp_toggles, 0, "{law}");
            } else {
                // Unbiased, ‖e_ν‖ crosses δ instead of sitting there: the
                // few jumps left with the ramp are ω (about 2 rad/s at the
                // paper's 120°) fading in over the few steps ‖e_ν‖ takes to
                // cross the ramp.
                assert!(ramp_toggles * 4 < paper_toggles.max(1), "{law}");
            }
        }
    }
}

#[test]
fn virtual_plane_rotation_is_unique_and_continuous_under_miscalibration() {
    // The rotation fitted across the epipole has no second solution to
    // choose from: along a smooth camera path with the paper's intrinsic
    // errors it moves by about as much as the camera turns, never by the
    // 5° to 20° between the two Euclidean decompositions.
    let scene = EyeInHandScene::section4().unwrap();
    let calibration = section4_calibration(&scene).unwrap();
    let believed = calibration.believed;
    let reference = scene.reference_image();
    let start = scene.section4_initial_pose();
    let steps = 200;
    let mut previous: Option<Rotation3<f64>> = None;
    let mut largest_step = 0f64;
    for step in 0..=steps {
        let s = step as f64 / steps as f64;
        // Straight in translation, slerp in rotation, from the start to 5 cm
        // and 5° from the reference.
        let end = pose_from_parts(
            Rotation3::from_axis_angle(&Vector3::z_axis(), 5f64.to_radians()),
            Point3::new(0.03, -0.02, -0.03),
        );
        let rotation = start.rotation.slerp(&end.rotation, s);
        let centre = start.translation.vector.lerp(&end.translation.vector, s);
        let world_from_camera = Pose::from_parts(centre.into(), rotation);
        let camera = scene.camera_at(&world_from_camera);
        let pixels: Vec<Vector2<f64>> = scene
            .points
            .iter()
            .map(|p| camera.pixel_of_camera_point(&camera.point_in_camera(p)))
            .collect();
        let estimate = measure(
            &pixels,
            &reference,
            &believed,
            &scene.reference_depths(),
            MotionEstimate::default(),
        )
        .unwrap();
        if let Some(previous) = previous {
            largest_step = largest_step.max(estimate.rotation.angle_to(&previous));
        }
        previous = Some(estimate.rotation);
    }
    // The camera turns by at most about 0.6° per step here.
    println!(
        "largest step of the estimated rotation: {:.3}°",
        largest_step.to_degrees()
    );
    assert!(
        largest_step.to_degrees() < 2.0,
        "{}",
        largest_step.to_degrees()
    );
}

#[test]
fn monte_carlo_invariants_at_the_stated_magnitudes() {
    // Level 0 is the perfect calibration of the same trials: every law
    // succeeds. Success does not rise with the error level beyond sampling
    // noise, every failure has a kind, and every trial is counted once.
    let scene = EyeInHandScene::section4().unwrap();
    let trials = 24;
    let sweep = EyeInHandSweep::new(trials, vec![0.0, 0.5, 1.0], 5);
    let done = sweep
        .run(&scene, &|| {}, &servocell::cancel::CancelFlag::new())
        .unwrap();
    assert_eq!(done.skipped, 0);
    for law in EyeInHandLaw::ALL {
        let rows: Vec<_> = done.rows.iter().filter(|r| r.law == law).collect();
        assert_eq!(rows.len(), 3);
        for row in &rows {
            let c = &row.counts;
            println!("{law} s = {}: {}/{}", row.level, c.success, c.total);
            assert_eq!(c.total, trials, "{law}");
            assert_eq!(c.success + c.failures, c.total, "{law}");
            assert_eq!(
                c.behind + c.halted + c.diverged + c.away,
                c.failures,
                "{law}: every failure classified"
            );
        }
        assert_eq!(rows[0].counts.success, trials, "{law} at level 0");
        // Non-increasing within noise: 3 standard deviations of a binomial
        // share of `trials`, at most.
        for pair in rows.windows(2) {
            let slack = 3.0 * (0.25 * trials as f64).sqrt();
            assert!(
                pair[1].counts.success as f64 <= pair[0].counts.success as f64 + slack,
                "{law}: {} at s = {} after {} at s = {}",
                pair[1].counts.success,
                pair[1].level,
                pair[0].counts.success,
                pair[0].level
            );
        }
    }
}

#[test]
fn exact_magnitudes_are_the_stated_ones_and_up_to_draws_stay_below() {
    use servocell::experiment::eye_in_hand::ErrorMagnitude;
    let scene = EyeInHandScene::section4().unwrap();
    let sweep = EyeInHandSweep::new(50, vec![1.0], 3);
    let truth = scene.mounted;
    for index in 0..50 {
        let (_, draw) = sweep.trial(&scene, index).unwrap();
        for (magnitude, exact) in [(ErrorMagnitude::Exact, true), (ErrorMagnitude::UpTo, false)] {
            let calibration = draw.at_level(&scene, 1.0, magnitude).unwrap();
            let believed = calibration.believed.intrinsics();
            let fx = believed.fx / truth.intrinsics().fx - 1.0;
            let depth = calibration.depth_scale - 1.0;
            let hand_eye = (truth.world_from_camera().rotation.inverse()
                * calibration.believed.world_from_camera().rotation)
                .angle()
                .to_degrees();
            if exact {
                assert!((fx.abs() - 0.6).abs() < 1e-12, "fx error {fx}");
                assert!((depth.abs() - 0.3).abs() < 1e-12, "depth error {depth}");
                assert!((hand_eye - 30.0).abs() < 1e-6, "hand-eye {hand_eye} deg");
            } else {
                assert!(fx.abs() <= 0.6 + 1e-12 && depth.abs() <= 0.3 + 1e-12);
                assert!(hand_eye <= 30.0 + 1e-6);
            }
        }
    }
}

#[test]
fn law_22_runs_without_the_switching_rule_unless_asked() {
    // The paper states the switching rule for (26) only.
    let frozen = |settings: &EyeInHandSettings| {
        section4_run(EyeInHandLaw::MalisDecoupled, settings)
            .samples
            .iter()
            .filter(|s| s.rotation_frozen)
            .count()
    };
    assert_eq!(frozen(&EyeInHandSettings::default()), 0);
    let switching = EyeInHandSettings {
        switching_22: true,
        ..EyeInHandSettings::default()
    };
    assert!(frozen(&switching) > 0);
}

#[test]
fn a_case_file_round_trips_to_identical_results() {
    use servocell::experiment::eye_in_hand::cases::{evaluate, parse_cases};
    let scene = EyeInHandScene::section4().unwrap();
    let sweep = EyeInHandSweep::new(8, vec![0.5, 1.0], 21);
    let cancel = servocell::cancel::CancelFlag::new();
    let text = sweep.cases_text(&scene).unwrap();
    let file = parse_cases(&text).unwrap();
    assert_eq!(file.cases.len(), 16);
    // Written, read back: the same scene and the same cases, bit for bit.
    assert_eq!(file.scene.points, scene.points);
    let sampled = sweep.run(&scene, &|| {}, &cancel).unwrap();
    let replayed = evaluate(&sweep, &file, &|| {}, &cancel);
    assert_eq!(replayed.skipped, 0);
    for row in &sampled.rows {
        let replayed_success = replayed
            .rows
            .iter()
            .filter(|r| r.law == row.law && r.level == row.level && r.run.outcome.success())
            .count();
        assert_eq!(
            replayed_success, row.counts.success,
            "{} at {}",
            row.law, row.level
        );
    }
    // A bad file names the line and the field.
    let broken = text.replacen("\"depth_scale\":", "\"depth_scal\":", 1);
    let error = parse_cases(&broken).unwrap_err().to_string();
    assert!(
        error.starts_with("line 2:") && error.contains("depth_scal"),
        "{error}"
    );
    let error = parse_cases("{\"format\": \"other\"}\n")
        .unwrap_err()
        .to_string();
    assert!(error.starts_with("line 1"), "{error}");
}

#[test]
fn the_sweep_split_over_shard_journals_gives_its_rows_and_its_delta_study() {
    use servocell::experiment::eye_in_hand::EyeInHandRecord;
    use servocell::experiment::shard::{JournalHeader, Shard, ShardRun, merge};
    let scene = EyeInHandScene::section4().unwrap();
    let sweep = EyeInHandSweep::new(4, vec![0.0, 1.0], 5);
    let own = sweep.settings.gains.delta;
    let deltas = [0.05, own];
    let cancel = servocell::cancel::CancelFlag::new();
    let dirs: Vec<std::path::PathBuf> = (0..3)
        .map(|index| {
            let dir = std::env::temp_dir().join(format!(
                "servocell-hybrid-shard-{}-{index}",
                std::process::id()
            ));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            let shard = Shard { index, count: 3 };
            let header = JournalHeader::new(
                EyeInHandSweep::NAME,
                &serde_json::json!({"seed": 5}),
                sweep.case_count(),
                shard,
            )
            .unwrap();
            let run = ShardRun::<EyeInHandRecord>::open(&dir, &header, false).unwrap();
            let done = sweep
                .run_shard(&scene, &deltas, run, &|| {}, &cancel)
                .unwrap();
            assert_eq!(done.rows.len(), shard.ids(sweep.case_count()).count());
            dir
        })
        .collect();
    let (_, done) = merge::<EyeInHandRecord>(&dirs).unwrap();
    // The rows of the cases run shard by shard are the sweep's.
    let rows = sweep.rows(&done);
    assert_eq!(rows, sweep.run(&scene, &|| {}, &cancel).unwrap().rows);
    // δ = 0.05 runs law (26) again on every case; the sweep's own δ takes
    // law (26)'s rows.
    let study = sweep.delta_rows(&deltas, &rows, &done);
    let mut at = sweep.clone();
    at.laws = vec![EyeInHandLaw::MalisTranspose];
    at.settings.gains.delta = 0.05;
    let expected = at.run(&scene, &|| {}, &cancel).unwrap().rows;
    assert_eq!(study.len(), 4);
    for (row, want) in study[..2].iter().zip(&expected) {
        assert_eq!(
            (row.delta, row.level, row.counts),
            (0.05, want.level, want.counts)
        );
    }
    for (row, want) in study[2..].iter().zip(
        rows.iter()
            .filter(|r| r.law == EyeInHandLaw::MalisTranspose),
    ) {
        assert_eq!(
            (row.delta, row.level, row.counts),
            (own, want.level, want.counts)
        );
    }
    for dir in dirs {
        let _ = std::fs::remove_dir_all(dir);
    }
}
