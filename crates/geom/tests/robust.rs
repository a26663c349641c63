//! RANSAC/MSAC/LO-RANSAC and AC-RANSAC with every estimator, on data with known inliers.

mod common;

use common::*;
use markerless_geom::robust::*;
use markerless_geom::*;
use nalgebra::{Matrix3, Vector2, Vector3};
use rand_chacha::ChaCha8Rng;

const F: f64 = 500.0;
const UNITS: ImageUnits = ImageUnits { focal_px: F, width_px: 640.0, height_px: 480.0 };

fn k() -> Matrix3<f64> {
    Matrix3::new(F, 0.0, 320.0, 0.0, F, 240.0, 0.0, 0.0, 1.0)
}

/// Adds 1 px noise to a bearing (through the normalized image plane).
fn noisy_bearing(r: &mut ChaCha8Rng, p: &Vector3<f64>) -> Vector3<f64> {
    let n = Vector2::new(p.x / p.z, p.y / p.z) + gauss2(r) / F;
    Vector3::new(n.x, n.y, 1.0).normalize()
}

fn random_bearing(r: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(uniform(r, -0.6, 0.6), uniform(r, -0.45, 0.45), 1.0).normalize()
}

/// Precision and recall of the found inliers against the truth mask.
fn precision_recall(found: &[usize], truth: &[bool]) -> (f64, f64) {
    let tp = found.iter().filter(|&&i| truth[i]).count() as f64;
    (tp / found.len().max(1) as f64, tp / truth.iter().filter(|&&t| t).count() as f64)
}

struct AbsProblem {
    pose: Se3,
    bearings: Vec<Vector3<f64>>,
    points: Vec<Vector3<f64>>,
    inlier: Vec<bool>,
}

fn absolute_problem(r: &mut ChaCha8Rng, n: usize, outlier_ratio: f64) -> AbsProblem {
    let pose = looking_at_origin(r, 6.0);
    let points = ball_points(r, n, 2.0);
    let inlier: Vec<bool> = (0..n).map(|i| (i as f64) >= outlier_ratio * n as f64).collect();
    let bearings = points
        .iter()
        .zip(&inlier)
        .map(|(x, &ok)| if ok { noisy_bearing(r, &pose.act(x)) } else { random_bearing(r) })
        .collect();
    AbsProblem { pose, bearings, points, inlier }
}

#[test]
fn lo_msac_absolute_pose_at_10_50_80_percent_outliers() {
    let mut r = rng(50);
    for outliers in [0.1, 0.5, 0.8] {
        let p = absolute_problem(&mut r, 300, outliers);
        let est = AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap();
        let res = ransac(&est, &RansacOptions { threshold: 3.0, seed: 7, ..Default::default() }).unwrap();
        let rot = rotation_distance(&res.model.rotation, &p.pose.rotation);
        let (precision, recall) = precision_recall(&res.inliers, &p.inlier);
        // Oracle: the least-squares pose on the true inliers, started from the truth.
        let true_idx: Vec<usize> = (0..p.points.len()).filter(|&i| p.inlier[i]).collect();
        let pick = |v: &[Vector3<f64>]| true_idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
        let oracle = absolute_pose::refine_pose(&p.pose, &pick(&p.bearings), &pick(&p.points), 20).unwrap();
        let oracle_rot = rotation_distance(&oracle.rotation, &p.pose.rotation);
        assert!(rot < 1.5 * oracle_rot + 2e-4, "{outliers}: rot {rot} vs oracle {oracle_rot}");
        assert!(precision > 0.95 && recall > 0.95, "{outliers}: precision {precision} recall {recall}");
        assert_eq!(res.threshold, 3.0);
        assert!(res.stats.iterations < 10_000 && res.stats.models >= res.stats.iterations / 2);
    }
}

#[test]
fn ransac_is_deterministic_per_seed_and_plain_counting_works() {
    let mut r = rng(51);
    let p = absolute_problem(&mut r, 200, 0.5);
    let est = AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap();
    let options = RansacOptions {
        threshold: 3.0,
        seed: 11,
        scoring: Scoring::InlierCount,
        local_optimization: false,
        ..Default::default()
    };
    let a = ransac(&est, &options).unwrap();
    let b = ransac(&est, &options).unwrap();
    assert_eq!(a, b);
    assert!(rotation_distance(&a.model.rotation, &p.pose.rotation) < 5e-3);
    assert!(precision_recall(&a.inliers, &p.inlier).1 > 0.9);
}

#[test]
fn ac_ransac_absolute_pose_finds_an_adaptive_threshold() {
    let mut r = rng(52);
    for outliers in [0.1, 0.5] {
        let p = absolute_problem(&mut r, 300, outliers);
        let est = AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap();
        let res = ac_ransac(&est, &AcRansacOptions { seed: 3, ..Default::default() }).unwrap();
        let rot = rotation_distance(&res.model.rotation, &p.pose.rotation);
        let (precision, recall) = precision_recall(&res.inliers, &p.inlier);
        // 1 px Gaussian noise: the a contrario threshold lands at a few pixels.
        assert!(res.threshold > 1.0 && res.threshold < 10.0, "{outliers}: threshold {} px", res.threshold);
        assert!(rot < 3e-3 && precision > 0.9 && recall > 0.9, "{outliers}: {rot} {precision} {recall}");
        assert!(res.stats.score < 0.0);
    }
}

#[test]
fn relative_pose_with_outliers_ransac_and_ac_ransac() {
    let mut r = rng(53);
    let rel = Se3::new(rotation_by(&mut r, 0.2), Vector3::new(1.0, 0.2, 0.1).normalize());
    let n = 300;
    let (mut b1, mut b2, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..n {
        let x =
            Vector3::new(uniform(&mut r, -3.0, 3.0), uniform(&mut r, -2.0, 2.0), uniform(&mut r, 4.0, 10.0));
        let inlier = i >= n / 2;
        b1.push(noisy_bearing(&mut r, &x));
        b2.push(if inlier { noisy_bearing(&mut r, &rel.act(&x)) } else { random_bearing(&mut r) });
        truth.push(inlier);
    }
    let est = RelativePoseEstimator::new(&b1, &b2, UNITS).unwrap();
    let res = ransac(&est, &RansacOptions { threshold: 2.0, seed: 5, ..Default::default() }).unwrap();
    let rot = rotation_distance(&res.model.pose.rotation, &rel.rotation);
    let dir = angle_between(&res.model.pose.translation, &rel.translation);
    let (precision, recall) = precision_recall(&res.inliers, &truth);
    let true_idx: Vec<usize> = (0..n).filter(|&i| truth[i]).collect();
    let pick = |v: &[Vector3<f64>]| true_idx.iter().map(|&i| v[i]).collect::<Vec<_>>();
    let oracle = two_view::refine_relative_pose(&rel, &pick(&b1), &pick(&b2), 20).unwrap();
    let oracle_rot = rotation_distance(&oracle.rotation, &rel.rotation);
    let oracle_dir = angle_between(&oracle.translation, &rel.translation);
    let cost = |pose: &Se3, idx: &[usize]| {
        let e =
            markerless_geom::lie::hat(&pose.translation) * pose.rotation.to_rotation_matrix().into_inner();
        idx.iter().map(|&i| two_view::spherical_sampson(&e, &b1[i], &b2[i]).powi(2)).sum::<f64>()
    };
    // Converged: on its own inliers the result is at least as good as the oracle pose.
    assert!(cost(&res.model.pose, &res.inliers) <= cost(&oracle, &res.inliers) * (1.0 + 1e-6));
    // A few outliers near their epipolar lines pass the threshold and bias the fit slightly.
    assert!(
        rot < 2.0 * oracle_rot + 3e-3 && dir < 3.0 * oracle_dir + 2e-2,
        "rot {rot} ({oracle_rot}) dir {dir} ({oracle_dir})"
    );
    assert!(precision > 0.9 && recall > 0.9, "{precision} {recall}");
    let ac = ac_ransac(&est, &AcRansacOptions { seed: 5, ..Default::default() }).unwrap();
    assert!(rotation_distance(&ac.model.pose.rotation, &rel.rotation) < 2.0 * oracle_rot + 3e-3);
    assert!(ac.threshold > 0.5 && ac.threshold < 10.0, "threshold {}", ac.threshold);
}

#[test]
fn cheirality_makes_pairs_behind_the_cameras_outliers() {
    let rel = Se3::new(rotation_by(&mut rng(55), 0.2), Vector3::new(1.0, 0.0, 0.2).normalize());
    let x = Vector3::new(0.3, -0.2, 5.0);
    let (front1, front2) = (x.normalize(), rel.act(&x).normalize());
    // The mirrored pair satisfies the same epipolar constraint but lies behind both cameras.
    let b1 = [front1, -front1, Vector3::z(), Vector3::x(), Vector3::y()];
    let b2 = [front2, -front2, Vector3::z(), Vector3::x(), Vector3::y()];
    let plain = RelativePoseEstimator::new(&b1, &b2, UNITS).unwrap();
    let posed = RelativePoseEstimator::new(&b1, &b2, UNITS).unwrap().with_cheirality();
    let model = EssentialPose::from(rel);
    assert!(plain.residual(&model, 0) < 1e-18 && plain.residual(&model, 1) < 1e-18);
    assert_eq!(posed.residual(&model, 0), plain.residual(&model, 0));
    assert_eq!(posed.residual(&model, 1), f64::INFINITY);
    assert!(posed.residual_within(&model, 0, 1.0).is_some());
    assert_eq!(posed.residual_within(&model, 1, 1.0), None);
}

#[test]
fn capped_relative_pose_ransac_at_75_percent_outliers() {
    let mut r = rng(56);
    let rel = Se3::new(rotation_by(&mut r, 0.3), Vector3::new(0.3, 1.0, -0.2).normalize());
    let n = 200;
    let (mut b1, mut b2) = (Vec::new(), Vec::new());
    for i in 0..n {
        let x =
            Vector3::new(uniform(&mut r, -2.0, 2.0), uniform(&mut r, -1.5, 1.5), uniform(&mut r, 3.0, 8.0));
        b1.push(noisy_bearing(&mut r, &x));
        b2.push(if i >= 3 * n / 4 { noisy_bearing(&mut r, &rel.act(&x)) } else { random_bearing(&mut r) });
    }
    let est = RelativePoseEstimator::new(&b1, &b2, UNITS).unwrap().with_cheirality();
    // 3000 iterations draw about three all-inlier samples: the cap, not the confidence, stops.
    let options = RansacOptions { threshold: 2.0, max_iterations: 3000, seed: 1, ..Default::default() };
    let res = ransac(&est, &options).unwrap();
    assert_eq!(res.stats.iterations, 3000);
    let rot = rotation_distance(&res.model.pose.rotation, &rel.rotation).to_degrees();
    let dir = angle_between(&res.model.pose.translation, &rel.translation).to_degrees();
    assert!(rot < 1.0 && dir < 3.0, "rotation {rot}°, translation direction {dir}°");
    for &i in &res.inliers {
        let point = triangulate::triangulate_midpoint(&Se3::identity(), &b1[i], &res.model.pose, &b2[i]);
        assert!(point.is_ok(), "inlier {i} triangulates behind a camera");
    }
}

#[test]
fn homography_and_fundamental_with_outliers() {
    let mut r = rng(54);
    let rel = Se3::new(rotation_by(&mut r, 0.15), Vector3::new(0.6, 0.1, 0.1));
    let project = |p: &Vector3<f64>| (k() * (p / p.z)).xy();
    let n = 200;
    // Plane z = 6 for the homography; a 3D cloud for F.
    let (mut x1h, mut x2h, mut x1f, mut x2f, mut truth) = (vec![], vec![], vec![], vec![], vec![]);
    for i in 0..n {
        let inlier = i >= n / 2;
        let plane = Vector3::new(uniform(&mut r, -3.0, 3.0), uniform(&mut r, -2.0, 2.0), 6.0);
        let cloud =
            Vector3::new(uniform(&mut r, -3.0, 3.0), uniform(&mut r, -2.0, 2.0), uniform(&mut r, 4.0, 10.0));
        let outlier_px = Vector2::new(uniform(&mut r, 0.0, 640.0), uniform(&mut r, 0.0, 480.0));
        x1h.push(project(&plane) + gauss2(&mut r));
        x2h.push(if inlier { project(&rel.act(&plane)) + gauss2(&mut r) } else { outlier_px });
        x1f.push(project(&cloud) + gauss2(&mut r));
        x2f.push(if inlier { project(&rel.act(&cloud)) + gauss2(&mut r) } else { outlier_px });
        truth.push(inlier);
    }
    let h_est = HomographyEstimator::new(&x1h, &x2h, UNITS).unwrap();
    let h = ransac(&h_est, &RansacOptions { threshold: 4.0, seed: 1, ..Default::default() }).unwrap();
    let (precision, recall) = precision_recall(&h.inliers, &truth);
    assert!(precision > 0.95 && recall > 0.9, "H: {precision} {recall}");
    let h_ac = ac_ransac(&h_est, &AcRansacOptions { seed: 1, ..Default::default() }).unwrap();
    assert!(precision_recall(&h_ac.inliers, &truth).0 > 0.95 && h_ac.threshold < 10.0);
    let f_est = FundamentalEstimator::new(&x1f, &x2f, UNITS).unwrap();
    let f = ransac(&f_est, &RansacOptions { threshold: 2.0, seed: 2, ..Default::default() }).unwrap();
    let (precision, recall) = precision_recall(&f.inliers, &truth);
    // Random outliers can fall near their epipolar line by chance; precision stays high.
    assert!(precision > 0.9 && recall > 0.9, "F: {precision} {recall}");
    let f_ac = ac_ransac(&f_est, &AcRansacOptions { seed: 2, ..Default::default() }).unwrap();
    assert!(precision_recall(&f_ac.inliers, &truth).1 > 0.85);
}

#[test]
fn robust_estimation_rejects_bad_input() {
    let mut r = rng(55);
    let p = absolute_problem(&mut r, 50, 0.0);
    let est = AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap();
    for bad in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            ransac(&est, &RansacOptions { threshold: bad, ..Default::default() }),
            Err(GeomError::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        ransac(&est, &RansacOptions { confidence: 1.0, ..Default::default() }),
        Err(GeomError::InvalidParameter { .. })
    ));
    assert!(matches!(
        AbsolutePoseEstimator::new(&p.bearings[..2], &p.points[..2], UNITS),
        Err(GeomError::TooFewPoints { .. })
    ));
    let bad_units = ImageUnits { focal_px: 0.0, ..UNITS };
    assert!(AbsolutePoseEstimator::new(&p.bearings, &p.points, bad_units).is_err());
    // Pure noise: no meaningful model.
    let bearings: Vec<_> = (0..100).map(|_| random_bearing(&mut r)).collect();
    let points = ball_points(&mut r, 100, 2.0);
    let noise = AbsolutePoseEstimator::new(&bearings, &points, UNITS).unwrap();
    assert!(matches!(ac_ransac(&noise, &AcRansacOptions::default()), Err(GeomError::NoSolution { .. })));
}

#[test]
fn a_minimum_inlier_count_bounds_the_iterations_and_still_finds_such_a_model() {
    // 40 data of which 20 fit a pose: with 15 inliers required, the budget is the one for a
    // 15/40 inlier ratio (log(1 − 0.999) / log(1 − (15/40)³) ≈ 128 samples), far below the cap,
    // and the planted model is found.
    let mut r = rng(52);
    let p = absolute_problem(&mut r, 40, 0.5);
    let est = AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap();
    let options = RansacOptions { threshold: 3.0, confidence: 0.999, seed: 4, ..Default::default() };
    let bounded = ransac(&est, &RansacOptions { min_inliers: 15, ..options.clone() }).unwrap();
    assert!(bounded.stats.iterations <= 128, "{} iterations", bounded.stats.iterations);
    assert!(precision_recall(&bounded.inliers, &p.inlier).1 > 0.9);
    assert!(rotation_distance(&bounded.model.rotation, &p.pose.rotation) < 1e-2);
    // Pure outliers: without the bound RANSAC draws the whole cap, with it the same budget.
    let noise: Vec<Vector3<f64>> = (0..40).map(|_| random_bearing(&mut r)).collect();
    let est = AbsolutePoseEstimator::new(&noise, &p.points, UNITS).unwrap();
    let capped = RansacOptions { max_iterations: 2_000, ..options };
    assert_eq!(ransac(&est, &capped).unwrap().stats.iterations, 2_000);
    let bounded = ransac(&est, &RansacOptions { min_inliers: 15, ..capped }).unwrap();
    assert!(bounded.stats.iterations <= 128, "{} iterations", bounded.stats.iterations);
}

#[test]
fn plane_from_a_table_top_with_clutter_and_noise() {
    let mut r = rng(11);
    let normal = Vector3::new(0.05, -0.03, 1.0).normalize();
    let (u, v) =
        (normal.cross(&Vector3::x()).normalize(), normal.cross(&normal.cross(&Vector3::x()).normalize()));
    let (mut points, mut inlier) = (Vec::new(), Vec::new());
    for i in 0..600 {
        let on = i % 5 != 0 && i % 5 != 1; // 40 % clutter
        let p = if on {
            normal * 0.75
                + u * uniform(&mut r, -0.8, 0.8)
                + v * uniform(&mut r, -0.45, 0.45)
                + normal * 0.002 * gauss2(&mut r).x
        } else {
            Vector3::new(uniform(&mut r, -2.0, 2.0), uniform(&mut r, -2.0, 2.0), uniform(&mut r, 0.0, 2.0))
        };
        points.push(nalgebra::Point3::from(p));
        inlier.push(on);
    }
    let est = PlaneEstimator::new(&points).unwrap();
    let found =
        ransac(&est, &RansacOptions { threshold: 0.006, seed: 3, ..RansacOptions::default() }).unwrap();
    let plane = found.model.facing(&nalgebra::Point3::new(0.0, 0.0, 5.0));
    assert!(
        plane.normal.angle(&normal).to_degrees() < 0.1,
        "normal off by {:.3}°",
        plane.normal.angle(&normal).to_degrees()
    );
    assert!((plane.d - 0.75).abs() < 5e-4, "offset {}", plane.d);
    let (precision, recall) = precision_recall(&found.inliers, &inlier);
    assert!(precision > 0.98 && recall > 0.97, "precision {precision} recall {recall}");
    let two = [points[0], points[2]];
    assert!(PlaneEstimator::new(&two).is_err());
    let mut bad = points.clone();
    bad[4].x = f64::NAN;
    assert!(PlaneEstimator::new(&bad).is_err());
}

#[test]
fn a_normal_cone_finds_the_floor_beside_a_larger_wall() {
    let mut r = rng(12);
    let floor_normal = Vector3::new(0.04, 0.02, 1.0).normalize();
    let mut points = Vec::new();
    // 300 points on a tilted floor through the origin, 500 on the wall x = 3.
    for _ in 0..300 {
        let (a, b) = (uniform(&mut r, -3.0, 3.0), uniform(&mut r, -3.0, 3.0));
        let z = -(floor_normal.x * a + floor_normal.y * b) / floor_normal.z + 0.003 * gauss2(&mut r).x;
        points.push(nalgebra::Point3::new(a, b, z));
    }
    for _ in 0..500 {
        let (y, z) = (uniform(&mut r, -3.0, 3.0), uniform(&mut r, 0.0, 3.0));
        points.push(nalgebra::Point3::new(3.0 + 0.003 * gauss2(&mut r).x, y, z));
    }
    let options = RansacOptions { threshold: 0.01, seed: 5, ..RansacOptions::default() };
    let free = ransac(&PlaneEstimator::new(&points).unwrap(), &options).unwrap();
    assert!(free.model.normal.x.abs() > 0.99, "without the cone the wall wins: {:?}", free.model.normal);
    let level = PlaneEstimator::new(&points).unwrap().with_normal_within(&Vector3::z(), 10f64.to_radians());
    let floor = ransac(&level.unwrap(), &options).unwrap();
    let angle = floor.model.normal.angle(&floor_normal).min(floor.model.normal.angle(&-floor_normal));
    assert!(angle.to_degrees() < 0.2, "floor normal off by {:.3}°", angle.to_degrees());
    // The wall's foot (within 1 cm of the floor) may join; the floor must be nearly whole.
    let on_floor = floor.inliers.iter().filter(|&&i| i < 300).count();
    assert!(on_floor > 290 && floor.inliers.len() - on_floor < 10, "{on_floor} of {}", floor.inliers.len());
    for bad in [(Vector3::zeros(), 0.1), (Vector3::z(), -0.1), (Vector3::z(), 2.0)] {
        assert!(PlaneEstimator::new(&points).unwrap().with_normal_within(&bad.0, bad.1).is_err());
    }
}

#[test]
fn triangulation_ransac_drops_wrong_detections() {
    let mut r = rng(13);
    let x = Vector3::new(0.3, -0.2, 0.1);
    let mut poses = Vec::new();
    let mut bearings = Vec::new();
    let mut truth = Vec::new();
    for v in 0..12 {
        let pose = looking_at_origin(&mut r, 4.0);
        // Every third view also sees a wrong blob; two views see only a wrong one.
        if v % 3 == 0 {
            poses.push(pose);
            bearings.push(random_bearing(&mut r));
            truth.push(false);
        }
        if v < 10 {
            poses.push(pose);
            bearings.push(noisy_bearing(&mut r, &pose.act(&x)));
            truth.push(true);
        }
    }
    let est = TriangulationEstimator::new(&poses, &bearings, UNITS, 2f64.to_radians()).unwrap();
    let found = ransac(&est, &RansacOptions { threshold: 3.0, seed: 1, ..RansacOptions::default() }).unwrap();
    // 1 px at 500 px focal is 8 mm at 4 m in each of ten views.
    assert!((found.model - x).norm() < 6e-3, "{:?}", found.model);
    assert_eq!(precision_recall(&found.inliers, &truth), (1.0, 1.0));
    // Rays of one view never meet at an angle: such a sample gives no point.
    let same = [poses[0], poses[0]];
    let est = TriangulationEstimator::new(&same, &bearings[..2], UNITS, 0.0).unwrap();
    assert!(ransac(&est, &RansacOptions::default()).is_err());
    assert!(TriangulationEstimator::new(&poses, &bearings, UNITS, -1.0).is_err());
    assert!(TriangulationEstimator::new(&poses[..3], &bearings, UNITS, 0.0).is_err());
}

#[test]
fn rays_of_posed_views_score_and_refit_beside_the_points() {
    use markerless_geom::absolute_pose::Ray;
    let mut r = rng(14);
    // Six landmarks (two wrong) sample the poses; 60 rays (ten wrong) score and refit them too.
    let p = absolute_problem(&mut r, 6, 0.34);
    let mut ray_bearings = Vec::new();
    let mut rays = Vec::new();
    let mut ray_inlier = Vec::new();
    for k in 0..60 {
        let other = looking_at_origin(&mut r, 6.0);
        let x = ball_points(&mut r, 1, 2.0)[0];
        let seen_here =
            if k % 6 == 0 { random_bearing(&mut r) } else { noisy_bearing(&mut r, &p.pose.act(&x)) };
        ray_bearings.push(seen_here);
        rays.push(Ray::of_bearing(&other, &other.act(&x)));
        ray_inlier.push(k % 6 != 0);
    }
    let est =
        AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS).unwrap().with_rays(&ray_bearings, &rays);
    let est = est.unwrap();
    assert_eq!((est.num_data(), est.sample_pool()), (66, 6));
    let options =
        RansacOptions { threshold: 3.0, scoring: Scoring::InlierCount, seed: 2, ..RansacOptions::default() };
    let found = ransac(&est, &options).unwrap();
    let truth: Vec<bool> = p.inlier.iter().chain(&ray_inlier).copied().collect();
    let (precision, recall) = precision_recall(&found.inliers, &truth);
    assert!(precision == 1.0 && recall > 0.95, "precision {precision} recall {recall}");
    assert!(rotation_distance(&found.model.rotation, &p.pose.rotation).to_degrees() < 0.2);
    assert!((found.model.centre() - p.pose.centre()).norm() < 0.05);
    assert!(AbsolutePoseEstimator::new(&p.bearings, &p.points, UNITS)
        .unwrap()
        .with_rays(&ray_bearings[1..], &rays)
        .is_err());
}
