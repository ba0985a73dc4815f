//! The stereo area: Kim's camera geometry (eqs. 1-4, Properties 1-2), the
//! calibration-error model, the four laws and the Section V experiment.

use nalgebra::{Matrix4x3, Point3, Vector3};
use servocell::camera::calibration::{Believed, Miscalibration, SignedAxis, believe};
use servocell::camera::calibration::{MiscalibrationType, believed_rig};
use servocell::camera::stereo::StereoRig;
use servocell::camera::{Intrinsics, PinholeCamera};
use servocell::experiment::stereo::{
    Counts, EarlyExit, PointPlant, StereoSetup, nominal_gain, run_case, simulate,
};
use servocell::geometry::slowest_decay_rate;
use servocell::servo::kim::{KimController, KimLaw};

/// A deliberately general rig: skewed, unequal intrinsics, cameras verging
/// and rolled, so that no identity holds by accident of symmetry.
fn general_rig() -> StereoRig {
    let k1 = Intrinsics::new(812.0, 790.0, 331.5, 244.0, 1.7).unwrap();
    let k2 = Intrinsics::new(640.0, 655.0, 300.0, 260.5, -2.3).unwrap();
    let c1 = PinholeCamera::look_along(
        k1,
        Point3::new(-0.55, 0.05, 0.1),
        Vector3::new(0.15, 1.0, -0.05),
        Vector3::new(0.1, 0.0, -1.0),
    )
    .unwrap();
    let c2 = PinholeCamera::look_along(
        k2,
        Point3::new(0.48, -0.02, -0.07),
        Vector3::new(-0.2, 1.0, 0.08),
        Vector3::new(-0.05, 0.1, -1.0),
    )
    .unwrap();
    StereoRig { cameras: [c1, c2] }
}

fn test_points() -> Vec<Point3<f64>> {
    StereoSetup::kim_section_v(800.0)
        .unwrap()
        .sample_starts(50, 99)
}

fn max_abs(m: impl IntoIterator<Item = f64>) -> f64 {
    m.into_iter().fold(0.0, |acc, x| acc.max(x.abs()))
}

#[test]
fn eq2_jacobian_matches_central_differences() {
    let rig = general_rig();
    for r in test_points() {
        let analytic = rig.jacobian(&r);
        let h = 1e-6;
        let mut numeric = Matrix4x3::zeros();
        for axis in 0..3 {
            let offset = Vector3::ith(axis, h);
            numeric.set_column(
                axis,
                &((rig.project(&(r + offset)) - rig.project(&(r - offset))) / (2.0 * h)),
            );
        }
        let scale = max_abs(analytic.iter().copied());
        assert!(
            max_abs((analytic - numeric).iter().copied()) < 1e-6 * scale,
            "Dg differs from finite differences at {r}: {analytic} vs {numeric}"
        );
    }
}

#[test]
fn eq2_has_kims_cross_product_form_without_skew() {
    // Dg rows: -f[(r - c) × y]ᵀ/D², f[(r - c) × x]ᵀ/D² (zero skew, fx = fy = f).
    let rig = StereoRig::kim_section_v(
        Point3::origin(),
        1.0,
        Intrinsics::centred(700.0, 640, 480).unwrap(),
    )
    .unwrap();
    for r in test_points() {
        let dg = rig.jacobian(&r);
        for (i, camera) in rig.cameras.iter().enumerate() {
            let axes = camera.axes_in_world();
            let (x, y) = (axes.column(0).into_owned(), axes.column(1).into_owned());
            let d = r - camera.centre();
            let depth = camera.depth(&r);
            let row_u = -700.0 * d.cross(&y) / (depth * depth);
            let row_v = 700.0 * d.cross(&x) / (depth * depth);
            assert!((dg.row(2 * i).transpose() - row_u).norm() < 1e-10 * row_u.norm());
            assert!((dg.row(2 * i + 1).transpose() - row_v).norm() < 1e-10 * row_v.norm());
        }
    }
}

#[test]
fn property1_factors_the_jacobian() {
    // Dg(r) = -Γ⁻¹(r) A(θ), θ = g(r), to machine precision.
    let rig = general_rig();
    for r in test_points() {
        let dg = rig.jacobian(&r);
        let factored = -rig.gamma(&r).try_inverse().unwrap() * rig.a_matrix(&rig.project(&r));
        let scale = max_abs(dg.iter().copied());
        assert!(max_abs((dg - factored).iter().copied()) < 1e-12 * scale);
    }
}

#[test]
fn property2_relates_two_points_and_their_images() {
    let rig = general_rig();
    let points = test_points();
    for pair in points.windows(2) {
        let (r, r_hat) = (pair[0], pair[1]);
        let (theta, theta_hat) = (rig.project(&r), rig.project(&r_hat));
        let lhs1 = rig.a_matrix(&theta_hat) * (r_hat - r);
        let rhs1 = -rig.gamma(&r) * (theta_hat - theta);
        let lhs2 = rig.a_matrix(&theta) * (r_hat - r);
        let rhs2 = -rig.gamma(&r_hat) * (theta_hat - theta);
        assert!((lhs1 - rhs1).norm() < 1e-11 * rhs1.norm());
        assert!((lhs2 - rhs2).norm() < 1e-11 * rhs2.norm());
    }
}

#[test]
fn eq3_and_eq4_triangulation_inverts_the_projection() {
    let rig = general_rig();
    for r in test_points() {
        let theta = rig.project(&r);
        let residual = rig.a_matrix(&theta) * r.coords - rig.b_vector(&theta);
        assert!(residual.norm() < 1e-9, "A r = b fails by {residual}");
        let back = rig.triangulate(&theta).unwrap();
        assert!((back - r).norm() < 1e-12, "g†(g(r)) = {back}, r = {r}");
    }
}

#[test]
fn triangulation_reports_parallel_rays() {
    // Two cameras at the same centre: every pair of rays is one ray.
    let k = Intrinsics::centred(800.0, 640, 480).unwrap();
    let camera =
        PinholeCamera::look_along(k, Point3::origin(), Vector3::y(), -Vector3::z()).unwrap();
    let rig = StereoRig {
        cameras: [camera, camera],
    };
    let theta = rig.project(&Point3::new(0.1, 2.0, 0.2));
    assert!(rig.triangulate(&theta).is_none());
}

#[test]
fn rotation_errors_turn_the_believed_camera_about_its_own_axes() {
    let k = Intrinsics::centred(800.0, 640, 480).unwrap();
    let truth =
        PinholeCamera::look_along(k, Point3::new(0.5, 0.0, 1.0), Vector3::y(), -Vector3::z())
            .unwrap();
    let angle = 8f64.to_radians();
    let rotated = |axis| {
        believe(
            &truth,
            &[Miscalibration::Rotation {
                axis,
                angle_rad: angle,
            }],
        )
        .unwrap()
    };
    // +y is image-down: the right-hand rotation about it turns the optical
    // axis towards image-right (world +x here).
    let optical_axis = rotated(SignedAxis::PlusY)
        .axes_in_world()
        .column(2)
        .into_owned();
    assert!((optical_axis - Vector3::new(angle.sin(), angle.cos(), 0.0)).norm() < 1e-12);
    // -y turns it the other way; ±z keeps it; the centre never moves.
    let optical_axis = rotated(SignedAxis::MinusY)
        .axes_in_world()
        .column(2)
        .into_owned();
    assert!((optical_axis - Vector3::new(-angle.sin(), angle.cos(), 0.0)).norm() < 1e-12);
    let rolled = rotated(SignedAxis::PlusZ);
    assert!((rolled.axes_in_world().column(2) - Vector3::y()).norm() < 1e-12);
    assert_eq!(rolled.centre(), truth.centre());
    // Intrinsic errors scale and shift as documented.
    let believed = believe(
        &truth,
        &[
            Miscalibration::IntrinsicsScale { fx: 0.5, fy: -0.25 },
            Miscalibration::PrincipalPointShift { du: 10.0, dv: -4.0 },
        ],
    )
    .unwrap();
    assert_eq!(believed.intrinsics().fx, 1200.0);
    assert_eq!(believed.intrinsics().fy, 600.0);
    assert_eq!(believed.intrinsics().cx, 329.5);
    assert_eq!(believed.intrinsics().cy, 235.5);
    // A scale that makes a focal length negative is an error, not a camera.
    assert!(
        believe(
            &truth,
            &[Miscalibration::IntrinsicsScale { fx: -1.5, fy: 0.0 }]
        )
        .is_err()
    );
}

#[test]
fn the_mirror_reduces_36_types_to_21() {
    let all = MiscalibrationType::all();
    assert_eq!(all.len(), 36);
    assert!(all.iter().all(|t| t.mirrored().mirrored() == *t));
    assert_eq!(all.iter().filter(|t| t.mirrored() == **t).count(), 6);
    let representatives = MiscalibrationType::representatives();
    assert_eq!(representatives.len(), 21);
    // Every type is a representative or the mirror of exactly one.
    for t in &all {
        let hits = representatives
            .iter()
            .filter(|r| *r == t || r.mirrored() == *t)
            .count();
        assert_eq!(hits, 1, "{t}");
    }
    assert_eq!(
        MiscalibrationType::OUTWARD.mirrored(),
        MiscalibrationType::OUTWARD
    );
    assert_eq!(
        "+x/-y".parse::<MiscalibrationType>().unwrap().to_string(),
        "+x/-y"
    );
    assert!("+x/+w".parse::<MiscalibrationType>().is_err());
}

#[test]
fn mirrored_types_give_mirrored_trajectories() {
    // Type t on starts P and mirrored(t) on the mirror image of P must give
    // the same counts: this checks the reduction numerically, not just the
    // algebra.
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let starts = task.sample_starts(60, 5);
    let mirrored_starts: Vec<_> = starts.iter().map(|p| Point3::new(-p.x, p.y, p.z)).collect();
    let plant = PointPlant::default();
    for t in ["+x/+y", "-y/+z", "+z/-x"] {
        let t: MiscalibrationType = t.parse().unwrap();
        for law in [KimLaw::GlobalNewton, KimLaw::LocalNewton] {
            let angle = 12f64.to_radians();
            let run = |ty: MiscalibrationType, points: &[Point3<f64>]| {
                let believed = believed_rig(&task.rig, &ty.miscalibrations(angle)).unwrap();
                run_case(&task, law, believed, &plant, points, true)
                    .unwrap()
                    .counts
            };
            assert_eq!(
                run(t, &starts),
                run(t.mirrored(), &mirrored_starts),
                "{law} {t}"
            );
        }
    }
}

#[test]
fn gains_are_normalised_to_a_unit_slowest_rate() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let target_image = task.rig.project(&task.target);
    let plant_jacobian = task.rig.jacobian(&task.target);
    for law in KimLaw::ALL {
        let controller =
            KimController::new(law, Believed::assume_exact(task.rig), target_image).unwrap();
        let rate = slowest_decay_rate(&controller.closed_loop_jacobian(&plant_jacobian));
        assert!((rate - 1.0).abs() < 1e-9, "{law}: slowest rate {rate}");
    }
    // Global Newton's linearisation is -k I, so k = 1; local Newton's is
    // -(k/Z) I with Z = 2.5 m, so k = 2.5.
    assert!((nominal_gain(&task, KimLaw::GlobalNewton).unwrap() - 1.0).abs() < 1e-9);
    assert!((nominal_gain(&task, KimLaw::LocalNewton).unwrap() - 2.5).abs() < 1e-9);
}

#[test]
fn every_law_points_towards_the_target_in_the_ideal_case() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let target_image = task.rig.project(&task.target);
    for law in KimLaw::ALL {
        let controller =
            KimController::new(law, Believed::assume_exact(task.rig), target_image).unwrap();
        for start in task.sample_starts(200, 3) {
            let image = task.rig.project(&start);
            let velocity = controller.command(&image).unwrap();
            assert!(
                velocity.dot(&(task.target - start)) > 0.0,
                "{law} at {start}"
            );
            // The fast path of the global laws equals M(θ) θₑ.
            let through_matrix = controller.gain_matrix(&image).unwrap() * (target_image - image);
            assert!((velocity - through_matrix).norm() < 1e-9 * velocity.norm());
        }
    }
}

fn counts_for(
    task: &StereoSetup,
    law: KimLaw,
    errors: &[Miscalibration; 2],
    points: &[Point3<f64>],
    early_exit: bool,
) -> Counts {
    let believed = believed_rig(&task.rig, errors).unwrap();
    run_case(
        task,
        law,
        believed,
        &PointPlant::default(),
        points,
        early_exit,
    )
    .unwrap()
    .counts
}

fn rotations(t: &str, angle_deg: f64) -> [Miscalibration; 2] {
    t.parse::<MiscalibrationType>()
        .unwrap()
        .miscalibrations(angle_deg.to_radians())
}

#[test]
fn the_ideal_rig_converges_everywhere_for_all_four_laws() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let starts = task.sample_starts(300, 11);
    for law in KimLaw::ALL {
        let counts = counts_for(&task, law, &rotations("+x/+x", 0.0), &starts, true);
        assert_eq!(counts.converged, 300, "{law}: {counts:?}");
    }
}

#[test]
fn local_laws_are_immune_to_errors_of_the_camera_centres() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let target_image = task.rig.project(&task.target);
    let offsets = [
        Miscalibration::Translation {
            offset_in_world_m: [0.2, -0.1, 0.15],
        },
        Miscalibration::Translation {
            offset_in_world_m: [-0.12, 0.18, -0.05],
        },
    ];
    let ideal = Believed::assume_exact(task.rig);
    let shifted = believed_rig(&task.rig, &offsets).unwrap();
    for law in [KimLaw::LocalNewton, KimLaw::LocalGradient] {
        let gain = nominal_gain(&task, law).unwrap();
        let exact = KimController::with_gain(law, ideal, target_image, gain).unwrap();
        let wrong = KimController::with_gain(law, shifted, target_image, gain).unwrap();
        // A(θ_d) does not depend on the centres: the commands are the same.
        for start in task.sample_starts(100, 4) {
            let image = task.rig.project(&start);
            assert_eq!(
                exact.command(&image).unwrap(),
                wrong.command(&image).unwrap()
            );
        }
        let starts = task.sample_starts(300, 12);
        assert_eq!(
            counts_for(&task, law, &offsets, &starts, true).converged,
            300,
            "{law}"
        );
    }
    // The global laws do feel the offsets: their triangulation moves.
    let gain = nominal_gain(&task, KimLaw::GlobalNewton).unwrap();
    let wrong =
        KimController::with_gain(KimLaw::GlobalNewton, shifted, target_image, gain).unwrap();
    let exact = KimController::with_gain(KimLaw::GlobalNewton, ideal, target_image, gain).unwrap();
    let image = task.rig.project(&Point3::new(0.3, 2.0, 0.2));
    assert!((exact.command(&image).unwrap() - wrong.command(&image).unwrap()).norm() > 1e-3);
}

#[test]
fn rotations_small_angles_converge_and_local_newton_outlasts_global_newton() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let starts = task.sample_starts(200, 21);
    // At 4° every law converges from every start, for every type.
    for t in MiscalibrationType::representatives() {
        for law in KimLaw::ALL {
            let counts = counts_for(
                &task,
                law,
                &t.miscalibrations(4f64.to_radians()),
                &starts,
                true,
            );
            assert_eq!(counts.converged, 200, "{law} {t} at 4°: {counts:?}");
        }
    }
    // Both believed cameras rotated outward by 10° (the case of Fig. 4):
    // local Newton still converges from every start, global Newton loses
    // more than a tenth of them (it lost 16 % in the 1000-point sweep).
    let local = counts_for(
        &task,
        KimLaw::LocalNewton,
        &rotations("-y/+y", 10.0),
        &starts,
        true,
    );
    let global = counts_for(
        &task,
        KimLaw::GlobalNewton,
        &rotations("-y/+y", 10.0),
        &starts,
        true,
    );
    assert_eq!(local.converged, 200, "{local:?}");
    assert!(global.converged <= 180, "{global:?}");
}

#[test]
fn results_do_not_depend_on_the_focal_length() {
    let starts = StereoSetup::kim_section_v(800.0)
        .unwrap()
        .sample_starts(100, 8);
    for (t, angle) in [("-y/+y", 10.0), ("+x/+y", 16.0), ("-y/+z", 20.0)] {
        for law in KimLaw::ALL {
            let counts: Vec<Counts> = [400.0, 800.0, 1600.0]
                .into_iter()
                .map(|focal| {
                    let task = StereoSetup::kim_section_v(focal).unwrap();
                    counts_for(&task, law, &rotations(t, angle), &starts, true)
                })
                .collect();
            assert!(
                counts
                    .windows(2)
                    .all(|w| w[0].converged.abs_diff(w[1].converged) <= 1),
                "{law} {t} {angle}°: {counts:?}"
            );
        }
    }
}

#[test]
fn early_exit_gives_the_counts_of_full_integration() {
    // The cases include the ones where a continuous-time certificate went
    // wrong (global gradient under +x/-x and +x/+y: the loop is stable but
    // too fast for RK4 at dt = 0.02 s), on the sweep's own start points.
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let starts = task.sample_starts(100, 1);
    for (t, angle) in [
        ("-y/+y", 8.0),
        ("-y/+y", 10.0),
        ("+x/-x", 22.0),
        ("+x/-x", 30.0),
        ("+x/+y", 18.0),
        ("-y/+z", 24.0),
    ] {
        for law in KimLaw::ALL {
            let fast = counts_for(&task, law, &rotations(t, angle), &starts, true);
            let full = counts_for(&task, law, &rotations(t, angle), &starts, false);
            assert_eq!(
                fast.converged, full.converged,
                "{law} {t} {angle}°: {fast:?} vs {full:?}"
            );
        }
    }
}

#[test]
fn the_speed_limit_caps_the_commanded_speed() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let controller = KimController::new(
        KimLaw::GlobalNewton,
        Believed::assume_exact(task.rig),
        task.rig.project(&task.target),
    )
    .unwrap();
    // From 1 m away at 0.1 m/s the point cannot arrive within 5 s.
    let start = task.target + Vector3::new(0.0, 1.0, 0.0);
    let slow = PointPlant {
        t_max_s: 5.0,
        vmax_m_s: Some(0.1),
        ..PointPlant::default()
    };
    let outcome = simulate(&task, &controller, &slow, &EarlyExit::none(), start);
    assert!(!outcome.converged(), "{outcome:?}");
    let fast = PointPlant {
        t_max_s: 15.0,
        ..PointPlant::default()
    };
    assert!(simulate(&task, &controller, &fast, &EarlyExit::none(), start).converged());
}

#[test]
fn a_point_behind_a_camera_fails_at_once() {
    let task = StereoSetup::kim_section_v(800.0).unwrap();
    let controller = KimController::new(
        KimLaw::LocalNewton,
        Believed::assume_exact(task.rig),
        task.rig.project(&task.target),
    )
    .unwrap();
    let behind = Point3::new(0.0, -0.5, 0.0);
    let outcome = simulate(
        &task,
        &controller,
        &PointPlant::default(),
        &EarlyExit::none(),
        behind,
    );
    assert!(
        matches!(outcome, servocell::experiment::stereo::StereoOutcome::LeftView { time_s } if time_s == 0.0)
    );
}
