//! `learn` on a small simulated studio (480×270 TV, 256-px fisheye, 8 s): clocks, rig, lamps
//! and poses against the simulator's exact truth; the map folder reloads exactly; damaged map
//! files are errors, never panics.
//!
//! The full-size check (960×540, 15 s, three seeds) is `bench/studio/run.sh`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use markerless_geom::{quat_from_wxyz, rotation_distance, umeyama, Camera};
use markerless_sim::studio::{mp4_video, write_recording, StudioConfig, StudioTruth};
use markerless_studio::{
    learn, LearnInputs, LearnOptions, LearnReport, MapFolder, Silent, StreamInput, StudioMap,
};
use nalgebra::Vector3;
use proptest::prelude::*;

struct Learned {
    _dir: tempfile::TempDir,
    recording: PathBuf,
    truth: StudioTruth,
    map: StudioMap,
    report: LearnReport,
}

fn learned() -> &'static Learned {
    static LEARNED: OnceLock<Learned> = OnceLock::new();
    LEARNED.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let recording = dir.path().join("studio");
        let config = StudioConfig {
            seed: 2,
            tv_width: 480,
            tv_height: 270,
            fisheye_size: 256,
            learn_seconds: 8.0,
            show_seconds: 2.5,
            shadow_resolution: 128,
            ..StudioConfig::default()
        };
        let truth = write_recording(&config, &recording, &mp4_video, &|_, _| {}).unwrap();
        let stream = |video: &str, camera: &str, frames: &str| StreamInput {
            video: recording.join("learn").join(video),
            camera_path: recording.join(camera),
            camera: Camera::from_json_file(&recording.join(camera)).unwrap(),
            frames: Some(recording.join("learn").join(frames)),
        };
        let inputs = LearnInputs {
            tv: stream("tv.mp4", "tv.json", "tv_frames.csv"),
            fisheye: stream("fisheye.mp4", "fisheye.json", "fisheye_frames.csv"),
        };
        let (map, report) = learn(&inputs, &LearnOptions::default(), &Silent).unwrap();
        Learned { _dir: dir, recording, truth, map, report }
    })
}

#[test]
fn clocks_rig_lamps_and_poses_match_the_simulated_studio() {
    let l = learned();
    let (truth, map) = (&l.truth, &l.map);
    let offset_error = map.time.offset_s - truth.learn.fisheye_time_offset_s;
    eprintln!("report: {}", serde_json::to_string(&l.report).unwrap());
    assert!(offset_error.abs() < 0.004, "time offset off by {:.2} ms", 1e3 * offset_error);
    let q_truth = quat_from_wxyz(&truth.rig.q_tv_fish).unwrap();
    let rig_error = rotation_distance(&map.rig.tv_from_fisheye.rotation, &q_truth).to_degrees();
    assert!(rig_error < 0.3, "rig rotation off by {rig_error:.3}°");

    // The TV map against the truth by a similarity fitted on the camera centres.
    let truth_of = |f: u32| &truth.learn.tv_frames[f as usize];
    let (est, gt): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = map
        .tv_trajectory
        .frames()
        .iter()
        .map(|f| (f.cam_from_world.centre(), Vector3::from(truth_of(f.frame).t_world_from_camera)))
        .unzip();
    assert_eq!(est.len(), truth.learn.tv_frames.len(), "every TV frame is posed");
    let to_world = umeyama(&est, &gt, true).unwrap();
    let path: f64 = gt.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let worst_centre = est.iter().zip(&gt).map(|(e, g)| (to_world.act(e) - g).norm()).fold(0.0, f64::max);
    assert!(worst_centre < 0.003 * path, "TV centre off by {:.2} % of the path", 100.0 * worst_centre / path);

    // Lever arm (metres) and lamps (within 3 cm) through the same similarity.
    let lever = map.rig.tv_from_fisheye.translation * to_world.scale;
    let lever_error = (lever - Vector3::from(truth.rig.t_tv_fish)).norm();
    assert!(lever_error < 0.02, "lever arm off by {:.1} cm", 100.0 * lever_error);
    assert!(map.lamps.len() >= 3 && map.lamps.len() <= truth.lamps.len(), "{:?}", map.lamps);
    for lamp in &map.lamps {
        let p = to_world.act(&Vector3::from(lamp.position));
        let nearest =
            truth.lamps.iter().map(|t| (Vector3::from(t.position) - p).norm()).fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.03, "lamp {lamp:?} is {:.1} cm from the nearest true lamp", 100.0 * nearest);
    }
    assert!(!map.landmarks.is_empty() && map.landmarks.iter().all(|l| !l.descriptors.is_empty()));
    assert!(l.recording.join("gt.json").exists());
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(files(&path));
        } else {
            out.push((path.strip_prefix(dir).unwrap_or(&path).to_owned(), std::fs::read(&path).unwrap()));
        }
    }
    out.sort();
    out
}

#[test]
fn a_saved_map_reloads_and_saves_to_the_same_bytes() {
    let map = &learned().map;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    MapFolder::at(a.path()).save(map).unwrap();
    let loaded = MapFolder::at(a.path()).load().unwrap();
    assert_eq!(&loaded, map);
    MapFolder::at(b.path()).save(&loaded).unwrap();
    let (fa, fb) = (files(a.path()), files(b.path()));
    assert!(!map.keyframe_images.is_empty());
    assert_eq!(fa.len(), 12 + map.keyframe_images.len(), "{:?}", fa.iter().map(|f| &f.0).collect::<Vec<_>>());
    assert!(fa == fb, "the second save differs");
}

/// A map folder saved once, to damage copies of.
fn saved() -> &'static (tempfile::TempDir, Vec<u8>, Vec<u8>) {
    static SAVED: OnceLock<(tempfile::TempDir, Vec<u8>, Vec<u8>)> = OnceLock::new();
    SAVED.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        MapFolder::at(dir.path()).save(&learned().map).unwrap();
        let bin = std::fs::read(dir.path().join("map.bin")).unwrap();
        let json = std::fs::read(dir.path().join("map.json")).unwrap();
        (dir, bin, json)
    })
}

/// Loads the saved map with `file` replaced by `bytes`; the original is put back after.
fn load_with(file: &str, bytes: &[u8]) -> Result<StudioMap, markerless_studio::StudioError> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let (dir, bin, json) = saved();
    let original = if file == "map.bin" { bin } else { json };
    std::fs::write(dir.path().join(file), bytes).unwrap();
    let result = MapFolder::at(dir.path()).load();
    std::fs::write(dir.path().join(file), original).unwrap();
    result
}

#[test]
fn another_version_is_refused_with_what_to_do() {
    let (_, bin, json) = saved();
    let mut other = bin.clone();
    other[8] = 2;
    let message = load_with("map.bin", &other).unwrap_err().to_string();
    assert!(message.contains("map.bin") && message.contains("markerless learn"), "{message}");
    let text = String::from_utf8(json.clone()).unwrap().replacen("\"version\": 1", "\"version\": 7", 1);
    let message = load_with("map.json", text.as_bytes()).unwrap_err().to_string();
    assert!(message.contains("version 7") && message.contains("markerless learn"), "{message}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn damaged_map_files_are_errors_not_panics(cut in 0.0..1.0f64, flip in 0usize..usize::MAX, bit in 0u8..8, json in any::<bool>()) {
        let (_, bin, text) = saved();
        let original = if json { text } else { bin };
        let name = if json { "map.json" } else { "map.bin" };
        let truncated = &original[..(cut * original.len() as f64) as usize];
        prop_assert!(load_with(name, truncated).is_err());
        let mut flipped = original.clone();
        let i = flip % flipped.len();
        flipped[i] ^= 1 << bit;
        // A flipped bit in map.json may leave it valid (a digit of a number); it must never panic.
        let result = load_with(name, &flipped);
        prop_assert!(json || result.is_err());
    }
}
