//! The studio commands as a user runs them on a small simulated studio: `simulate studio`,
//! `learn`, then `place` with a known length — the map becomes metric and the table top comes
//! out at its true size — bad `place` flags that leave `map.json` as it was, and `place --serve`
//! driven in headless Chromium (drag, clicks, typing, Save), which writes what its flags write.

mod common;

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use common::{json, path, refused};
use markerless_geom::{quat_from_wxyz, Camera, Se3};
use nalgebra::{Vector2, Vector3};

/// The numbers of a JSON array.
fn numbers(value: &serde_json::Value) -> Vec<f64> {
    value.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

/// world_from_camera of learn TV frame `k` in gt.json.
fn true_pose(gt: &serde_json::Value, k: u32) -> Se3 {
    let pose = &gt["learn"]["tv_frames"][k as usize];
    let q = numbers(&pose["q_world_from_camera"]);
    Se3::new(
        quat_from_wxyz(&[q[0], q[1], q[2], q[3]]).unwrap(),
        Vector3::from_vec(numbers(&pose["t_world_from_camera"])),
    )
}

/// The keyframe of `MAP/tv/images.txt` that sees all four table corners largest (by the
/// simulator's true poses), with the corners' pixels.
fn table_keyframe(map: &Path, gt: &serde_json::Value, camera: &Camera) -> (u32, Vec<Vector2<f64>>) {
    let images = std::fs::read_to_string(map.join("tv/images.txt")).unwrap();
    let keyframes: Vec<u32> = images
        .lines()
        .filter(|l| !l.starts_with('#'))
        .step_by(2)
        .filter_map(|l| l.split_whitespace().nth(9)?.trim_end_matches(".png").parse().ok())
        .collect();
    assert!(!keyframes.is_empty(), "{images}");
    let corners: Vec<Vector3<f64>> =
        gt["table"]["polygon"].as_array().unwrap().iter().map(|c| Vector3::from_vec(numbers(c))).collect();
    keyframes
        .iter()
        .filter_map(|&k| {
            let world_from_cam = true_pose(gt, k);
            let px: Vec<Vector2<f64>> = corners
                .iter()
                .map(|c| camera.project(&world_from_cam.inverse().act(c)))
                .collect::<Option<_>>()?;
            let (w, h) = (camera.width() as f64, camera.height() as f64);
            let inside = px.iter().all(|p| p.x > 12.0 && p.y > 12.0 && p.x < w - 12.0 && p.y < h - 12.0);
            let area = 0.5 * (0..4).map(|i| px[i].perp(&px[(i + 1) % 4])).sum::<f64>().abs();
            inside.then_some((area, k, px))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, k, px)| (k, px))
        .expect("a keyframe sees the whole table")
}

/// A small simulated studio and its learned map, made once for the tests of this file.
struct Learned {
    _dir: tempfile::TempDir,
    rec: PathBuf,
    map: PathBuf,
    gt: serde_json::Value,
    camera: Camera,
}

fn learned() -> &'static Learned {
    static LEARNED: OnceLock<Learned> = OnceLock::new();
    LEARNED.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let rec = dir.path().join("studio");
        json(&[
            "simulate",
            "studio",
            "--seed",
            "2",
            "--width",
            "480",
            "--height",
            "270",
            "--fisheye-size",
            "256",
            "--learn-seconds",
            "8",
            "--show-seconds",
            "2.5",
            "--shadow-resolution",
            "128",
            "--out",
            path(&rec),
        ]);
        let map = dir.path().join("map");
        let learn = |file: &str| rec.join("learn").join(file);
        let learned = json(&[
            "learn",
            "--tv",
            path(&learn("tv.mp4")),
            "--tv-camera",
            path(&rec.join("tv.json")),
            "--tv-frames",
            path(&learn("tv_frames.csv")),
            "--fisheye",
            path(&learn("fisheye.mp4")),
            "--fisheye-camera",
            path(&rec.join("fisheye.json")),
            "--fisheye-frames",
            path(&learn("fisheye_frames.csv")),
            "--out",
            path(&map),
        ]);
        assert!(learned["lamps"].as_u64().unwrap() >= 3, "{learned}");
        let gt = serde_json::from_slice(&std::fs::read(rec.join("gt.json")).unwrap()).unwrap();
        let camera = Camera::from_json_file(&rec.join("tv.json")).unwrap();
        Learned { _dir: dir, rec, map, gt, camera }
    })
}

/// A copy of folder `from` at `to`.
fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

fn toy_car() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/toy_car.obj")
}

#[test]
fn place_makes_the_map_metric_with_the_table_at_its_true_size_and_bad_flags_change_nothing() {
    let l = learned();
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map");
    copy_dir(&l.map, &map);
    let (gt, camera) = (&l.gt, &l.camera);
    let (k, corners) = table_keyframe(&map, gt, camera);
    let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
    let rect = format!("{},{},{},{}", centre.x - 30.0, centre.y - 8.0, 60.0, 16.0);
    let size = &gt["table"]["size"];
    let edge = size[1].as_f64().unwrap(); // corners 0 → 1 run along the table's y side
    let length = format!("{},{},{},{},{edge}", corners[0].x, corners[0].y, corners[1].x, corners[1].y);
    let car = toy_car();
    let keyframe = k.to_string();
    let base = ["place", path(&map), "--keyframe", &keyframe, "--object", path(&car)];
    let before = std::fs::read(map.join("map.json")).unwrap();
    // Bad flags: one clear error each, map.json untouched.
    let with = |extra: &[&'static str]| -> Vec<String> {
        base.iter().map(|s| s.to_string()).chain(extra.iter().map(|s| s.to_string())).collect()
    };
    let refuse = |args: Vec<String>, needle: &str| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&args, needle);
    };
    refuse(with(&["--rect", "470,260,40,40"]), "reaches past");
    let three: Vec<String> = with(&["--rect", "10,10,50"]);
    let out = common::markerless(&three.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.status.code(), Some(2), "a malformed flag is a usage error");
    assert!(common::stderr(&out).contains("give 4 finite numbers"), "{}", common::stderr(&out));
    let mut zero = with(&["--known-length"]);
    zero.extend(["1,2,3,4,0".to_string(), "--rect".to_string(), rect.clone()]);
    refuse(zero, "positive");
    let mut not_key = vec!["place".to_string(), path(&map).to_string(), "--keyframe".into(), "999999".into()];
    not_key.extend(["--object".into(), path(&car).into(), "--rect".into(), rect.clone()]);
    refuse(not_key, "not a keyframe");
    assert_eq!(
        std::fs::read(map.join("map.json")).unwrap(),
        before,
        "a refused place leaves map.json as it was"
    );

    let mut good: Vec<String> = with(&[]);
    good.extend(["--rect".into(), rect, "--known-length".into(), length]);
    let mut all = vec!["--json"];
    all.extend(good.iter().map(String::as_str));
    let out = common::markerless(&all);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let area = report["area"].as_f64().unwrap();
    let true_area = size[0].as_f64().unwrap() * size[1].as_f64().unwrap();
    assert!(
        (area / true_area - 1.0).abs() < 0.15,
        "table region {area:.3} m² against {true_area:.3} m²: {report}"
    );
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(map.join("map.json")).unwrap()).unwrap();
    assert_eq!(written["metres_per_unit"], 1.0);
    assert_eq!(written["object"]["scale"], 1.0);
    assert_eq!(written["plane"]["keyframe"], k);
    let polygon = written["plane"]["polygon"].as_array().unwrap();
    assert!(polygon.len() >= 4, "{polygon:?}");
    let preview = markerless_image::load_rgb(&map.join("preview.png")).unwrap();
    assert_eq!(preview.size(), (480, 270));
}

#[test]
fn the_place_page_driven_in_chromium_saves_what_its_flags_save() {
    let l = learned();
    let dir = tempfile::tempdir().unwrap();
    let (served, flagged) = (dir.path().join("served"), dir.path().join("flagged"));
    copy_dir(&l.map, &served);
    copy_dir(&l.map, &flagged);
    let (k, corners) = table_keyframe(&served, &l.gt, &l.camera);
    let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
    let (origin, ahead) = {
        let o = &l.gt["object"];
        let (t, q) = (numbers(&o["t_world_object"]), numbers(&o["q_world_object"]));
        let origin = Vector3::new(t[0], t[1], t[2]);
        let heading = quat_from_wxyz(&[q[0], q[1], q[2], q[3]]).unwrap() * Vector3::x();
        (origin, origin + heading * 0.3)
    };
    let world_from_cam = true_pose(&l.gt, k);
    let project = |p: &Vector3<f64>| l.camera.project(&world_from_cam.inverse().act(p)).unwrap();
    let (at, toward) = (project(&origin), project(&ahead));
    let edge = l.gt["table"]["size"][1].as_f64().unwrap();
    let plan = serde_json::json!({
        "keyframe": k,
        "rect": [centre.x - 30.0, centre.y - 8.0, 60.0, 16.0],
        "at": [at.x, at.y],
        "toward": [toward.x, toward.y],
        "length": [corners[0].x, corners[0].y, corners[1].x, corners[1].y],
        "metres": edge,
    });
    let plan_file = dir.path().join("plan.json");
    std::fs::write(&plan_file, plan.to_string()).unwrap();

    let car = toy_car();
    let mut server = Command::new(env!("CARGO_BIN_EXE_markerless"))
        .args(["place", path(&served), "--object", path(&car), "--serve", "--port", "0"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(server.stderr.take().unwrap()).lines();
    let line = lines.next().unwrap().unwrap();
    // Keep reading what the server says, so that it never writes into a closed pipe.
    let said = std::thread::spawn(move || lines.map_while(Result::ok).collect::<Vec<String>>());
    let url = line.split_whitespace().nth(1).unwrap_or_default().to_string();
    assert!(url.starts_with("http://127.0.0.1:"), "the server says where it listens: {line}");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/browser/place_in_chromium.py");
    let (out_json, out_png) = (dir.path().join("page.json"), dir.path().join("page.png"));
    let run =
        Command::new("python3").arg(&script).arg(&url).arg(&plan_file).arg(&out_json).arg(&out_png).output();
    let _ = server.kill();
    let _ = server.wait();
    let said = said.join().unwrap();
    assert!(said.iter().any(|l| l.starts_with("saved ")), "the server reports the save: {said:?}");
    let run = run.unwrap();
    assert!(
        run.status.success(),
        "the browser test needs headless chromium (apt-get install -y chromium; .ci/run installs it): {}",
        String::from_utf8_lossy(&run.stderr)
    );
    if let Ok(keep) = std::env::var("STUDIO_TEST_OUT") {
        std::fs::copy(&out_png, Path::new(&keep).join("place_page.png")).unwrap();
    }
    let page: serde_json::Value = serde_json::from_slice(&std::fs::read(&out_json).unwrap()).unwrap();
    assert_eq!(page["loaded"], true, "{page}");
    assert_eq!(page["errors"], serde_json::json!([]), "{page}");
    assert!(page["status"].as_str().unwrap().starts_with("saved map.json"), "{page}");
    assert_eq!(page["preview_width"], 480, "{page}");

    // The flags the page shows, run on the other copy, write the same map.
    let flags = page["flags"].as_str().unwrap().to_string();
    let value = |flag: &str| -> Vec<f64> {
        let words: Vec<&str> = flags.split_whitespace().collect();
        let i = words.iter().position(|w| *w == flag).unwrap_or_else(|| panic!("{flag} in {flags}"));
        words[i + 1].split(',').map(|v| v.parse().unwrap()).collect()
    };
    let rect = value("--rect");
    for (got, want) in rect.iter().zip([centre.x - 30.0, centre.y - 8.0, 60.0, 16.0]) {
        assert!((got - want).abs() < 1.5, "the dragged rectangle {rect:?} is where it was dragged");
    }
    assert!(
        (value("--at")[0] - at.x).abs() < 1.5 && (value("--known-length")[4] - edge).abs() < 1e-9,
        "{flags}"
    );
    let mut args = vec!["place", path(&flagged), "--object", path(&car)];
    args.extend(flags.split_whitespace());
    json(&args);
    for file in ["map.json", "map.bin", "tv/points3D.txt", "tv_poses.csv"] {
        assert!(
            std::fs::read(served.join(file)).unwrap() == std::fs::read(flagged.join(file)).unwrap(),
            "{file} differs between the page's save and its flags"
        );
    }
}

/// The FreeD D1 packets on `listener`, decoded by the published layout, are the poses of
/// `poses.csv` in the placed object's frame, one per posed frame.
fn freed_packets_carry_the_poses(listener: &std::net::UdpSocket, map: &Path, poses: &str) {
    let placed: serde_json::Value =
        serde_json::from_slice(&std::fs::read(map.join("map.json")).unwrap()).unwrap();
    let q = numbers(&placed["object"]["q_world_object"]);
    let world_from_object = Se3::new(
        quat_from_wxyz(&[q[0], q[1], q[2], q[3]]).unwrap(),
        Vector3::from_vec(numbers(&placed["object"]["t_world_object"])),
    );
    listener.set_nonblocking(true).unwrap();
    let mut packets = std::collections::HashMap::new();
    let mut buffer = [0u8; 64];
    while let Ok(n) = listener.recv(&mut buffer) {
        assert_eq!(n, 29, "a D1 message is 29 bytes");
        let m = &buffer[..29];
        assert_eq!(m[0], 0xD1);
        assert_eq!(m.iter().fold(0u8, |s, b| s.wrapping_add(*b)), 0x40, "checksum");
        let field = |k: usize| {
            let v = i32::from_be_bytes([0, m[k], m[k + 1], m[k + 2]]);
            f64::from(if v >= 1 << 23 { v - (1 << 24) } else { v })
        };
        let frame = u16::from_be_bytes([m[26], m[27]]);
        let angles = [field(2), field(5), field(8)].map(|v| v / 32768.0);
        let position = [field(11), field(14), field(17)].map(|v| v / 64.0);
        packets.insert(frame, (angles, position));
    }
    let lines: Vec<&str> = poses.lines().skip(1).collect();
    assert_eq!(packets.len(), lines.len(), "one packet per posed frame");
    for line in lines {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let (angles, position) = packets[&(v[0] as u16)];
        let object_from_cam =
            world_from_object.rotation.inverse() * quat_from_wxyz(&[v[2], v[3], v[4], v[5]]).unwrap();
        let centre = world_from_object.inverse().act(&Vector3::new(v[6], v[7], v[8])) * 1e3;
        for k in 0..3 {
            assert!((position[k] - centre[k]).abs() < 0.02, "frame {}: {position:?} vs {centre}", v[0]);
        }
        let (d, r) = (object_from_cam * Vector3::z(), object_from_cam * Vector3::x());
        let level = Vector3::new(d.y, -d.x, 0.0).normalize();
        let expected = [d.x.atan2(d.y), d.z.asin(), d.dot(&level.cross(&r)).atan2(level.dot(&r))];
        for k in 0..3 {
            assert!((angles[k] - expected[k].to_degrees()).abs() < 1e-4, "frame {}: {angles:?}", v[0]);
        }
    }
}

#[test]
fn augment_composites_every_show_frame_and_refuses_a_video_of_another_camera() {
    let l = learned();
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map");
    copy_dir(&l.map, &map);
    let show = l.rec.join("show/tv.mp4");
    let out = dir.path().join("show");
    // No object placed yet.
    refused(&["augment", path(&map), "--video", path(&show), "--out", path(&out)], "markerless place");
    let (k, corners) = table_keyframe(&map, &l.gt, &l.camera);
    let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
    let rect = format!("{},{},{},{}", centre.x - 30.0, centre.y - 8.0, 60.0, 16.0);
    let keyframe = k.to_string();
    json(&["place", path(&map), "--keyframe", &keyframe, "--rect", &rect, "--object", path(&toy_car())]);
    let other = l.rec.join("learn/fisheye.mp4");
    refused(&["augment", path(&map), "--video", path(&other), "--out", path(&out)], "256x256");
    // A map of another version, and one whose binary part is cut short: one error each, no
    // output folder.
    let old = dir.path().join("old-map");
    copy_dir(&map, &old);
    let text = std::fs::read_to_string(old.join("map.json")).unwrap();
    assert!(text.contains("\"version\": 1"), "{text}");
    std::fs::write(old.join("map.json"), text.replace("\"version\": 1", "\"version\": 2")).unwrap();
    refused(
        &["augment", path(&old), "--video", path(&show), "--out", path(&out)],
        "re-run `markerless learn`",
    );
    std::fs::write(old.join("map.json"), text).unwrap();
    let bin = std::fs::read(old.join("map.bin")).unwrap();
    std::fs::write(old.join("map.bin"), &bin[..bin.len() / 2]).unwrap();
    refused(&["augment", path(&old), "--video", path(&show), "--out", path(&out)], "map.bin");
    let args = ["augment", path(&map), "--video", path(&show), "--out", path(&out), "--freed", "nowhere"];
    refused(&args, "--freed nowhere");
    assert!(!out.exists());

    let listener = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let freed = listener.local_addr().unwrap().to_string();
    let report = json(&[
        "augment",
        path(&map),
        "--video",
        path(&show),
        "--out",
        path(&out),
        "--masks",
        "--freed",
        &freed,
    ]);
    let frames = markerless_video::open(&show, &markerless_video::OpenOptions::default()).unwrap().count();
    assert_eq!(report["frames"], frames, "{report}");
    let written =
        markerless_video::open(&out.join("composite.mp4"), &markerless_video::OpenOptions::default())
            .unwrap();
    assert_eq!(written.info().fps, 25.0);
    assert_eq!(written.count(), frames);
    let lost = report["lost_frames"].as_u64().unwrap() as usize;
    assert!(lost < frames / 2, "{report}");
    let poses = std::fs::read_to_string(out.join("poses.csv")).unwrap();
    assert_eq!(poses.lines().count(), 1 + frames - lost, "{poses}");
    assert!(poses.starts_with("frame,t,qw,qx,qy,qz,cx,cy,cz\n"));
    assert_eq!(std::fs::read_dir(out.join("masks")).unwrap().count(), frames);
    for stage in ["decode", "track", "render", "composite", "encode"] {
        assert!(report["ms_per_frame"][stage].as_f64().unwrap() >= 0.0, "{report}");
    }
    freed_packets_carry_the_poses(&listener, &map, &poses);

    // In a live chain: raw frames in, raw composited frames out; a stream that stops mid-frame
    // gives one error after the frames before it.
    let (w, h) = (l.camera.width() as usize, l.camera.height() as usize);
    let mut raw = Vec::new();
    for frame in
        markerless_video::open(&show, &markerless_video::OpenOptions::default()).unwrap().skip(36).take(6)
    {
        raw.extend(frame.unwrap().image.as_slice().iter().flatten());
    }
    for (input, complete) in [(raw.clone(), true), ([&raw[..], &raw[..w * h]].concat(), false)] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_markerless"))
            .args(["augment", path(&map), "--video", "-", "--out", "-"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let feeder = std::thread::spawn(move || std::io::Write::write_all(&mut stdin, &input));
        let done = child.wait_with_output().unwrap();
        feeder.join().unwrap().unwrap();
        let message = String::from_utf8_lossy(&done.stderr).to_string();
        assert_eq!(done.stdout.len(), 6 * w * h * 3, "six composited frames out: {message}");
        if complete {
            assert!(done.status.success(), "{message}");
        } else {
            assert_eq!(done.status.code(), Some(1), "{message}");
            let last = message.trim_end().lines().last().unwrap_or_default();
            assert!(last.starts_with("error: ") && last.contains("into frame 6"), "{message}");
        }
    }
}
