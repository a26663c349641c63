//! The `Tracker` on synthetic sequences with known motion, and on bad input.

mod common;

use common::{dist, render, Affine, Texture};
use markerless_image::{GoodFeaturesParams, GrayF32Image, Image};
use markerless_track::{ImageCircle, KeyframePolicy, TrackError, Tracker, TrackerConfig, Tracks};

const W: usize = 320;
const H: usize = 240;

fn small_config() -> TrackerConfig {
    TrackerConfig {
        detector: GoodFeaturesParams { max_corners: 300, ..Default::default() },
        grid: (4, 3),
        // A keyframe every 5 px of the 320-px-wide frames.
        keyframes: KeyframePolicy { min_median_displacement: 5.0 / W as f32, ..Default::default() },
        ..Default::default()
    }
}

/// Frame `i` of a pan at `step` pixels per frame (the scene moves by `i · step`).
fn pan_frame(tex: &Texture, i: usize, step: [f32; 2]) -> GrayF32Image {
    render(tex, W, H, &Affine::translation(i as f32 * step[0], i as f32 * step[1]))
}

#[test]
fn pan_keeps_tracks_accurate_with_keyframes_every_five_pixels() {
    let tex = Texture::new(3);
    let step = [1.5f32, 0.4];
    let mut tracker = Tracker::new(small_config()).unwrap();
    for i in 0..20 {
        let stats = tracker.push(&pan_frame(&tex, i, step), i as f64 / 30.0).unwrap();
        assert_eq!(stats.frame, i);
        assert_eq!(stats.rejected, 0, "consistent motion passes the epipolar check");
    }
    let tracks = tracker.into_tracks();
    // Displacement per frame is 1.55 px: 5 px is first reached 4 frames after a keyframe.
    assert_eq!(tracks.keyframes, vec![0, 4, 8, 12, 16]);
    let (mut errors, mut long) = (Vec::new(), 0);
    for t in &tracks.tracks {
        let first = t.observations[0];
        let origin = [first.x - first.frame as f32 * step[0], first.y - first.frame as f32 * step[1]];
        for o in &t.observations[1..] {
            let truth = [origin[0] + o.frame as f32 * step[0], origin[1] + o.frame as f32 * step[1]];
            errors.push(dist([o.x, o.y], truth));
        }
        long += usize::from(t.observations.len() >= 15);
    }
    errors.sort_by(f32::total_cmp);
    let median = errors[errors.len() / 2];
    let p95 = errors[errors.len() * 95 / 100];
    eprintln!(
        "pan: {} tracks, {long} span 15+ frames, median error {median:.4} px, p95 {p95:.4} px",
        tracks.tracks.len()
    );
    assert!(median < 0.03 && p95 < 0.1, "median {median}, p95 {p95}");
    assert!(long >= 100, "only {long} long tracks");
    let mut ids: Vec<u64> = tracks.tracks.iter().map(|t| t.id).collect();
    ids.dedup();
    assert_eq!(ids.len(), tracks.tracks.len());
    assert!(tracks.validate().is_ok());
}

/// Errors (px) of every later keyframe observation (what the mapper reads) against the true
/// motion of its first observation, for a sequence whose frame `i` shows the texture moved by
/// `motion(i)`.
fn errors_under(tracks: &Tracks, motion: &dyn Fn(usize) -> Affine) -> Vec<f32> {
    let mut errors = Vec::new();
    for t in &tracks.tracks {
        let first = t.observations[0];
        let origin = motion(first.frame as usize).inverse_apply([first.x, first.y]);
        for o in t.observations[1..].iter().filter(|o| tracks.keyframes.binary_search(&o.frame).is_ok()) {
            errors.push(dist([o.x, o.y], motion(o.frame as usize).apply(origin)));
        }
    }
    errors.sort_by(f32::total_cmp);
    errors
}

#[test]
fn tracks_follow_their_first_point_while_the_image_zooms_and_turns() {
    // A zoom of 1 % and a turn of 0.4° per frame about (150, 110), plus a drift: the image of the
    // texture deforms steadily, as a surface does when the camera walks towards and around it.
    let tex = Texture::new(9);
    let motion = |i: usize| {
        let k = i as f32;
        Affine::similarity(0.007 * k, 1.01f32.powf(k), [150.0, 110.0], [0.6 * k, -0.3 * k])
    };
    let run = |anchor_refinement: bool| {
        let mut tracker = Tracker::new(TrackerConfig { anchor_refinement, ..small_config() }).unwrap();
        for i in 0..30 {
            tracker.push(&render(&tex, W, H, &motion(i)), i as f64 / 30.0).unwrap();
        }
        let tracks = tracker.into_tracks();
        assert!(tracks.validate().is_ok());
        let long = tracks.tracks.iter().filter(|t| t.observations.len() >= 20).count();
        (errors_under(&tracks, &motion), long)
    };
    let (anchored, long) = run(true);
    let (chained, chained_long) = run(false);
    let q = |e: &[f32], f: f32| e[((e.len() - 1) as f32 * f) as usize];
    eprintln!(
        "zoom and turn: anchored median {:.4} px, p95 {:.4} px, {long} tracks of 20+ frames; \
         translation-only median {:.4} px, p95 {:.4} px, {chained_long} of 20+ frames",
        q(&anchored, 0.5),
        q(&anchored, 0.95),
        q(&chained, 0.5),
        q(&chained, 0.95)
    );
    assert!(q(&anchored, 0.5) < 0.02 && q(&anchored, 0.95) < 0.05, "anchored errors");
    assert!(long * 10 >= chained_long * 8, "{long} long tracks against {chained_long}");
    // Frame-to-frame translation drifts: the window's texture-weighted centre is followed,
    // and the deformation moves it off the first point.
    assert!(q(&chained, 0.95) > 3.0 * q(&anchored, 0.95), "translation-only chaining no longer drifts?");
}

#[test]
fn losing_most_tracks_triggers_a_keyframe_and_replenishes_the_empty_cells() {
    let tex = Texture::new(8);
    let mut tracker = Tracker::new(small_config()).unwrap();
    let still = pan_frame(&tex, 0, [0.0, 0.0]);
    tracker.push(&still, 0.0).unwrap();
    let before = tracker.alive();
    assert!(!tracker.push(&still, 0.1).unwrap().keyframe);
    // Cover everything but the right quarter with a different texture: those tracks die.
    let other = Texture::new(77);
    let covered =
        Image::from_fn(
            W,
            H,
            |x, y| if x < 3 * W / 4 { other.at(x as f32, y as f32) } else { still.get(x, y) },
        );
    let stats = tracker.push(&covered, 0.2).unwrap();
    eprintln!("occlusion: {before} tracks before, {} lost, {} started", stats.lost, stats.started);
    assert!(stats.lost * 10 >= before * 6, "only {} of {before} lost", stats.lost);
    assert!(stats.keyframe);
    assert_eq!(tracker.tracks().keyframes, vec![0, 2]);
    // New corners fill the covered left part, not just the surviving right quarter.
    let new_left =
        tracker.live_points().filter(|(id, p)| *id as usize >= before && p[0] < W as f32 / 2.0).count();
    assert!(new_left * 3 >= stats.started, "{new_left} of {} new tracks on the left", stats.started);
    // Every grid cell of the covered area holds tracks again.
    for cx in 0..3 {
        for cy in 0..3 {
            let (x0, y0) = (cx as f32 * W as f32 / 4.0, cy as f32 * H as f32 / 3.0);
            let n = tracker
                .live_points()
                .filter(|(_, p)| {
                    p[0] >= x0 && p[0] < x0 + W as f32 / 4.0 && p[1] >= y0 && p[1] < y0 + H as f32 / 3.0
                })
                .count();
            assert!(n >= 5, "cell ({cx}, {cy}) has {n} tracks");
        }
    }
}

#[test]
fn blank_black_and_saturated_frames_lose_tracks_gracefully_and_recover() {
    let tex = Texture::new(4);
    let mut tracker = Tracker::new(small_config()).unwrap();
    let black = GrayF32Image::filled(W, H, 0.0);
    let white = GrayF32Image::filled(W, H, 255.0);
    // A video that starts black: no corners, but no error either.
    assert_eq!(tracker.push(&black, 0.0).unwrap().started, 0);
    let s = tracker.push(&pan_frame(&tex, 1, [1.0, 0.0]), 0.1).unwrap();
    assert!(s.keyframe && s.started > 100);
    let s = tracker.push(&white, 0.2).unwrap();
    assert_eq!(tracker.alive(), 0, "{s:?}");
    tracker.push(&black, 0.3).unwrap();
    let s = tracker.push(&pan_frame(&tex, 4, [1.0, 0.0]), 0.4).unwrap();
    assert!(s.keyframe && s.started > 100);
    let s = tracker.push(&pan_frame(&tex, 5, [1.0, 0.0]), 0.5).unwrap();
    assert!(s.tracked * 10 >= s.started.max(1) * 9 || s.tracked > 100, "{s:?}");
    assert!(tracker.tracks().validate().is_ok());
}

#[test]
fn bad_frames_are_typed_errors_that_leave_the_tracker_usable() {
    let tex = Texture::new(6);
    let mut tracker = Tracker::new(small_config()).unwrap();
    tracker.push(&pan_frame(&tex, 0, [0.0, 0.0]), 1.0).unwrap();
    let alive = tracker.alive();
    let err = tracker.push(&GrayF32Image::filled(160, 120, 9.0), 1.1).unwrap_err();
    assert!(matches!(err, TrackError::SizeChanged { frame: 1, expected: (320, 240), got: (160, 120) }));
    assert!(err.to_string().contains("frame 1"));
    let mut nan = pan_frame(&tex, 1, [0.0, 0.0]);
    nan.set(7, 3, f32::NAN);
    assert!(matches!(tracker.push(&nan, 1.1), Err(TrackError::NonFinitePixel { frame: 1, x: 7, y: 3 })));
    assert!(matches!(
        tracker.push(&pan_frame(&tex, 1, [0.0, 0.0]), 0.5),
        Err(TrackError::BadTimestamp { .. })
    ));
    assert!(matches!(
        tracker.push(&GrayF32Image::filled(0, 0, 0.0), 2.0),
        Err(TrackError::EmptyFrame { .. })
    ));
    assert_eq!((tracker.frames(), tracker.alive()), (1, alive));
    let s = tracker.push(&pan_frame(&tex, 1, [0.5, 0.0]), 1.1).unwrap();
    assert_eq!(s.frame, 1);
    assert!(s.tracked * 10 >= alive * 9);
}

#[test]
fn one_frame_video_and_bad_configs() {
    let tex = Texture::new(2);
    let mut tracker = Tracker::new(small_config()).unwrap();
    tracker.push(&pan_frame(&tex, 0, [0.0, 0.0]), 0.0).unwrap();
    let tracks = tracker.into_tracks();
    assert_eq!(tracks.keyframes, vec![0]);
    assert!(tracks.tracks.iter().all(|t| t.observations.len() == 1));
    assert!((tracks.mean_track_length() - 1.0).abs() < 1e-12);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tracks.bin");
    tracks.save(&path).unwrap();
    assert_eq!(Tracks::load(&path).unwrap(), tracks);
    assert!(Tracker::new(TrackerConfig { fb_threshold: f32::NAN, ..small_config() }).is_err());
    assert!(Tracker::new(TrackerConfig { grid: (0, 3), ..small_config() }).is_err());
    let mut bad = small_config();
    bad.lk.window = 20;
    assert!(matches!(Tracker::new(bad), Err(TrackError::Lk(_))));
    let mut bad = small_config();
    bad.detector.quality_level = 0.0;
    assert!(matches!(Tracker::new(bad), Err(TrackError::Config(_))));
}

#[test]
fn tracks_on_an_independently_moving_object_fail_the_epipolar_check() {
    // The background pans by (1.5, 0.4) px per frame; a 100 × 100 px window shows another texture
    // turning by 0.06 rad per frame about the window's centre. (Two translating planes would not
    // do: one fundamental matrix with its epipole along the difference of the shifts fits both.)
    let (bg, obj) = (Texture::new(12), Texture::new(13));
    let inside = |x: f32, y: f32| (110.0..210.0).contains(&x) && (70.0..170.0).contains(&y);
    let frame = |i: usize| {
        let t = i as f32;
        let (c, s) = ((0.06 * t).cos(), (0.06 * t).sin());
        Image::from_fn(W, H, |x, y| {
            let (xf, yf) = (x as f32, y as f32);
            if inside(xf, yf) {
                let (u, v) = (xf - 160.0, yf - 120.0);
                obj.at(c * u + s * v, -s * u + c * v)
            } else {
                bg.at(xf - 1.5 * t, yf - 0.4 * t)
            }
        })
    };
    let mut config = small_config();
    config.detector = GoodFeaturesParams {
        max_corners: 800,
        min_distance: 5.0,
        quality_level: 0.001,
        ..Default::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    tracker.push(&frame(0), 0.0).unwrap();
    // Object tracks: windows inside the turning square, at least 15 px from its centre (so
    // they move ≥ 3.6 px by frame 4, which the 1-px epipolar threshold can see).
    let deep = |p: [f32; 2]| {
        let (u, v) = (p[0] - 160.0, p[1] - 120.0);
        u.abs() < 36.0 && v.abs() < 36.0 && u.hypot(v) > 15.0
    };
    let object_ids: Vec<u64> = tracker.live_points().filter(|&(_, p)| deep(p)).map(|(id, _)| id).collect();
    // Background tracks whose windows stay clear of the square and of the image border.
    let clear = |p: [f32; 2]| {
        let outside = p[0] < 85.0 || p[0] > 235.0 || p[1] < 45.0 || p[1] > 195.0;
        outside && p[0] > 15.0 && p[0] < W as f32 - 30.0 && p[1] > 15.0 && p[1] < H as f32 - 20.0
    };
    let background_ids: Vec<u64> =
        tracker.live_points().filter(|&(_, p)| clear(p)).map(|(id, _)| id).collect();
    let background = background_ids.len();
    let mut stats = tracker.push(&frame(1), 0.1).unwrap();
    for i in 2..5 {
        stats = tracker.push(&frame(i), i as f64 / 10.0).unwrap();
    }
    assert!(stats.keyframe, "median displacement reaches 5 px at frame 4");
    let alive: std::collections::HashSet<u64> = tracker.live_points().map(|(id, _)| id).collect();
    let object_alive = object_ids.iter().filter(|id| alive.contains(id)).count();
    eprintln!(
        "epipolar: {} rejected; {object_alive} of {} object tracks and {background} background tracks before",
        stats.rejected,
        object_ids.len()
    );
    assert!(object_ids.len() >= 10 && background >= 100, "{} {background}", object_ids.len());
    let background_alive = background_ids.iter().filter(|id| alive.contains(id)).count();
    eprintln!("epipolar: {object_alive} object and {background_alive} clear background tracks alive after");
    // The check only sees motion across epipolar lines: object tracks whose turning motion runs
    // along them (here about a fifth) pass it.
    assert!(
        object_alive * 10 <= object_ids.len() * 3,
        "{object_alive} of {} object tracks survived",
        object_ids.len()
    );
    assert!(
        background_alive * 100 >= background * 98,
        "{background_alive} of {background} background tracks survived"
    );
    // Rejected tracks keep only their observations up to the previous keyframe (frame 0).
    let tracks = tracker.tracks();
    for id in object_ids.iter().filter(|id| !alive.contains(id)) {
        let t = &tracks.tracks[*id as usize];
        assert!(t.observations.iter().all(|o| o.frame == 0), "track {id}: {:?}", t.observations);
    }
}

#[test]
fn fisheye_tracks_stay_inside_the_image_circle() {
    // A pan seen through a disc of radius 90 px with black around it, as a fisheye frame: corners
    // on the disc's rim and tracks carried out of it must not survive.
    let tex = Texture::new(5);
    let circle = ImageCircle { cx: 160.0, cy: 120.0, radius: 90.0 };
    let run = |image_circle: Option<ImageCircle>| {
        let mut tracker = Tracker::new(TrackerConfig { image_circle, ..small_config() }).unwrap();
        for i in 0..15 {
            let mut img = pan_frame(&tex, i, [2.0, 0.5]);
            for (y, row) in img.rows_mut().enumerate() {
                for (x, v) in row.iter_mut().enumerate() {
                    if (x as f32 - circle.cx).hypot(y as f32 - circle.cy) > circle.radius {
                        *v = 0.0;
                    }
                }
            }
            tracker.push(&img, i as f64 / 30.0).unwrap();
        }
        tracker.into_tracks()
    };
    let margin = (small_config().lk.window / 2) as f32;
    let outside = |tracks: &Tracks| {
        tracks
            .tracks
            .iter()
            .flat_map(|t| &t.observations)
            .filter(|o| !circle.holds([o.x, o.y], margin))
            .count()
    };
    let masked = run(Some(circle));
    assert!(masked.tracks.len() > 30, "only {} tracks", masked.tracks.len());
    assert_eq!(outside(&masked), 0);
    assert!(outside(&run(None)) > 0, "without the circle, tracks start on the rim");
    let bad = ImageCircle { radius: 0.0, ..circle };
    assert!(Tracker::new(TrackerConfig { image_circle: Some(bad), ..small_config() }).is_err());
}
