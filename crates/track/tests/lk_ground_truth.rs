//! Lucas–Kanade against exact synthetic motion of an analytic texture.

mod common;

use common::{dist, render, Affine, Texture};
use markerless_image::{good_features_to_track, GoodFeaturesParams, Pyramid};
use markerless_track::{track_points, track_points_fb, LkParams};

const W: usize = 320;
const H: usize = 240;

/// Tracks corners of the identity frame into the frame moved by `motion`; returns
/// (per-point errors of found points, number of points, number lost).
fn track_errors(motion: Affine, params: &LkParams) -> (Vec<f32>, usize, usize) {
    let tex = Texture::new(11);
    let a = render(&tex, W, H, &Affine::translation(0.0, 0.0));
    let b = render(&tex, W, H, &motion);
    let corners =
        good_features_to_track(&a, &GoodFeaturesParams { max_corners: 200, ..Default::default() }, None)
            .unwrap();
    // Keep points whose window stays inside both frames.
    let margin = 15.0;
    let inside =
        |p: [f32; 2]| p[0] > margin && p[1] > margin && p[0] < W as f32 - margin && p[1] < H as f32 - margin;
    let pts: Vec<[f32; 2]> =
        corners.iter().map(|c| [c.x, c.y]).filter(|&p| inside(p) && inside(motion.apply(p))).collect();
    assert!(pts.len() > 50, "only {} corners", pts.len());
    let pa = Pyramid::build(&a, params.levels).unwrap();
    let pb = Pyramid::build(&b, params.levels).unwrap();
    let out = track_points(&pa, &pb, &pts, None, params);
    let errors: Vec<f32> =
        pts.iter().zip(&out).filter_map(|(&p, q)| q.map(|q| dist(q, motion.apply(p)))).collect();
    let lost = pts.len() - errors.len();
    (errors, pts.len(), lost)
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len() as f32
}

#[test]
fn subpixel_translation_is_recovered_to_hundredths() {
    let (err, n, lost) = track_errors(Affine::translation(1.37, -0.62), &LkParams::default());
    eprintln!(
        "sub-pixel translation: {n} points, {lost} lost, mean {:.4} px, max {:.4} px",
        mean(&err),
        err.iter().fold(0.0f32, |a, &b| a.max(b))
    );
    assert_eq!(lost, 0);
    assert!(mean(&err) < 0.05, "mean error {}", mean(&err));
    assert!(err.iter().all(|&e| e < 0.1));
}

#[test]
fn large_translations_are_recovered_through_the_pyramid() {
    for motion in [Affine::translation(17.3, -11.8), Affine::translation(-38.6, 21.2)] {
        let (err, n, lost) = track_errors(motion, &LkParams::default());
        let good = err.iter().filter(|&&e| e < 0.05).count();
        eprintln!("large translation {:?}: {n} points, {lost} lost, {good} within 0.05 px", motion.t);
        assert!(good * 100 >= n * 90, "{good} of {n} within 0.05 px");
    }
}

#[test]
fn affine_motion_is_tracked_at_subpixel_accuracy() {
    let motion = Affine::similarity(0.02, 1.015, [160.0, 120.0], [2.6, 1.3]);
    let (err, n, lost) = track_errors(motion, &LkParams::default());
    eprintln!("affine: {n} points, {lost} lost, mean {:.4} px", mean(&err));
    assert!(lost * 20 <= n);
    assert!(mean(&err) < 0.1, "mean error {}", mean(&err));
}

#[test]
fn initial_guesses_seed_the_search() {
    let tex = Texture::new(5);
    let motion = Affine::translation(30.4, 0.7);
    let a = render(&tex, W, H, &Affine::translation(0.0, 0.0));
    let b = render(&tex, W, H, &motion);
    let pts = [[100.0f32, 120.0], [150.0, 80.0], [200.0, 160.0]];
    // Guesses within 2 px of the truth let a single-level tracker converge.
    let guesses: Vec<[f32; 2]> = pts.iter().map(|&p| motion.apply([p[0] + 1.5, p[1] - 1.0])).collect();
    let params = LkParams { levels: 1, ..Default::default() };
    let (pa, pb) = (Pyramid::build(&a, 1).unwrap(), Pyramid::build(&b, 1).unwrap());
    let out = track_points(&pa, &pb, &pts, Some(&guesses), &params);
    for (p, q) in pts.iter().zip(out) {
        assert!(dist(q.unwrap(), motion.apply(*p)) < 0.05);
    }
}

#[test]
fn forward_backward_check_rejects_occluded_points() {
    let tex = Texture::new(21);
    let other = Texture::new(99);
    let motion = Affine::translation(2.3, 1.1);
    let a = render(&tex, W, H, &Affine::translation(0.0, 0.0));
    let mut b = render(&tex, W, H, &motion);
    // An occluder with a different texture covers x in [120, 220), y in [60, 180) of frame b.
    for y in 60..180 {
        for x in 120..220 {
            b.set(x, y, other.at(x as f32, y as f32));
        }
    }
    let corners =
        good_features_to_track(&a, &GoodFeaturesParams { max_corners: 300, ..Default::default() }, None)
            .unwrap();
    let pts: Vec<[f32; 2]> = corners.iter().map(|c| [c.x, c.y]).collect();
    let params = LkParams::default();
    let (pa, pb) = (Pyramid::build(&a, 4).unwrap(), Pyramid::build(&b, 4).unwrap());
    let out = track_points_fb(&pa, &pb, &pts, None, &params, 1.0);
    let (mut hidden, mut hidden_kept, mut clear, mut clear_good) = (0, 0, 0, 0);
    for (&p, q) in pts.iter().zip(&out) {
        let t = motion.apply(p);
        // Hidden: the window centre lands well inside the occluder; clear: the window misses it.
        let deep = t[0] > 135.0 && t[0] < 205.0 && t[1] > 75.0 && t[1] < 165.0;
        let far = t[0] < 105.0 || t[0] > 235.0 || t[1] < 45.0 || t[1] > 195.0;
        let in_frame = t[0] > 12.0 && t[1] > 12.0 && t[0] < W as f32 - 12.0 && t[1] < H as f32 - 12.0;
        if deep {
            hidden += 1;
            hidden_kept += usize::from(q.is_some_and(|q| dist(q, t) > 1.0));
        } else if far && in_frame {
            clear += 1;
            clear_good += usize::from(q.is_some_and(|q| dist(q, t) < 0.1));
        }
    }
    eprintln!("FB: {hidden_kept} of {hidden} occluded points kept wrongly; {clear_good} of {clear} clear points good");
    assert!(hidden >= 10 && clear >= 30);
    assert!(
        hidden_kept * 10 <= hidden,
        "{hidden_kept} of {hidden} occluded points survived with a wrong position"
    );
    assert!(clear_good * 100 >= clear * 95, "{clear_good} of {clear}");
}

#[test]
fn residual_check_passes_brightness_changes_and_rejects_changed_content() {
    let tex = Texture::new(31);
    let motion = Affine::translation(1.6, -0.9);
    let a = render(&tex, W, H, &Affine::translation(0.0, 0.0));
    let brighter = render(&tex, W, H, &motion).map(|v| v + 20.0);
    let other = render(&Texture::new(32), W, H, &motion);
    let pts: Vec<[f32; 2]> = (0..40).map(|i| [40.0 + 6.0 * i as f32, 60.0 + 3.0 * i as f32]).collect();
    let params = LkParams::default();
    let pa = Pyramid::build(&a, 4).unwrap();
    let found = track_points(&pa, &Pyramid::build(&brighter, 4).unwrap(), &pts, None, &params);
    // Plain LK has no brightness term, so a step biases it (here by 1-5 px on this smooth
    // texture); the point is that the residual check, which removes the mean difference, keeps
    // these tracks.
    let kept_brighter = found.iter().filter(|q| q.is_some()).count();
    assert!(kept_brighter >= 36, "{kept_brighter} of 40 kept through a +20 brightness step");
    let changed = track_points(&pa, &Pyramid::build(&other, 4).unwrap(), &pts, None, &params);
    let kept = changed.iter().filter(|q| q.is_some()).count();
    let unchecked = LkParams { max_residual: f32::INFINITY, ..params };
    let kept_unchecked = track_points(&pa, &Pyramid::build(&other, 4).unwrap(), &pts, None, &unchecked)
        .iter()
        .filter(|q| q.is_some())
        .count();
    eprintln!("residual check: {kept} of 40 kept on changed content ({kept_unchecked} without the check)");
    // Two smooth random textures differ by only ~20 grey levels on average, so some windows
    // fall under the 15-level threshold; the check still removes most wrong matches.
    assert!(kept <= 15 && kept_unchecked >= 2 * kept, "{kept} kept, {kept_unchecked} without the check");
}
