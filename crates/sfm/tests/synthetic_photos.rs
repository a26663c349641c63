//! The next-best-view mapper against exact ground truth: the keyframes of the synthetic walk
//! around a pile, handed over as an unordered photo set (shuffled, seeded).

mod common;

use common::{make, pose_errors, Setup};
use markerless_geom::Se3;
use markerless_sfm::{map_photos, MapError, MapperOptions, PhotoTracks, RefineIntrinsics};
use nalgebra::Vector2;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The keyframes as photos in a shuffled order, and the true pose of each photo.
fn shuffled_photos(setup: &Setup, seed: u64) -> (PhotoTracks, markerless_geom::Camera, Vec<Se3>) {
    let syn = make(setup);
    let mut order: Vec<u32> = syn.tracks.keyframes.clone();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let photo_of_frame = |f: u32| order.iter().position(|&k| k == f).map(|p| p as u32);
    let tracks: Vec<Vec<(u32, Vector2<f64>)>> = syn
        .tracks
        .tracks
        .iter()
        .map(|t| {
            let mut obs: Vec<(u32, Vector2<f64>)> = t
                .observations
                .iter()
                .filter_map(|o| Some((photo_of_frame(o.frame)?, Vector2::new(o.x as f64, o.y as f64))))
                .collect();
            obs.sort_by_key(|o| o.0);
            obs
        })
        .filter(|t| t.len() >= 2)
        .collect();
    let photos = PhotoTracks {
        names: order.iter().map(|k| format!("frame{k:04}.png")).collect(),
        colours: vec![[200, 100, 50]; tracks.len()],
        tracks,
    };
    let truth = order.iter().map(|&k| syn.poses[k as usize]).collect();
    (photos, syn.camera, truth)
}

#[test]
fn shuffled_keyframes_are_all_registered_by_next_best_view() {
    let (photos, camera, truth) = shuffled_photos(&Setup::default(), 3);
    let (scene, report) = map_photos(&photos, &camera, &MapperOptions::default()).unwrap();
    let (centre, rotation) = pose_errors(&scene, &truth);
    eprintln!("{report:?}\ncentre error {centre:.5} of trajectory, rotation error {rotation:.4}°");
    assert_eq!(report.registered, photos.names.len(), "failures: {:?}", report.failures);
    assert!(report.reprojection_rmse_px <= 0.5, "{report:?}");
    assert!(centre <= 0.002, "centre error {centre}");
    assert!(rotation <= 0.1, "rotation error {rotation}°");
    assert_eq!(scene.frames[0].name, photos.names[0]);
    assert!(scene.points.iter().all(|p| p.colour == [200, 100, 50]));
}

#[test]
fn malformed_photo_tracks_are_refused() {
    let (mut photos, camera, _) = shuffled_photos(&Setup { frames: 20, ..Setup::default() }, 1);
    photos.tracks[0].reverse();
    let err = map_photos(&photos, &camera, &MapperOptions::default()).unwrap_err();
    assert!(matches!(&err, MapError::InvalidTracks(m) if m.contains("track 0")), "{err}");
    photos.tracks[0].reverse();
    photos.colours.pop();
    assert!(matches!(
        map_photos(&photos, &camera, &MapperOptions::default()),
        Err(MapError::InvalidTracks(_))
    ));
}

/// Frame index of a photo named `frameKKKK.png`.
fn frame_of(name: &str) -> u32 {
    name.trim_start_matches("frame").trim_end_matches(".png").parse().unwrap()
}

/// The shuffled keyframes with every track that runs from before the middle keyframe to after
/// it cut into a part before and a part after (both keeping the middle photo), except `keep` of
/// them: the photos after the middle then see at most `keep` points of the photos before it.
fn cut_at_the_middle(keep: usize) -> (PhotoTracks, markerless_geom::Camera, Vec<Se3>) {
    let (mut photos, camera, truth) = shuffled_photos(&Setup::default(), 5);
    let frames: Vec<u32> = photos.names.iter().map(|n| frame_of(n)).collect();
    let mut sorted = frames.clone();
    sorted.sort_unstable();
    let bridge = sorted[sorted.len() / 2];
    let (mut tracks, mut colours, mut kept) = (Vec::new(), Vec::new(), 0);
    for (track, colour) in photos.tracks.iter().zip(&photos.colours) {
        let frame = |o: &(u32, Vector2<f64>)| frames[o.0 as usize];
        let crosses = track.iter().any(|o| frame(o) < bridge) && track.iter().any(|o| frame(o) > bridge);
        if !crosses || (kept < keep && track.iter().any(|o| frame(o) == bridge)) {
            kept += usize::from(crosses);
            tracks.push(track.clone());
            colours.push(*colour);
            continue;
        }
        for side in [|f: u32, b: u32| f <= b, |f: u32, b: u32| f >= b] {
            let part: Vec<_> = track.iter().filter(|o| side(frame(o), bridge)).copied().collect();
            if part.len() >= 2 {
                tracks.push(part);
                colours.push(*colour);
            }
        }
    }
    assert_eq!(kept, keep);
    (photos.tracks, photos.colours) = (tracks, colours);
    (photos, camera, truth)
}

#[test]
fn a_set_that_falls_apart_at_one_photo_is_merged_back() {
    let (photos, camera, truth) = cut_at_the_middle(10);
    // Without registration on rays, only a second model reaches the photos after the middle.
    let opts = MapperOptions { min_points_with_rays: 0, ..MapperOptions::default() };
    let (scene, report) = map_photos(&photos, &camera, &opts).unwrap();
    let (centre, rotation) = pose_errors(&scene, &truth);
    eprintln!("{report:?}\ncentre error {centre:.5} of trajectory, rotation error {rotation:.4}°");
    assert_eq!(report.merged_models, 1);
    assert_eq!(report.registered, photos.names.len(), "failures: {:?}", report.failures);
    assert!(centre <= 0.002, "centre error {centre}");
    assert!(rotation <= 0.1, "rotation error {rotation}°");
}

#[test]
fn a_second_group_sharing_no_points_is_reported_not_forced_in() {
    let (photos, camera, truth) = cut_at_the_middle(0);
    let opts = MapperOptions { min_points_with_rays: 0, ..MapperOptions::default() };
    let (scene, report) = map_photos(&photos, &camera, &opts).unwrap();
    let (centre, rotation) = pose_errors(&scene, &truth);
    eprintln!(
        "{} of {} registered, centre error {centre:.5}, rotation error {rotation:.4}°",
        report.registered,
        photos.names.len()
    );
    assert_eq!(report.merged_models, 0);
    assert!(report.registered >= 10 && report.registered < photos.names.len());
    assert_eq!(report.registered + report.failures.len(), photos.names.len());
    assert!(report.failures.iter().all(|f| f.reason.contains("second group")), "{:?}", report.failures);
    // What was registered is still right.
    assert!(centre <= 0.002 && rotation <= 0.1, "centre {centre}, rotation {rotation}°");
}

#[test]
fn a_wrong_focal_length_is_refined_on_request() {
    let (photos, camera, truth) = shuffled_photos(&Setup::default(), 2);
    let (fx, fy) = camera.focal();
    let (cx, cy) = camera.principal_point();
    let wrong =
        markerless_geom::Camera::pinhole(camera.width(), camera.height(), 1.04 * fx, 1.04 * fy, cx, cy)
            .unwrap();
    let fixed = map_photos(&photos, &wrong, &MapperOptions::default()).unwrap().1;
    let refine = RefineIntrinsics { focal: true, ..RefineIntrinsics::default() };
    let opts = MapperOptions { refine_intrinsics: refine, ..MapperOptions::default() };
    let (scene, report) = map_photos(&photos, &wrong, &opts).unwrap();
    let (centre, rotation) = pose_errors(&scene, &truth);
    let k = &report.intrinsics;
    eprintln!(
        "fx {:.2} (truth {fx:.2}), fy {:.2}; RMSE {:.3} px (fixed: {:.3}); centre {centre:.5}, rotation {rotation:.4}°",
        k[0], k[1], report.reprojection_rmse_px, fixed.reprojection_rmse_px
    );
    assert!((k[0] / fx - 1.0).abs() < 0.005 && (k[1] / fy - 1.0).abs() < 0.005, "{k:?}");
    assert_eq!((k[2], k[3]), (cx, cy), "the principal point stays");
    assert_eq!(scene.cameras[0].focal(), (k[0], k[1]));
    assert!(report.reprojection_rmse_px < fixed.reprojection_rmse_px);
    assert!(centre <= 0.002 && rotation <= 0.1, "centre {centre}, rotation {rotation}°");
    // Fisheye intrinsics are not refined here: a clear error instead.
    let fisheye =
        markerless_geom::Camera::fisheye_equidistant(camera.width(), camera.height(), fx, fy, cx, cy)
            .unwrap();
    let err = map_photos(&photos, &fisheye, &opts).unwrap_err();
    assert!(matches!(&err, MapError::Options(m) if m.contains("pinhole")), "{err}");
}
