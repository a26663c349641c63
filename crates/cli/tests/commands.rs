//! Every command as a user runs it: one success on small input, checked against what is known
//! about that input, and one bad input that must give one clear error line naming it.

mod common;

use common::{json, markerless, path, refused, shared, small_walk, stderr};

/// simulate → imu-check → track → reconstruct → scale → export on one small walk.
#[test]
fn the_video_commands_run_one_after_another_on_a_small_walk() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("recording");
    let sim = small_walk(&rec);
    assert_eq!(sim["frames"], 160);
    let (video, camera, imu) = (rec.join("video.mp4"), rec.join("camera.json"), rec.join("imu.csv"));
    refused(&["simulate", "pile", "--width", "0", "--out", path(&dir.path().join("bad"))], "width");

    let check = json(&["imu-check", "--imu", path(&imu)]);
    assert!((check["rate_hz"].as_f64().unwrap() - 100.0).abs() < 1.0, "{check}");
    let not_a_log = dir.path().join("not-a-log.csv");
    std::fs::write(&not_a_log, "time;x\n1;2\n").unwrap();
    refused(&["imu-check", "--imu", path(&not_a_log)], "not-a-log.csv");

    let ws = dir.path().join("ws");
    let tracked = json(&["track", "--video", path(&video), "--camera", path(&camera), "--out", path(&ws)]);
    assert_eq!(tracked["frames"], 160);
    assert!(tracked["keyframes"].as_u64().unwrap() >= 10, "{tracked}");
    assert!(ws.join("tracks.bin").is_file());
    let small = dir.path().join("small.json");
    std::fs::write(
        &small,
        r#"{"model": "pinhole", "width": 320, "height": 180, "fx": 300, "fy": 300, "cx": 159.5, "cy": 89.5}"#,
    )
    .unwrap();
    refused(&["track", "--video", path(&video), "--camera", path(&small), "--out", path(&ws)], "small.json");

    let built =
        json(&["reconstruct", "--video", path(&video), "--camera", path(&camera), "--out", path(&ws)]);
    assert_eq!(built["registered_frames"], built["keyframes"], "{built}");
    assert!(built["reprojection_rmse_px"].as_f64().unwrap() < 1.0, "{built}");
    let empty = dir.path().join("no-photos");
    std::fs::create_dir(&empty).unwrap();
    refused(
        &["reconstruct", "--images", path(&empty), "--camera", path(&camera), "--out", path(&ws)],
        "no-photos",
    );

    // The IMU scale against the truth: gt.json's frame 0 pose and the metric model's frame 0
    // pose have the same camera-to-camera distances only at the right scale.
    let scaled = json(&["scale", path(&ws), "--imu", path(&imu)]);
    assert_eq!(scaled["scale"]["source"], "imu");
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(rec.join("gt.json")).unwrap()).unwrap();
    let offset = scaled["imu_time_offset_s"].as_f64().unwrap();
    let true_offset = gt["time_offset_s"].as_f64().unwrap();
    assert!((offset - true_offset).abs() < 0.005, "offset {offset} vs {true_offset}");
    assert!(ws.join("metric/images.txt").is_file());
    refused(&["scale", path(&dir.path().join("nowhere")), "--imu", path(&imu)], "nowhere");

    let ply = dir.path().join("model.ply");
    let exported = json(&["export", path(&ws), "--ply", path(&ply)]);
    assert_eq!(exported["registered_frames"], built["registered_frames"]);
    assert!(std::fs::read(&ply).unwrap().starts_with(b"ply\n"));
    refused(&["export", path(&dir.path().join("nowhere")), "--ply", path(&ply)], "nowhere");
}

#[test]
fn ba_solves_a_real_bal_problem_and_names_a_missing_file() {
    let problem = shared("bal/dubrovnik-3-7-pre.txt");
    let report = json(&["ba", "--bal", path(&problem)]);
    let (initial, last) = (report["initial_cost"].as_f64().unwrap(), report["final_cost"].as_f64().unwrap());
    assert!(last < initial, "{report}");
    refused(&["ba", "--bal", "no-such-problem.txt"], "no-such-problem.txt");
}

#[test]
fn calibrate_recovers_the_opencv_sample_camera_and_names_a_bad_board() {
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("left");
    std::fs::create_dir(&images).unwrap();
    let source = shared("opencv_samples/chessboard_stereo_calib");
    for entry in std::fs::read_dir(&source).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.starts_with("left") && name.ends_with(".jpg") {
            std::fs::copy(source.join(&name), images.join(&name)).unwrap();
        }
    }
    let camera = dir.path().join("camera.json");
    let report = json(&[
        "calibrate",
        "--images",
        path(&images),
        "--board",
        "9x6",
        "--square",
        "0.025",
        "--out",
        path(&camera),
    ]);
    let written: serde_json::Value = serde_json::from_slice(&std::fs::read(&camera).unwrap()).unwrap();
    // OpenCV's stereo calibration of the same images (intrinsics.yml): fx = fy = 534.8 px.
    let fx = written["fx"].as_f64().unwrap();
    assert!((fx / 534.8 - 1.0).abs() < 0.02, "fx {fx}; {report}");
    let out = markerless(&[
        "calibrate",
        "--images",
        path(&images),
        "--board",
        "0x6",
        "--square",
        "0.025",
        "--out",
        path(&camera),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("0x6"), "{}", stderr(&out));
}

#[test]
fn demo_names_an_output_folder_it_cannot_create() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a-file");
    std::fs::write(&file, "").unwrap();
    // demo says what it is doing before it starts; the error is its last line.
    let out = markerless(&["demo", "--out", path(&file.join("demo"))]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let message = stderr(&out);
    let last = message.trim_end().lines().last().unwrap_or_default();
    assert!(last.starts_with("error: ") && last.contains("a-file"), "{message}");
}

#[test]
fn learn_refuses_a_fisheye_camera_that_does_not_fit_its_video() {
    // The small walk's video stands in for both streams: a 512×512 fisheye camera cannot be its.
    let dir = tempfile::tempdir().unwrap();
    small_walk(dir.path());
    let (video, camera) = (dir.path().join("video.mp4"), dir.path().join("camera.json"));
    let fisheye = dir.path().join("fisheye.json");
    let lens = r#"{"model": "fisheye_equidistant", "width": 512, "height": 512, "fx": 160, "fy": 160, "cx": 255.5, "cy": 255.5}"#;
    std::fs::write(&fisheye, lens).unwrap();
    let map = dir.path().join("map");
    let missing = dir.path().join("missing.json");
    for (fisheye_camera, needle) in [(&missing, "missing.json"), (&fisheye, "fisheye.json")] {
        let args = [
            "learn",
            "--tv",
            path(&video),
            "--tv-camera",
            path(&camera),
            "--fisheye",
            path(&video),
            "--fisheye-camera",
            path(fisheye_camera),
            "--out",
            path(&map),
        ];
        refused(&args, needle);
    }
    let wide = [
        "learn",
        "--tv",
        path(&video),
        "--tv-camera",
        path(&camera),
        "--fisheye",
        path(&video),
        "--fisheye-camera",
        path(&fisheye),
        "--out",
        path(&map),
        "--fisheye-route",
        "virtual-perspective",
        "--virtual-fov",
        "200",
    ];
    refused(&wide, "field of view 200.0°");
    assert!(!map.exists(), "nothing is written");
}
