//! SIFT on exactly known similarity warps of real images (OpenCV sample data): keypoints are
//! found again where the warp puts them, and matched descriptors land there.

mod common;

use common::*;
use markerless_features::*;
use markerless_image::Image;

/// Fraction of the keypoints of `a` (mapped into `b`, well inside) that have a keypoint of `b`
/// within `tol` pixels and with a size ratio within 1.5 of the warp's scale.
fn repeatability(a: &[Keypoint], b: &[Keypoint], m: &Similarity, w: usize, h: usize, tol: f32) -> f32 {
    let mut visible = 0;
    let mut found = 0;
    for k in a {
        let p = m.apply([k.x, k.y]);
        if !inside(p, w, h, 16.0) {
            continue;
        }
        visible += 1;
        let want = k.size * m.scale;
        if b.iter()
            .any(|q| (q.x - p[0]).hypot(q.y - p[1]) < tol && q.size / want < 1.5 && want / q.size < 1.5)
        {
            found += 1;
        }
    }
    found as f32 / visible.max(1) as f32
}

/// (matches, fraction of them within 3 px of the true position).
fn match_precision(a: &SiftFeatures, b: &SiftFeatures, m: &Similarity) -> (usize, f32) {
    let matches = match_float(&a.descriptors, &b.descriptors, SIFT_DIM, &MatchParams::default()).unwrap();
    let correct = matches
        .iter()
        .filter(|mm| {
            let (p, q) = (a.keypoints[mm.query], b.keypoints[mm.train]);
            let t = m.apply([p.x, p.y]);
            (t[0] - q.x).hypot(t[1] - q.y) < 3.0
        })
        .count();
    (matches.len(), correct as f32 / matches.len().max(1) as f32)
}

#[test]
fn sift_repeats_and_matches_under_rotation_and_scale() {
    let path = data("opencv_samples/graf_homography/graf1.png");
    let full = gray(&path);
    // A 400×320 crop keeps the dev-profile test short.
    let img = Image::from_fn(400, 320, |x, y| full.get(x + 200, y + 160));
    let (w, h) = img.size();
    let params = SiftParams::default();
    let a = sift(&img, &params).unwrap();
    assert!(a.keypoints.len() > 300, "{} keypoints", a.keypoints.len());
    for (angle, scale, min_rep, min_matches) in [
        (0.0f32, 1.0f32, 0.95, 300),
        (30f32.to_radians(), 1.0, 0.6, 150),
        (-50f32.to_radians(), 0.7, 0.45, 80),
    ] {
        let m = Similarity::about(angle, scale, [w as f32 / 2.0, h as f32 / 2.0]);
        let b = sift(&warp(&img, &m), &params).unwrap();
        let rep = repeatability(&a.keypoints, &b.keypoints, &m, w, h, 1.5 * scale.max(1.0));
        let (n, precision) = match_precision(&a, &b, &m);
        eprintln!("angle {angle:.2} scale {scale}: {} vs {} kp, repeatability {rep:.3}, {n} matches, precision {precision:.3}", a.keypoints.len(), b.keypoints.len());
        assert!(rep >= min_rep, "repeatability {rep}");
        assert!(n >= min_matches, "{n} matches");
        assert!(precision >= 0.95, "precision {precision}");
    }
}

#[test]
fn sift_orientation_follows_the_rotation() {
    let path = data("opencv_samples/leuven_essential/leuvenA.jpg");
    let full = gray(&path);
    let img = Image::from_fn(320, 320, |x, y| full.get(x + 200, y + 120));
    let m = Similarity::about(70f32.to_radians(), 1.0, [160.0, 160.0]);
    let params = SiftParams::default();
    let (a, b) = (sift(&img, &params).unwrap(), sift(&warp(&img, &m), &params).unwrap());
    let matches = match_float(&a.descriptors, &b.descriptors, SIFT_DIM, &MatchParams::default()).unwrap();
    let errors: Vec<f32> = matches
        .iter()
        .filter_map(|mm| {
            let (p, q) = (a.keypoints[mm.query], b.keypoints[mm.train]);
            let t = m.apply([p.x, p.y]);
            ((t[0] - q.x).hypot(t[1] - q.y) < 2.0).then(|| {
                let d = (q.angle - p.angle - m.angle).rem_euclid(std::f32::consts::TAU);
                d.min(std::f32::consts::TAU - d).to_degrees()
            })
        })
        .collect();
    let mut sorted = errors.clone();
    sorted.sort_by(f32::total_cmp);
    let median = sorted[sorted.len() / 2];
    eprintln!("{} correct matches, median orientation error {median:.2}°", errors.len());
    assert!(errors.len() > 50);
    assert!(median < 2.0, "median orientation error {median}°");
}

#[test]
fn blank_tiny_and_bad_images() {
    let p = SiftParams::default();
    assert!(sift(&Image::filled(200, 150, 128.0), &p).unwrap().keypoints.is_empty());
    assert!(sift(&Image::filled(5, 5, 0.0), &p).unwrap().keypoints.is_empty());
    assert!(sift(&Image::filled(0, 0, 0.0), &p).unwrap().keypoints.is_empty());
    let mut img = Image::filled(40, 30, 1.0f32);
    img.set(7, 3, f32::NAN);
    let err = sift(&img, &p).unwrap_err();
    assert!(matches!(err, FeatureError::NonFinitePixel { x: 7, y: 3, .. }), "{err}");
    assert!(err.to_string().contains("(7, 3)"));
    let bad = SiftParams { sigma: 0.1, ..SiftParams::default() };
    assert!(matches!(sift(&img, &bad), Err(FeatureError::BadParameter { name: "sigma", .. })));
}

#[test]
fn a_weakly_textured_image_falls_back_to_the_lower_threshold() {
    let path = data("opencv_samples/graf_homography/graf1.png");
    let full = gray(&path);
    let img = Image::from_fn(320, 240, |x, y| full.get(x + 200, y + 160));
    // The same picture at a tenth of the contrast: few keypoints clear the normal threshold.
    let faint = img.map(|v| 128.0 + 0.1 * (v - 128.0));
    let at = |t: f32| SiftParams { contrast_threshold: t, ..SiftParams::default() };
    let adaptive = |min_features| SiftParams { min_features, min_contrast_threshold: 0.01, ..at(0.04) };
    let (strong, weak) = (sift(&img, &at(0.04)).unwrap(), sift(&faint, &at(0.04)).unwrap());
    let floor = sift(&faint, &at(0.01)).unwrap();
    eprintln!(
        "{} keypoints; faint: {} at 0.04, {} at 0.01",
        strong.keypoints.len(),
        weak.keypoints.len(),
        floor.keypoints.len()
    );
    assert!(weak.keypoints.len() < 100 && floor.keypoints.len() > 2 * weak.keypoints.len());
    // Enough keypoints: exactly the normal search; too few: exactly the search at the floor.
    assert_eq!(sift(&img, &adaptive(100)).unwrap(), strong);
    assert_eq!(sift(&faint, &adaptive(100)).unwrap(), floor);
    let bad = SiftParams { min_contrast_threshold: 0.05, ..adaptive(100) };
    assert!(matches!(
        sift(&img, &bad),
        Err(FeatureError::BadParameter { name: "min_contrast_threshold", .. })
    ));
}
