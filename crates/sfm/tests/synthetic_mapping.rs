//! The mapper against exact ground truth on synthetic tracks (no rendering).

mod common;

use common::{make, pose_errors, Setup};
use markerless_sfm::{map_tracks, MapError, MapperOptions};

#[test]
fn walk_around_a_pile_is_recovered() {
    let syn = make(&Setup::default());
    let (scene, report) = map_tracks(&syn.tracks, &syn.camera, None, &MapperOptions::default()).unwrap();
    let (centre, rotation) = pose_errors(&scene, &syn.poses);
    eprintln!("{report:?}\ncentre error {:.5} of trajectory, rotation error {rotation:.4}°", centre);
    assert_eq!(report.registered, syn.tracks.keyframes.len(), "failures: {:?}", report.failures);
    assert!(report.reprojection_rmse_px <= 0.5, "{report:?}");
    assert!(centre <= 0.002, "centre error {centre}");
    assert!(rotation <= 0.1, "rotation error {rotation}°");
    assert!(report.mean_track_length > 3.0);
}

#[test]
fn tripod_rotation_is_refused_with_the_reason() {
    let syn = make(&Setup { radius: 0.0, frames: 20, ..Setup::default() });
    match map_tracks(&syn.tracks, &syn.camera, None, &MapperOptions::default()) {
        Err(MapError::NoInitialPair(reasons)) => {
            assert!(
                reasons.iter().any(|r| r.contains("too little camera motion") || r.contains("homography")),
                "{reasons:?}"
            )
        }
        other => panic!("expected NoInitialPair, got {other:?}"),
    }
}

#[test]
fn too_few_keyframes_is_an_error() {
    let mut syn = make(&Setup { frames: 10, ..Setup::default() });
    syn.tracks.keyframes.truncate(1);
    assert!(matches!(
        map_tracks(&syn.tracks, &syn.camera, None, &MapperOptions::default()),
        Err(MapError::TooFewKeyframes(1))
    ));
}

#[test]
fn a_cut_to_another_scene_is_reported_by_frame() {
    let mut syn = make(&Setup { frames: 40, ..Setup::default() });
    // After frame 30 every track is replaced by an unrelated one (a cut): tracks end at 29 and
    // fresh tracks of a scrambled scene begin.
    let cut = 30u32;
    let mut extra = Vec::new();
    for t in &mut syn.tracks.tracks {
        let after: Vec<_> = t.observations.iter().copied().filter(|o| o.frame >= cut).collect();
        t.observations.retain(|o| o.frame < cut);
        if !after.is_empty() {
            extra.push(after);
        }
    }
    syn.tracks.tracks.retain(|t| !t.observations.is_empty());
    let n = syn.tracks.tracks.iter().map(|t| t.id).max().unwrap() + 1;
    for (i, mut obs) in extra.into_iter().enumerate() {
        for o in &mut obs {
            o.x = 639.0 - o.x;
        }
        syn.tracks.tracks.push(markerless_track::Track { id: n + i as u64, observations: obs });
    }
    let (scene, report) = map_tracks(&syn.tracks, &syn.camera, None, &MapperOptions::default()).unwrap();
    let failed: Vec<u32> = report.failures.iter().map(|f| f.frame).collect();
    assert!(!failed.is_empty() && failed.iter().all(|&f| f >= cut), "{failed:?}");
    assert!(report.failures[0].reason.contains("3D points"), "{:?}", report.failures[0]);
    let (centre, rotation) = pose_errors(&scene, &syn.poses);
    assert!(centre < 0.01 && rotation < 0.5, "{centre} {rotation}");
}

#[test]
fn non_keyframes_are_registered_against_the_model_when_asked() {
    let syn = make(&Setup { keyframe_every: 3, ..Setup::default() });
    let opts = MapperOptions { register_non_keyframes: true, ..MapperOptions::default() };
    let (scene, report) = map_tracks(&syn.tracks, &syn.camera, None, &opts).unwrap();
    let others = syn.tracks.timestamps.len() - syn.tracks.keyframes.len();
    assert_eq!(report.registered, syn.tracks.keyframes.len(), "failures: {:?}", report.failures);
    assert_eq!(report.non_keyframes_registered, others);
    assert_eq!(scene.num_registered(), syn.tracks.timestamps.len());
    // Frames come out in video order, and the non-keyframes are as accurate as the keyframes.
    assert!(scene.frames.windows(2).all(|w| w[0].index < w[1].index));
    let (centre, rotation) = pose_errors(&scene, &syn.poses);
    assert!(centre <= 0.002 && rotation <= 0.1, "centre error {centre}, rotation error {rotation}°");
    scene.validate().unwrap();
}
