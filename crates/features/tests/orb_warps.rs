//! ORB on exactly known similarity warps of a real image: Hamming matches land where the warp
//! puts them, keypoint orientations follow the rotation.

mod common;

use common::*;
use markerless_features::*;
use markerless_image::Image;

#[test]
fn orb_matches_under_rotation_and_scale() {
    let path = data("opencv_samples/graf_homography/graf1.png");
    let full = gray(&path);
    let img = Image::from_fn(480, 400, |x, y| full.get(x + 160, y + 120));
    let (w, h) = img.size();
    let params = OrbParams::default();
    let a = orb(&img, &params).unwrap();
    assert!(a.keypoints.len() >= 450, "{} keypoints", a.keypoints.len());
    for (angle, scale, min_matches) in
        [(0.0f32, 1.0f32, 350), (30f32.to_radians(), 1.0, 120), (-45f32.to_radians(), 0.8, 80)]
    {
        let m = Similarity::about(angle, scale, [w as f32 / 2.0, h as f32 / 2.0]);
        let b = orb(&warp(&img, &m), &params).unwrap();
        let matches = match_binary(&a.descriptors, &b.descriptors, &MatchParams::default()).unwrap();
        let mut angle_errors = Vec::new();
        let correct = matches
            .iter()
            .filter(|mm| {
                let (p, q) = (a.keypoints[mm.query], b.keypoints[mm.train]);
                let t = m.apply([p.x, p.y]);
                let ok = (t[0] - q.x).hypot(t[1] - q.y) < 3.0 * p.size / params.patch_size as f32;
                if ok {
                    let d = (q.angle - p.angle - angle).rem_euclid(std::f32::consts::TAU);
                    angle_errors.push(d.min(std::f32::consts::TAU - d).to_degrees());
                }
                ok
            })
            .count();
        let precision = correct as f32 / matches.len().max(1) as f32;
        angle_errors.sort_by(f32::total_cmp);
        let median_angle = angle_errors.get(angle_errors.len() / 2).copied().unwrap_or(f32::NAN);
        eprintln!(
            "angle {angle:.2} scale {scale}: {} matches, precision {precision:.3}, median orientation error {median_angle:.2}°",
            matches.len()
        );
        assert!(matches.len() >= min_matches, "{} matches", matches.len());
        assert!(precision >= 0.9, "precision {precision}");
        assert!(median_angle < 4.0, "orientation error {median_angle}°");
    }
}

#[test]
fn orb_on_blank_tiny_and_bad_input() {
    let p = OrbParams::default();
    assert!(orb(&Image::filled(200, 150, 77.0), &p).unwrap().keypoints.is_empty());
    assert!(orb(&Image::filled(40, 40, 0.0), &p).unwrap().keypoints.is_empty());
    assert!(orb(&Image::filled(0, 0, 0.0), &p).unwrap().keypoints.is_empty());
    let bad = OrbParams { edge_threshold: 10, ..OrbParams::default() };
    assert!(matches!(
        orb(&Image::filled(100, 100, 0.0), &bad),
        Err(FeatureError::BadParameter { name: "edge_threshold", .. })
    ));
    let mut img = Image::filled(100, 100, 0.0f32);
    img.set(3, 99, f32::INFINITY);
    assert!(matches!(orb(&img, &p), Err(FeatureError::NonFinitePixel { x: 3, y: 99, .. })));
}

/// BRIEF's "G II" pattern (test points i.i.d. Gaussian, σ = patch/5, rounded and clipped to the
/// 31-pixel patch), seeded: the baseline a learned pattern must beat.
fn gaussian_pattern(seed: u64) -> Vec<BinaryTest> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = move || loop {
        let (u, v): (f32, f32) = (rng.gen_range(f32::EPSILON..1.0), rng.gen());
        let g = (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos() * 31.0 / 5.0;
        if g.abs() <= 15.0 {
            break g.round() as i8;
        }
    };
    let mut out = Vec::new();
    while out.len() < 256 {
        let t = [gauss(), gauss(), gauss(), gauss()];
        if t[0] != t[2] || t[1] != t[3] {
            out.push(t);
        }
    }
    out
}

/// Correct matches (within 3 px × level scale of the true position) of `img` against its
/// similarity warps, summed over the warps, with the given pattern.
fn correct_matches(img: &markerless_image::GrayF32Image, tests: &[BinaryTest]) -> usize {
    let (w, h) = img.size();
    let params = OrbParams::default();
    let a = orb_with_pattern(img, &params, tests).unwrap();
    let mut total = 0;
    for (angle, scale) in [(15f32, 1.0f32), (45.0, 1.0), (-30.0, 0.7), (60.0, 1.3)] {
        let m = Similarity::about(angle.to_radians(), scale, [w as f32 / 2.0, h as f32 / 2.0]);
        let b = orb_with_pattern(&warp(img, &m), &params, tests).unwrap();
        let matches = match_binary(&a.descriptors, &b.descriptors, &MatchParams::default()).unwrap();
        total += matches
            .iter()
            .filter(|mm| {
                let (p, q) = (a.keypoints[mm.query], b.keypoints[mm.train]);
                let t = m.apply([p.x, p.y]);
                (t[0] - q.x).hypot(t[1] - q.y) < 3.0 * p.size / params.patch_size as f32
            })
            .count();
    }
    total
}

#[test]
fn learned_pattern_keeps_more_correct_matches_than_gaussian_ones() {
    // Images the pattern was not trained on.
    for rel in
        ["opencv_samples/graf_homography/graf1.png", "opencv_samples/rubberwhale_flow/rubberwhale1.png"]
    {
        let path = data(rel);
        let img = gray(&path);
        let learned = correct_matches(&img, &LEARNED_PATTERN);
        assert_eq!(correct_matches(&img, &LEARNED_PATTERN), learned, "deterministic");
        for seed in [1, 2, 3] {
            let gaussian = correct_matches(&img, &gaussian_pattern(seed));
            eprintln!("{rel}: learned {learned} correct matches, Gaussian (seed {seed}) {gaussian}");
            assert!(
                learned as f32 >= 1.05 * gaussian as f32,
                "{rel}: learned {learned} vs Gaussian {gaussian}"
            );
        }
    }
}

#[test]
fn orb_with_pattern_rejects_bad_patterns() {
    let img = Image::filled(100, 100, 0.0f32);
    let p = OrbParams::default();
    assert!(matches!(
        orb_with_pattern(&img, &p, &LEARNED_PATTERN[..255]),
        Err(FeatureError::BadParameter { name: "tests", .. })
    ));
    let mut wide = LEARNED_PATTERN;
    wide[7][2] = 16;
    assert!(matches!(
        orb_with_pattern(&img, &p, &wide),
        Err(FeatureError::BadParameter { name: "tests", .. })
    ));
}
