//! Geometry on the real calibrated camera ring of Middlebury templeSparseRing (16 views,
//! `P = K[R t]`): conventions, triangulation and relative pose against the published poses.

mod common;

use common::*;
use markerless_geom::robust::{ransac, ImageUnits, RansacOptions, RelativePoseEstimator};
use markerless_geom::triangulate::triangulate_multiview;
use markerless_geom::*;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};

const PAR: &str = "middlebury_mview/templeSparseRing/templeSR_par.txt";
/// Published tight bounding box of the temple (metres).
const BOX_MIN: [f64; 3] = [-0.073568, 0.021728, -0.012445];
const BOX_MAX: [f64; 3] = [0.028855, 0.181892, 0.062736];

/// (camera, cam_from_world) per view.
fn views() -> Vec<(Camera, Se3)> {
    let text = std::fs::read_to_string(shared_data(PAR)).unwrap();
    let mut lines = text.lines();
    let n: usize = lines.next().unwrap().trim().parse().unwrap();
    let views: Vec<_> = lines
        .take(n)
        .map(|line| {
            let v: Vec<f64> = line.split_whitespace().skip(1).map(|s| s.parse().unwrap()).collect();
            let camera = Camera::pinhole(640, 480, v[0], v[4], v[2], v[5]).unwrap();
            let r = Matrix3::from_row_slice(&v[9..18]);
            let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            (camera, Se3::new(rotation, Vector3::new(v[18], v[19], v[20])))
        })
        .collect();
    assert_eq!(views.len(), 16);
    views
}

fn box_point(r: &mut rand_chacha::ChaCha8Rng) -> Vector3<f64> {
    Vector3::from_fn(|i, _| uniform(r, BOX_MIN[i], BOX_MAX[i]))
}

#[test]
fn published_poses_follow_our_conventions() {
    let views = views();
    let centre = Vector3::from_fn(|i, _| 0.5 * (BOX_MIN[i] + BOX_MAX[i]));
    for (k, (camera, pose)) in views.iter().enumerate() {
        // x_cam = R X + t: the object is in front and images inside the frame.
        let px = camera.project(&pose.act(&centre)).expect("object in front of every camera");
        assert!(camera.contains(&px), "view {k}: box centre at {px}");
        // C = −Rᵀ t: the ring is about 0.6 m from the object.
        let d = (pose.centre() - centre).norm();
        assert!((0.4..0.8).contains(&d), "view {k}: distance {d} m");
    }
    let px = views[0].0.project(&views[0].1.act(&centre)).unwrap();
    assert!((px - Vector2::new(360.0, 247.0)).norm() < 5.0, "README sanity value, got {px}");
}

#[test]
fn triangulation_with_the_real_ring_is_submillimetre() {
    let views = views();
    let mut r = rng(60);
    let poses: Vec<Se3> = views.iter().map(|(_, p)| *p).collect();
    let mut worst: f64 = 0.0;
    for _ in 0..50 {
        let x = box_point(&mut r);
        let bearings: Vec<_> = views
            .iter()
            .map(|(cam, pose)| {
                cam.unproject(&(cam.project(&pose.act(&x)).unwrap() + gauss2(&mut r) * 0.5)).unwrap()
            })
            .collect();
        worst = worst.max((triangulate_multiview(&poses, &bearings).unwrap() - x).norm());
    }
    assert!(worst < 1e-3, "worst triangulation error {worst} m for 0.5 px noise");
}

#[test]
fn relative_pose_between_real_neighbours_matches_the_published_one() {
    let views = views();
    let mut r = rng(61);
    let ((cam1, pose1), (_, pose2)) = (&views[0], &views[1]);
    let (mut b1, mut b2) = (Vec::new(), Vec::new());
    for _ in 0..150 {
        let x = box_point(&mut r);
        for (pose, out) in [(pose1, &mut b1), (pose2, &mut b2)] {
            out.push(cam1.unproject(&(cam1.project(&pose.act(&x)).unwrap() + gauss2(&mut r) * 0.5)).unwrap());
        }
    }
    let units = ImageUnits { focal_px: 1520.4, width_px: 640.0, height_px: 480.0 };
    let est = RelativePoseEstimator::new(&b1, &b2, units).unwrap();
    let res = ransac(&est, &RansacOptions { threshold: 2.0, seed: 1, ..Default::default() }).unwrap();
    let truth = *pose2 * pose1.inverse();
    let rot = rotation_distance(&res.model.pose.rotation, &truth.rotation).to_degrees();
    let dir = angle_between(&res.model.pose.translation, &truth.translation).to_degrees();
    // The object spans ~10° of view, so rotation and translation trade off; compare with the
    // maximum-likelihood pose started from the truth (all correspondences are inliers here).
    let oracle = two_view::refine_relative_pose(&truth, &b1, &b2, 30).unwrap();
    let oracle_rot = rotation_distance(&oracle.rotation, &truth.rotation).to_degrees();
    let oracle_dir = angle_between(&oracle.translation, &truth.translation).to_degrees();
    assert!(res.inliers.len() >= 145, "inliers {}", res.inliers.len());
    assert!(
        rot < 1.5 * oracle_rot + 0.05 && dir < 1.5 * oracle_dir + 0.5,
        "rotation {rot}° (ML {oracle_rot}°), translation direction {dir}° (ML {oracle_dir}°)"
    );
    // Scale-free check with Umeyama: aligning the ring's centres to a scaled copy is exact.
    let centres: Vec<_> = views.iter().map(|(_, p)| p.centre()).collect();
    let s = Sim3::new(rotation_by(&mut r, 1.0), gauss3(&mut r), 3.0);
    let moved: Vec<_> = centres.iter().map(|c| s.act(c)).collect();
    let fit = umeyama(&centres, &moved, true).unwrap();
    assert!((fit.scale - 3.0).abs() < 1e-9 && rotation_distance(&fit.rotation, &s.rotation) < 1e-9);
}
