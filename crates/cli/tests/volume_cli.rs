//! `markerless volume` as a user runs it: on a small simulated walk (video + IMU) with
//! `--region` and with the published `--method carve-threshold` baseline, without any scale
//! source, and with bad arguments.

mod common;

use common::{json, markerless, path, small_walk, stderr};

#[test]
fn a_small_walk_is_measured_and_the_baseline_and_refusals_are_reported() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("recording");
    small_walk(&rec);
    let gt: serde_json::Value = serde_json::from_slice(&std::fs::read(rec.join("gt.json")).unwrap()).unwrap();
    let truth = gt["volume_m3"].as_f64().unwrap();
    let centroid = &gt["pile"]["centroid"];
    let region = format!("{},{}", centroid[0].as_f64().unwrap(), centroid[1].as_f64().unwrap());
    let (video, camera, imu) = (rec.join("video.mp4"), rec.join("camera.json"), rec.join("imu.csv"));
    let common = ["--video", path(&video), "--camera", path(&camera), "--imu", path(&imu)];

    // The shipped method, with the pile picked by --region (gt.json's frame is the metric
    // frame up to the estimated similarity, so the true centroid lies on the pile).
    let ws = dir.path().join("ws");
    let mut args = vec!["volume"];
    args.extend(common);
    args.extend(["--region", &region, "--out", path(&ws)]);
    let report = json(&args);
    let volume = report["volume_m3"].as_f64().unwrap();
    let [lo, hi] = [0, 1].map(|i| report["volume_ci95_m3"][i].as_f64().unwrap());
    eprintln!("height field: {volume:.3} m³ (95 % {lo:.3}–{hi:.3}) vs {truth:.3} m³");
    assert_eq!(report["method"], "height-field");
    assert!((volume / truth - 1.0).abs() < 0.10, "{volume} m³ vs {truth} m³");
    assert!(lo <= volume && volume <= hi);
    for file in ["report.json", "report.html", "points.ply", "pile.ply", "metric/images.txt"] {
        assert!(ws.join(file).is_file(), "{file} missing");
    }

    // The published colour-threshold carving on the same walk.
    let ws = dir.path().join("carve");
    let mut args = vec!["volume"];
    args.extend(common);
    args.extend(["--method", "carve-threshold", "--out", path(&ws)]);
    let carved = json(&args);
    eprintln!("carve-threshold: {} m³", carved["volume_m3"]);
    assert_eq!(carved["method"], "carve-threshold");
    // The published thresholds often miss a pile (27–1000 % errors): a far-off result says so.
    let carved_m3 = carved["volume_m3"].as_f64().unwrap();
    let warnings = carved["warnings"].as_array().unwrap();
    let warned = warnings.iter().any(|w| w.as_str().unwrap().contains("colour-threshold carving gives"));
    assert!(carved_m3 >= 0.0 && (warned || (carved_m3 / truth - 1.0).abs() < 0.5), "{carved}");

    // No IMU and no ruler: the up-to-scale model is kept and the user told what is missing.
    let ws = dir.path().join("unscaled");
    let out = markerless(&["volume", "--video", path(&video), "--camera", path(&camera), "--out", path(&ws)]);
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(message.contains("--imu") && message.contains("--ruler-length"), "{message}");
    assert!(ws.join("sparse/scene.bin").is_file());
}

#[test]
fn bad_arguments_and_missing_files_are_named() {
    let out =
        markerless(&["volume", "--video", "v.mp4", "--camera", "c.json", "--out", "ws", "--region", "north"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("--region north"), "{}", stderr(&out));

    let out =
        markerless(&["volume", "--video", "v.mp4", "--camera", "c.json", "--out", "ws", "--method", "magic"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("magic"), "{}", stderr(&out));

    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-camera.json");
    let out = markerless(&[
        "volume",
        "--video",
        "v.mp4",
        "--camera",
        path(&missing),
        "--imu",
        "imu.csv",
        "--out",
        path(dir.path()),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let message = stderr(&out);
    assert!(message.starts_with("error: ") && message.contains("no-such-camera.json"), "{message}");
    assert_eq!(message.trim_end().lines().count(), 1, "{message}");
}
