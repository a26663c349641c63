//! Geometric verification on real image pairs with exactly known geometry: neighbouring views of
//! the calibrated Middlebury temple ring (true F and relative pose from the published cameras),
//! and OpenCV's graf1→graf3 planar pair (published homography).

mod common;

use common::*;
use markerless_features::*;
use markerless_geom::rotation_distance;
use markerless_geom::two_view::{homography_transfer_error, sampson_error};
use nalgebra::{Matrix3, Vector2};

fn pixels(f: &SiftFeatures, idx: impl Iterator<Item = usize>) -> Vec<Vector2<f64>> {
    idx.map(|i| Vector2::new(f.keypoints[i].x as f64, f.keypoints[i].y as f64)).collect()
}

fn putative(a: &SiftFeatures, b: &SiftFeatures) -> (Vec<Vector2<f64>>, Vec<Vector2<f64>>) {
    let m = match_float(&a.descriptors, &b.descriptors, SIFT_DIM, &MatchParams::default()).unwrap();
    (pixels(a, m.iter().map(|m| m.query)), pixels(b, m.iter().map(|m| m.train)))
}

#[test]
fn temple_ring_neighbours_satisfy_the_true_epipolar_geometry() {
    let views = ring("templeSparseRing/templeSR");
    let params = SiftParams::default();
    let features: Vec<SiftFeatures> =
        views[..5].iter().map(|v| sift(&gray(&v.0), &params).unwrap()).collect();
    let mut rotation_errors = Vec::new();
    // Neighbours 23° apart on the ring (templeSR_ang.txt; views 2 and 3 are 54° apart).
    for (i, j) in [(0, 1), (2, 3), (3, 4)] {
        let (v1, v2) = (&views[i], &views[j]);
        let (x1, x2) = putative(&features[i], &features[j]);
        let g = verify_calibrated(&v1.1, &v2.1, &x1, &x2, &VerifyParams::default()).unwrap();
        let (f_true, rel) = true_geometry(v1, v2);
        let errors: Vec<f64> =
            g.inliers.iter().map(|&k| sampson_error(&f_true, &x1[k], &x2[k]).sqrt()).collect();
        let good = errors.iter().filter(|&&e| e < 2.0).count() as f64 / errors.len() as f64;
        assert_eq!(
            g.config,
            TwoViewConfig::Calibrated,
            "views {}-{}: {} putative, {} inliers",
            i + 1,
            j + 1,
            x1.len(),
            g.inliers.len()
        );
        let pose = g.cam2_from_cam1.expect("calibrated pair has a pose");
        let rot_err = rotation_distance(&pose.rotation, &rel.rotation).to_degrees();
        let dir_err = pose.translation.normalize().angle(&rel.translation.normalize()).to_degrees();
        eprintln!(
            "views {}-{}: {} putative, {} inliers ({:?}), {:.1}% Sampson(true F) < 2 px, rotation error {rot_err:.3}°, translation direction error {dir_err:.2}°, median triangulation angle {:.1}°",
            i + 1, j + 1, x1.len(), g.inliers.len(), g.config, 100.0 * good,
            g.median_triangulation_angle.unwrap().to_degrees()
        );
        assert!(g.inliers.len() >= 50, "{} inliers", g.inliers.len());
        assert!(good >= 0.9, "only {:.1}% of inliers within 2 px of the true epipolar lines", 100.0 * good);
        assert!(rot_err < 2.0, "rotation error {rot_err}°");
        assert!(dir_err < 5.0, "translation direction error {dir_err}°");
        rotation_errors.push(rot_err);
    }
    // Measured 0.11°, 0.98°, 1.49°: the object fills a narrow field of view (f = 1520 px), so
    // rotation and translation trade off and a few tenths of a pixel of noise move R by ~1°.
    rotation_errors.sort_by(f64::total_cmp);
    assert!(rotation_errors[1] <= 1.0, "median rotation error {}°", rotation_errors[1]);
}

#[test]
fn graf_pair_is_planar_and_agrees_with_the_published_homography() {
    let (p1, p3) =
        (data("opencv_samples/graf_homography/graf1.png"), data("opencv_samples/graf_homography/graf3.png"));
    // graf1 → graf3 (OpenCV samples/data/H1to3p.xml).
    let h_true = Matrix3::new(
        7.6285898e-01,
        -2.9922929e-01,
        2.2567123e+02,
        3.3443473e-01,
        1.0143901e+00,
        -7.6999973e+01,
        3.4663091e-04,
        -1.4364524e-05,
        1.0,
    );
    let params = SiftParams { max_features: Some(3000), ..SiftParams::default() };
    let (a, b) = (sift(&gray(&p1), &params).unwrap(), sift(&gray(&p3), &params).unwrap());
    let (x1, x2) = putative(&a, &b);
    let g = verify_uncalibrated(
        &x1,
        &x2,
        800,
        640,
        &VerifyParams { max_error_px: 4.0, ..VerifyParams::default() },
    )
    .unwrap();
    // The published H holds for the painted wall; below row 520 of graf1 it is off by > 3 px
    // for most matches (checked by octave: the same at every scale), so that strip is left out.
    let on_wall: Vec<usize> = g.inliers.iter().copied().filter(|&k| x1[k].y < 520.0).collect();
    let within =
        on_wall.iter().filter(|&&k| homography_transfer_error(&h_true, &x1[k], &x2[k]).sqrt() < 3.0).count();
    let frac = within as f64 / on_wall.len().max(1) as f64;
    eprintln!(
        "graf 1-3: {} putative, {} inliers ({:?}), {:.1}% of {} on the wall within 3 px of the true H",
        x1.len(),
        g.inliers.len(),
        g.config,
        100.0 * frac,
        on_wall.len()
    );
    assert_eq!(g.config, TwoViewConfig::PlanarOrPureRotation);
    assert!(g.inliers.len() >= 100, "{} inliers", g.inliers.len());
    assert!(frac >= 0.95, "{frac}");
}

#[test]
fn too_few_or_unpaired_points() {
    let x = vec![Vector2::new(1.0, 2.0); 3];
    let g = verify_uncalibrated(&x, &x, 100, 100, &VerifyParams::default()).unwrap();
    assert_eq!(g.config, TwoViewConfig::Degenerate);
    assert!(g.inliers.is_empty());
    let err = verify_uncalibrated(&x, &x[..2], 100, 100, &VerifyParams::default()).unwrap_err();
    assert_eq!(err, FeatureError::LengthMismatch { left: 3, right: 2 });
}
