//! `learn` and `place` on a small simulated studio (480×270 TV, 256-px fisheye, 8 s): clocks,
//! rig, lamps and poses, then the table plane, its outline, the known-length scale and the
//! object's pose against the simulator's exact truth; the map folder reloads exactly; damaged
//! map files and bad `place` flags are errors, never panics.
//!
//! The full-size check (960×540, 15 s, three seeds) is `bench/studio/run.sh`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use markerless_geom::{quat_from_wxyz, rotation_distance, umeyama, Camera};
use markerless_sim::studio::{mp4_video, write_recording, StudioConfig, StudioTruth};
use markerless_studio::{
    learn, place, preview, KnownLength, LearnInputs, LearnOptions, LearnReport, MapFolder, PlaceOptions,
    PlaceRequest, Silent, StreamInput, StudioError, StudioMap,
};
use nalgebra::{Vector2, Vector3};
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
    // Read without the pictures: the same map but for them.
    let geometry = MapFolder::at(a.path()).load_geometry().unwrap();
    assert!(geometry.keyframe_images.is_empty());
    assert_eq!(StudioMap { keyframe_images: map.keyframe_images.clone(), ..geometry }, *map);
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

fn toy_car() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/toy_car.obj")
}

/// The learned map's similarity to the simulator's world, fitted on the TV camera centres.
fn map_to_world(map: &StudioMap, truth: &StudioTruth) -> markerless_geom::Sim3 {
    let (est, gt): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) = map
        .tv_trajectory
        .frames()
        .iter()
        .map(|f| {
            (
                f.cam_from_world.centre(),
                Vector3::from(truth.learn.tv_frames[f.frame as usize].t_world_from_camera),
            )
        })
        .unzip();
    umeyama(&est, &gt, true).unwrap()
}

/// The true camera of TV frame `k` (cam_from_world) and a projector of world points to pixels.
fn true_projector(l: &Learned, k: u32) -> impl Fn(&Vector3<f64>) -> Vector2<f64> {
    let t = &l.truth.learn.tv_frames[k as usize];
    let world_from_cam = markerless_geom::Se3::new(
        quat_from_wxyz(&t.q_world_from_camera).unwrap(),
        Vector3::from(t.t_world_from_camera),
    );
    let cam_from_world = world_from_cam.inverse();
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    move |p| camera.project(&cam_from_world.act(p)).unwrap()
}

/// The keyframe that sees the whole table top largest, with its corners' pixels.
fn table_keyframe(l: &Learned) -> (u32, Vec<Vector2<f64>>) {
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    let corners: Vec<Vector3<f64>> = l.truth.table.polygon.iter().map(|c| Vector3::from(*c)).collect();
    l.map
        .tv
        .frames
        .iter()
        .filter_map(|f| {
            let project = true_projector(l, f.index);
            let px: Vec<Vector2<f64>> = corners.iter().map(&project).collect();
            let margin = 12.0;
            let inside = px.iter().all(|p| {
                p.x > margin
                    && p.y > margin
                    && p.x < camera.width() as f64 - margin
                    && p.y < camera.height() as f64 - margin
            });
            let area = 0.5 * (0..4).map(|i| px[i].perp(&px[(i + 1) % 4])).sum::<f64>().abs();
            inside.then_some((area, f.index, px))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, k, px)| (k, px))
        .expect("a keyframe sees the whole table")
}

/// The axis-aligned rectangle around the projection of the table's middle third.
fn middle_rect(l: &Learned, k: u32) -> [f64; 4] {
    let project = true_projector(l, k);
    let [sx, sy] = l.truth.table.size;
    let z = l.truth.table.plane.d;
    let px: Vec<Vector2<f64>> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(a, b)| project(&Vector3::new(a * sx / 6.0, b * sy / 6.0, z)))
        .collect();
    let (x0, x1) =
        (px.iter().map(|p| p.x).fold(f64::MAX, f64::min), px.iter().map(|p| p.x).fold(f64::MIN, f64::max));
    let (y0, y1) =
        (px.iter().map(|p| p.y).fold(f64::MAX, f64::min), px.iter().map(|p| p.y).fold(f64::MIN, f64::max));
    [x0, y0, x1 - x0, y1 - y0]
}

/// Share of the union two polygons (world x, y) have in common, on a 2 mm grid.
fn iou(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let inside = |poly: &[[f64; 2]], x: f64, y: f64| {
        let mut odd = false;
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            if (p[1] > y) != (q[1] > y) && x < p[0] + (y - p[1]) / (q[1] - p[1]) * (q[0] - p[0]) {
                odd = !odd;
            }
        }
        odd
    };
    let (mut both, mut any) = (0usize, 0usize);
    for i in 0..1200 {
        for j in 0..800 {
            let (x, y) = (-1.2 + 0.002 * i as f64, -0.8 + 0.002 * j as f64);
            let (ia, ib) = (inside(a, x, y), inside(b, x, y));
            both += (ia && ib) as usize;
            any += (ia || ib) as usize;
        }
    }
    both as f64 / any as f64
}

#[test]
fn place_finds_the_table_makes_the_map_metric_and_stands_the_object_where_clicked() {
    let l = learned();
    let (k, corners) = table_keyframe(l);
    let project = true_projector(l, k);
    let truth_object = &l.truth.object;
    let origin = Vector3::from(truth_object.t_world_object);
    let heading = quat_from_wxyz(&truth_object.q_world_object).unwrap() * Vector3::x();
    let table: Vec<Vector3<f64>> = l.truth.table.polygon.iter().map(|c| Vector3::from(*c)).collect();
    let request = PlaceRequest {
        keyframe: k,
        rect: middle_rect(l, k),
        object: toy_car(),
        at: Some(project(&origin)),
        toward: Some(project(&(origin + heading * 0.3))),
        known_length: Some(KnownLength {
            from: corners[0],
            to: corners[1],
            metres: (table[1] - table[0]).norm(),
        }),
        rotate_deg: 0.0,
    };
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    let (map, report) = place(&l.map, &camera, &request, &PlaceOptions::default()).unwrap();
    eprintln!("place: {}", serde_json::to_string(&report).unwrap());
    assert_eq!(map.metres_per_unit, Some(1.0));
    let to_world = map_to_world(&map, &l.truth);
    let plane = map.plane.as_ref().unwrap();
    let normal = to_world.rotation * plane.plane.normal;
    let tilt = normal.angle(&Vector3::z()).to_degrees();
    let polygon: Vec<Vector3<f64>> = plane.polygon.iter().map(|p| to_world.act(p)).collect();
    let offset = polygon.iter().map(|p| p.z - l.truth.table.plane.d).sum::<f64>() / polygon.len() as f64;
    let xy = |p: &[Vector3<f64>]| p.iter().map(|v| [v.x, v.y]).collect::<Vec<_>>();
    let overlap = iou(&xy(&polygon), &xy(&table));
    let object = map.object.as_ref().unwrap();
    let placed = to_world.act(&object.world_from_object.translation);
    let origin_error = (placed - origin).norm();
    let x = to_world.rotation * (object.world_from_object.rotation * Vector3::x());
    let yaw_error = x.y.atan2(x.x) - heading.y.atan2(heading.x);
    let yaw_error = yaw_error.sin().atan2(yaw_error.cos()).to_degrees().abs();
    let scale_error = to_world.scale - 1.0;
    eprintln!("scale {:.3} %, tilt {tilt:.3}°, offset {:.1} mm, IoU {overlap:.3}, origin {:.1} mm, yaw {yaw_error:.2}°", 100.0 * scale_error, 1e3 * offset, 1e3 * origin_error);
    assert!(scale_error.abs() < 0.01, "known-length scale off by {:.2} %", 100.0 * scale_error);
    assert!(tilt < 0.5, "plane normal off by {tilt:.3}°");
    assert!(offset.abs() < 0.008, "plane offset off by {:.1} mm", 1e3 * offset);
    assert!(overlap > 0.9, "table outline IoU {overlap:.3}");
    assert!(origin_error < 0.01, "object origin off by {:.1} mm", 1e3 * origin_error);
    assert!(yaw_error < 0.5, "object yaw off by {yaw_error:.2}°");
    assert!((object.scale - 1.0).abs() < 1e-12);

    // The preview shows the car where it stands, and its shadow beside it.
    let parts = markerless_studio::composite::load_object(&toy_car()).unwrap();
    let shown = preview(&map, &camera, &parts).unwrap();
    if let Ok(dir) = std::env::var("STUDIO_TEST_OUT") {
        markerless_image::save_rgb(&shown.image, &Path::new(&dir).join("preview.png")).unwrap();
    }
    let at = project(&(origin + Vector3::new(0.0, 0.0, 0.03)));
    let width = camera.width() as usize;
    assert_eq!(
        shown.mask[at.y.round() as usize * width + at.x.round() as usize],
        255,
        "the car covers its origin"
    );
    let shadow = shown.mask.iter().filter(|&&m| m == 128).count();
    let object = shown.mask.iter().filter(|&&m| m == 255).count();
    assert!(object > 50 && shadow > object / 4, "{object} object and {shadow} shadow pixels");

    // The placed map saves and reloads exactly.
    let dir = tempfile::tempdir().unwrap();
    MapFolder::at(dir.path()).save(&map).unwrap();
    assert_eq!(MapFolder::at(dir.path()).load().unwrap(), map);
    // A damaged plane or object in map.json is refused by name.
    let json_file = dir.path().join("map.json");
    let text: serde_json::Value = serde_json::from_slice(&std::fs::read(&json_file).unwrap()).unwrap();
    for (field, value, needle) in [("plane", "normal", "plane"), ("object", "scale", "object")] {
        let mut bad = text.clone();
        bad[field][value] =
            if value == "scale" { serde_json::json!(-1.0) } else { serde_json::json!([0.0, 0.0, 3.0]) };
        std::fs::write(&json_file, bad.to_string()).unwrap();
        let message = MapFolder::at(dir.path()).load().unwrap_err().to_string();
        assert!(message.contains("map.json") && message.contains(needle), "{message}");
    }
}

#[test]
fn bad_place_flags_are_one_clear_error() {
    let missing = PathBuf::from("no/such/car.obj");
    let l = learned();
    let (k, corners) = table_keyframe(l);
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    let good = PlaceRequest {
        keyframe: k,
        rect: middle_rect(l, k),
        object: toy_car(),
        at: None,
        toward: None,
        known_length: None,
        rotate_deg: 0.0,
    };
    let fails = |r: PlaceRequest, flag: &str, words: &str| {
        let e = place(&l.map, &camera, &r, &PlaceOptions::default()).unwrap_err();
        let message = e.to_string();
        assert!(matches!(e, StudioError::Place { .. } | StudioError::NoPlane(_)), "{message}");
        assert!(message.contains(flag) && message.contains(words), "{message}");
    };
    let not_keyframe = (0..).find(|i| l.map.tv.frames.iter().all(|f| f.index != *i)).unwrap();
    fails(PlaceRequest { keyframe: not_keyframe, ..good.clone() }, "--keyframe", "not a keyframe");
    fails(PlaceRequest { rect: [400.0, 200.0, 200.0, 100.0], ..good.clone() }, "--rect", "reaches past");
    fails(PlaceRequest { rect: [10.0, 10.0, 0.0, 5.0], ..good.clone() }, "--rect", "at least 2 pixels");
    let length = |metres| Some(KnownLength { from: corners[0], to: corners[1], metres });
    fails(PlaceRequest { known_length: length(0.0), ..good.clone() }, "--known-length", "positive");
    fails(PlaceRequest { known_length: length(f64::NAN), ..good.clone() }, "--known-length", "positive");
    fails(PlaceRequest { at: Some(Vector2::new(-5.0, 3.0)), ..good.clone() }, "--at", "outside");
    let e =
        place(&l.map, &camera, &PlaceRequest { object: missing, ..good.clone() }, &PlaceOptions::default());
    assert!(matches!(e, Err(StudioError::Object { .. })), "{:?}", e.err());
    // Good flags without a known length: the object at map scale, with a warning.
    let (_, report) = place(&l.map, &camera, &good, &PlaceOptions::default()).unwrap();
    assert!(report.warnings.iter().any(|w| w.contains("not metric")), "{:?}", report.warnings);
}

#[test]
fn show_frames_are_relocalised_against_the_landmarks_or_reported_lost() {
    let l = learned();
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    let index = markerless_studio::LandmarkIndex::new(&l.map.landmarks);
    let to_world = map_to_world(&l.map, &l.truth);
    let video = l.recording.join("show/tv.mp4");
    let frames = markerless_video::open(&video, &markerless_video::OpenOptions::default()).unwrap();
    let (mut placed, mut lost) = (0, 0);
    for frame in frames.step_by(6) {
        let frame = frame.unwrap();
        let found = match index.localize(
            &frame.image.to_gray(),
            &camera,
            &markerless_studio::LocalizeOptions::default(),
        ) {
            Ok(found) => found,
            Err(e) => {
                // The small learn sequence holds little of the show's first views.
                assert!(matches!(e, StudioError::Lost(_)) && e.to_string().contains("landmarks"), "{e}");
                lost += 1;
                continue;
            }
        };
        let truth = &l.truth.show.tv_frames[frame.index];
        let world_from_cam = found.cam_from_world.inverse();
        let centre_error =
            (to_world.act(&world_from_cam.translation) - Vector3::from(truth.t_world_from_camera)).norm();
        let rotation = to_world.rotation * world_from_cam.rotation;
        let rotation_error =
            rotation_distance(&rotation, &quat_from_wxyz(&truth.q_world_from_camera).unwrap()).to_degrees();
        eprintln!(
            "show frame {}: {found:?}, centre {:.1} mm, rotation {rotation_error:.3}°",
            frame.index,
            1e3 * centre_error
        );
        assert!(
            centre_error < 0.02 && rotation_error < 0.3,
            "frame {}: {:.1} mm, {rotation_error:.3}°",
            frame.index,
            1e3 * centre_error
        );
        placed += 1;
    }
    assert!(placed >= 5, "{placed} show frames relocalised, {lost} lost");
}

#[test]
fn the_show_is_tracked_in_the_map_frame_and_the_object_lands_on_the_true_mask() {
    let l = learned();
    let camera = Camera::from_json_file(&l.recording.join("tv.json")).unwrap();
    let to_world = map_to_world(&l.map, &l.truth);
    // The object where the simulator put it, in the map frame.
    let mut map = l.map.clone();
    let truth_object = &l.truth.object;
    let world_from_object = markerless_geom::Se3::new(
        quat_from_wxyz(&truth_object.q_world_object).unwrap(),
        Vector3::from(truth_object.t_world_object),
    );
    let map_from_world = to_world.inverse();
    map.object = Some(markerless_studio::PlacedObject {
        path: toy_car(),
        world_from_object: markerless_geom::Se3::new(
            map_from_world.rotation * world_from_object.rotation,
            map_from_world.act(&world_from_object.translation),
        ),
        scale: map_from_world.scale,
    });
    let parts = markerless_studio::composite::load_object(&toy_car()).unwrap();
    let mut augmenter = markerless_studio::Augmenter::new(
        &map,
        camera.clone(),
        &parts,
        markerless_studio::AugmentOptions::default(),
    )
    .unwrap();
    let video = l.recording.join("show/tv.mp4");
    let (mut posed, mut tracked, mut worst_mm, mut worst_deg) = (0, 0, 0.0f64, 0.0f64);
    let (mut both, mut any) = (0usize, 0usize);
    for frame in markerless_video::open(&video, &markerless_video::OpenOptions::default()).unwrap() {
        let frame = frame.unwrap();
        let done = augmenter.push(frame).unwrap();
        let Some(pose) = done.cam_from_world else { continue };
        posed += 1;
        tracked += usize::from(done.how == markerless_studio::PoseSource::Tracked);
        let truth = &l.truth.show.tv_frames[done.index];
        let world_from_cam = pose.inverse();
        let centre_error =
            (to_world.act(&world_from_cam.translation) - Vector3::from(truth.t_world_from_camera)).norm();
        let rotation_error = rotation_distance(
            &(to_world.rotation * world_from_cam.rotation),
            &quat_from_wxyz(&truth.q_world_from_camera).unwrap(),
        )
        .to_degrees();
        worst_mm = worst_mm.max(1e3 * centre_error);
        worst_deg = worst_deg.max(rotation_error);
        let true_mask =
            markerless_image::load_gray(&l.recording.join(format!("show/aug_mask/{:06}.png", done.index)))
                .unwrap();
        for (m, t) in done.composite.mask.iter().zip(true_mask.as_slice()) {
            both += usize::from(*m == 255 && *t == 255);
            any += usize::from(*m == 255 || *t == 255);
        }
    }
    let iou = both as f64 / any.max(1) as f64;
    eprintln!("posed {posed} ({tracked} tracked), worst centre {worst_mm:.1} mm, rotation {worst_deg:.3}°, object mask IoU {iou:.3}");
    assert!(posed >= 30 && tracked + 1 >= posed / 2, "posed {posed}, tracked {tracked}");
    assert!(worst_mm < 20.0 && worst_deg < 0.3, "worst centre {worst_mm:.1} mm, rotation {worst_deg:.3}°");
    assert!(iou > 0.7, "object mask IoU {iou:.3}");
}
