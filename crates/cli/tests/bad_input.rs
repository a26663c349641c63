//! The bad-input table: the inputs of a careless user, one row each, every one refused with exit
//! code 1 (2 when argument parsing catches it) and one `error:` line naming the file or field,
//! before any expensive stage and within a time limit, leaving `--out` as it was. Fixtures are
//! tiny and made here: a few 64×48 frames or clips, short IMU logs, one small walk.

mod common;

use std::path::{Path, PathBuf};

use common::{markerless_within, path, shared, stderr};
use markerless_image::{save_rgb, RgbImage};

/// Longest any refusal may take, s (they all come before the expensive stages).
const LIMIT_S: u64 = 30;

/// Every file under `dir` with its bytes, sorted; empty when `dir` does not exist.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut files = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for entry in entries {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
                files.push((p, Vec::new()));
            } else {
                let bytes = std::fs::read(&p).unwrap();
                files.push((p, bytes));
            }
        }
    }
    files.sort();
    files
}

/// Runs `args`, which must fail with `code` and an `error:` line containing every `needle` (the
/// only line for code 1), leaving `out` exactly as it was (absent stays absent).
fn refused(args: &[&str], code: i32, needles: &[&str], out: &Path) {
    let existed = out.exists();
    let before = snapshot(out);
    let run = markerless_within(LIMIT_S, args);
    let message = stderr(&run);
    assert_eq!(run.status.code(), Some(code), "markerless {args:?}: {message}");
    let first = message.lines().next().unwrap_or_default();
    assert!(first.starts_with("error: "), "markerless {args:?}: {message}");
    for needle in needles {
        assert!(first.contains(needle), "markerless {args:?}: no {needle:?} in {message}");
    }
    if code == 1 {
        assert_eq!(message.trim_end().lines().count(), 1, "markerless {args:?}: {message}");
    }
    assert_eq!(out.exists(), existed, "markerless {args:?} created or removed {}", out.display());
    assert!(snapshot(out) == before, "markerless {args:?} changed {}", out.display());
}

/// The rows of a hand-held phone's IMU log at 100 Hz over `seconds`: `[t, gx, gy, gz, ax, ay, az]`
/// in s, rad/s and m/s², gravity along +y.
fn walk_rows(seconds: f64) -> Vec<[f64; 7]> {
    (0..(seconds * 100.0) as usize)
        .map(|i| {
            let t = i as f64 * 0.01;
            [t, 0.3 * t.sin(), 0.2 * (0.7 * t).cos(), 0.05, 0.4 * (2.0 * t).sin(), 9.81 + 0.3 * t.cos(), 0.1]
        })
        .collect()
}

/// Writes `rows` under `header` as CSV; returns the path.
fn write_log(dir: &Path, name: &str, header: &str, rows: &[[f64; 7]]) -> PathBuf {
    let mut text = format!("{header}\n");
    for r in rows {
        let fields: Vec<String> = r.iter().map(|v| format!("{v:?}")).collect();
        text.push_str(&fields.join(","));
        text.push('\n');
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const HEADER: &str = "t,gx,gy,gz,ax,ay,az";

/// The clean log with every row changed by `f`.
fn altered(dir: &Path, name: &str, f: impl Fn(&mut [f64; 7])) -> PathBuf {
    let mut rows = walk_rows(20.0);
    rows.iter_mut().for_each(f);
    write_log(dir, name, HEADER, &rows)
}

/// The IMU logs in wrong units or with wrong values, and what their refusal must name.
fn bad_logs(dir: &Path) -> Vec<(PathBuf, &'static str)> {
    let euroc = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],\
                 a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]";
    let mut euroc_rows = walk_rows(20.0);
    euroc_rows.iter_mut().for_each(|r| r[0] += 1403715273.262); // seconds, not nanoseconds
    let mut spike = walk_rows(20.0);
    spike[500][4] = 1e300;
    let nan = write_log(dir, "nan.csv", HEADER, &walk_rows(20.0));
    let text = std::fs::read_to_string(&nan).unwrap().replacen("\n0.01,", "\n0.01,NaN,", 1);
    std::fs::write(&nan, text).unwrap();
    vec![
        (altered(dir, "ms.csv", |r| r[0] *= 1000.0), "the times look like milliseconds"),
        (write_log(dir, "euroc-seconds.csv", euroc, &euroc_rows), "header promises nanoseconds"),
        (altered(dir, "deg.csv", |r| r[1..4].iter_mut().for_each(|g| *g = g.to_degrees())), "deg/s"),
        (write_log(dir, "two.csv", HEADER, &walk_rows(0.02)), "only 2 samples"),
        (write_log(dir, "spike.csv", HEADER, &spike), "accelerometer axis reads 1.000e300 at t = 5.000000 s"),
        (altered(dir, "in-g.csv", |r| r[4..].iter_mut().for_each(|a| *a /= 9.81)), "in g, not m/s²"),
        (altered(dir, "linear.csv", |r| r[5] -= 9.81), "gravity removed"),
        (nan, "nan.csv:3: column 2 is NaN"),
    ]
}

#[test]
fn imu_check_refuses_logs_in_wrong_units() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("untouched");
    for (log, needle) in bad_logs(dir.path()) {
        let name = log.file_name().unwrap().to_str().unwrap().to_owned();
        refused(&["imu-check", "--imu", path(&log)], 1, &[&name, needle], &out);
    }
    let clean = write_log(dir.path(), "clean.csv", HEADER, &walk_rows(20.0));
    let run = markerless_within(LIMIT_S, &["imu-check", "--imu", path(&clean)]);
    assert!(run.status.success(), "{}", stderr(&run));
}

/// Writes `frames` 64×48 pictures into a new folder `name`: a seeded noise texture shifted right
/// by `step` pixels per frame (0: a static camera).
fn frame_folder(dir: &Path, name: &str, frames: usize, step: usize) -> PathBuf {
    let folder = dir.join(name);
    std::fs::create_dir(&folder).unwrap();
    let mut state = 12345u32;
    let texture: Vec<u8> = (0..128 * 48)
        .map(|_| {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            (state >> 24) as u8
        })
        .collect();
    for f in 0..frames {
        let pixels = (0..48)
            .flat_map(|y| (0..64).map(move |x| (x, y)))
            .map(|(x, y)| {
                // Blocks of 4×4 texels give corners KLT can follow.
                let v = texture[(y / 4) * 128 + (x + f * step) / 4];
                [v, v, v]
            })
            .collect();
        let image = RgbImage::from_vec(64, 48, pixels).unwrap();
        save_rgb(&image, &folder.join(format!("{f:04}.png"))).unwrap();
    }
    folder
}

/// A 64×48 pinhole `camera.json` with `extra` spliced into its object.
fn camera(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let p = dir.join(name);
    let text = format!(
        r#"{{"model": "pinhole", "width": 64, "height": 48, "fx": 60.0, "fy": 60.0, "cx": 31.5, "cy": 23.5{extra}}}"#
    );
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn video_commands_refuse_bad_videos_cameras_and_outputs_before_tracking() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cam = camera(d, "camera.json", "");
    let moving = frame_folder(d, "moving", 6, 2);
    let out = d.join("ws");
    let p = path;
    for (name, extra, needle) in [
        ("skew.json", r#", "skew": 5"#, "field `skew` is not a camera.json field"),
        ("twice.json", r#", "fx": 61.0"#, "field `fx` appears twice"),
    ] {
        let c = camera(d, name, extra);
        refused(
            &["track", "--video", p(&moving), "--camera", p(&c), "--out", p(&out)],
            1,
            &[name, needle],
            &out,
        );
    }
    let tele = d.join("tele.json");
    std::fs::write(&tele, std::fs::read_to_string(&cam).unwrap().replace("\"fx\": 60.0", "\"fx\": 1e9"))
        .unwrap();
    let needles = ["tele.json", "field `fx` = 1000000000.0", "no lens's focal length"];
    refused(&["track", "--video", p(&moving), "--camera", p(&tele), "--out", p(&out)], 1, &needles, &out);
    let missing = d.join("nope.json");
    let needles = ["nope.json", "check the path", "markerless calibrate"];
    refused(&["track", "--video", p(&moving), "--camera", p(&missing), "--out", p(&out)], 1, &needles, &out);

    // Videos nothing can be tracked in, each named with the reason.
    let flat = d.join("flat");
    std::fs::create_dir(&flat).unwrap();
    for f in 0..3 {
        save_rgb(
            &RgbImage::from_vec(64, 48, vec![[90, 90, 90]; 64 * 48]).unwrap(),
            &flat.join(format!("{f}.png")),
        )
        .unwrap();
    }
    let single = frame_folder(d, "single", 1, 0);
    let still = frame_folder(d, "still", 6, 0);
    let bmp = frame_folder(d, "with-bmp", 3, 2);
    std::fs::write(bmp.join("0003.bmp"), b"BM").unwrap();
    let png_as_mp4 = d.join("picture.mp4");
    std::fs::copy(single.join("0000.png"), &png_as_mp4).unwrap();
    let nothing = d.join("nothing.mp4");
    let cases: [(&Path, &[&str]); 6] = [
        (&flat, &["flat", "no corner could be tracked"]),
        (&single, &["single", "only 1 frame"]),
        (&still, &["still", "there is no camera motion"]),
        (&bmp, &["0003.bmp", "convert the folder's frames to PNG or JPEG"]),
        (&png_as_mp4, &["picture.mp4", "PNG picture, not a video"]),
        (&nothing, &["nothing.mp4", "check the path"]),
    ];
    for (video, needles) in cases {
        for command in ["track", "reconstruct"] {
            refused(&[command, "--video", p(video), "--camera", p(&cam), "--out", p(&out)], 1, needles, &out);
        }
    }
    let args = ["track", "--video", p(&moving), "--camera", p(&cam), "--out", p(&out), "--max-corners", "0"];
    refused(&args, 2, &["--max-corners", "at least 1"], &out);

    // An --out that cannot be a folder is refused before tracking.
    let file = d.join("a-file");
    std::fs::write(&file, "keep").unwrap();
    let beyond = file.join("ws");
    for command in ["track", "reconstruct"] {
        let args = [command, "--video", p(&moving), "--camera", p(&cam), "--out", p(&beyond)];
        refused(&args, 1, &["a-file", "a file is in the way"], &file);
    }
    // The moving folder itself tracks: the refusals above are about the input, not the fixture.
    let run =
        markerless_within(LIMIT_S, &["track", "--video", p(&moving), "--camera", p(&cam), "--out", p(&out)]);
    assert!(run.status.success(), "{}", stderr(&run));
}

#[test]
fn ba_refuses_wrong_counts_and_trailing_data_and_bounds_threads() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(shared("bal/dubrovnik-3-7-pre.txt")).unwrap();
    assert!(text.starts_with("3 7 19\n"));
    let fewer = dir.path().join("fewer.txt");
    std::fs::write(&fewer, text.replacen("3 7 19", "3 7 10", 1)).unwrap();
    let needles = ["fewer.txt: line 36", "36 values", "10 observations) are smaller than the file's data"];
    refused(&["ba", "--bal", path(&fewer)], 1, &needles, dir.path());
    let trailing = dir.path().join("trailing.txt");
    std::fs::write(&trailing, format!("{text}1 2 3\n")).unwrap();
    refused(
        &["ba", "--bal", path(&trailing)],
        1,
        &["trailing.txt: line 81", "3 values (\"1\" first) remain"],
        dir.path(),
    );
    let more = dir.path().join("more.txt");
    std::fs::write(&more, text.replacen("3 7 19", "3 7 30", 1)).unwrap();
    // Counts larger than the data: camera values are read as observations and refused.
    refused(
        &["ba", "--bal", path(&more)],
        1,
        &["more.txt: line 23, observation 19 camera index"],
        dir.path(),
    );

    // 100000 threads ran past 20 s; they are clamped to the machine's cores with a note.
    let problem = shared("bal/problem-49-7776-pre.txt");
    let run = markerless_within(
        60,
        &["--json", "ba", "--bal", path(&problem), "--threads", "100000", "--max-iterations", "2"],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let cores = std::thread::available_parallelism().unwrap().get();
    let note = format!("note: --threads 100000 is more than the machine's {cores} cores; using {cores}");
    assert!(stderr(&run).contains(&note), "{}", stderr(&run));
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(report["summary"]["num_threads"], cores);
}

#[test]
fn volume_checks_every_input_before_tracking_and_leaves_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cam = camera(d, "camera.json", "");
    let video = frame_folder(d, "video", 6, 2);
    let out = d.join("ws");
    let p = path;
    let base = ["volume", "--video", p(&video), "--camera", p(&cam), "--out", p(&out)];
    for (log, needle) in bad_logs(d) {
        let name = log.file_name().unwrap().to_str().unwrap().to_owned();
        let args: Vec<&str> = base.iter().copied().chain(["--imu", p(&log)]).collect();
        refused(&args, 1, &[&name, needle], &out);
    }
    let shifted = altered(d, "shifted.csv", |r| r[0] += 10000.0);
    let args: Vec<&str> = base.iter().copied().chain(["--imu", p(&shifted)]).collect();
    refused(
        &args,
        1,
        &["shifted.csv", "the log covers 10000.000–10019.990 s but the video's frames are at"],
        &out,
    );
    let args: Vec<&str> = base.iter().copied().chain(["--ruler-length", "-1"]).collect();
    refused(&args, 2, &["--ruler-length", "not a positive length in metres"], &out);
    let clean = write_log(d, "clean.csv", HEADER, &walk_rows(20.0));
    let nowhere = d.join("nowhere.mp4");
    let args = ["volume", "--video", p(&nowhere), "--camera", p(&cam), "--imu", p(&clean), "--out", p(&out)];
    refused(&args, 1, &["nowhere.mp4", "check the path"], &out);
    let twice = camera(d, "twice.json", r#", "cx": 30"#);
    let args = ["volume", "--video", p(&video), "--camera", p(&twice), "--imu", p(&clean), "--out", p(&out)];
    refused(&args, 1, &["twice.json", "`cx` appears twice"], &out);
}

#[test]
fn arguments_that_would_be_ignored_are_refused_and_help_says_where_inputs_come_from() {
    let dir = tempfile::tempdir().unwrap();
    let ply = dir.path().join("x.ply");
    refused(&["export", path(dir.path()), "--ply", path(&ply), "--binary"], 2, &["--binary"], &ply);
    let help = |args: &[&str]| String::from_utf8_lossy(&markerless_within(LIMIT_S, args).stdout).into_owned();
    let scale = help(&["scale", "--help"]);
    assert!(scale.contains("Needs --imu") && scale.contains("--ruler-length M with --video V"), "{scale}");
    for command in ["track", "reconstruct", "volume"] {
        let text = help(&[command, "--help"]);
        assert!(text.contains("from `markerless calibrate`"), "{command} --help: {text}");
    }
    assert!(help(&["--help"]).contains("First run on your own video"));
}

/// One small walk (240×136, 16 s at 10 fps) reconstructed into a workspace, then the scale stage
/// given wrong logs (they used to hang or answer wrongly), then another run's tracks or an edited
/// model in it (recognised by `stages.json`), then a failed `reconstruct` over it.
#[test]
fn a_workspace_never_mixes_old_and_new_results() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rec = d.join("walk");
    let sim = ["simulate", "pile", "--seed", "3", "--width", "240", "--height", "136", "--seconds", "16"];
    let mut args = sim.to_vec();
    args.extend(["--fps", "10", "--format", "mp4", "--out", path(&rec)]);
    assert!(markerless_within(120, &args).status.success());
    let (video, cam) = (rec.join("video.mp4"), rec.join("camera.json"));
    let ws = d.join("ws");
    let build = ["reconstruct", "--video", path(&video), "--camera", path(&cam), "--out", path(&ws)];
    let run = markerless_within(180, &build);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(markerless_within(LIMIT_S, &["scale", path(&ws), "--imu", path(&rec.join("imu.csv"))])
        .status
        .success());
    assert!(ws.join("metric/scene.bin").is_file());

    // The walk's own log in ms (ran forever), shifted by 10000 s (answered an offset of 10000 s),
    // in deg/s (answered "system is singular"): each refused at once, the workspace untouched.
    let rows: Vec<[f64; 7]> = std::fs::read_to_string(rec.join("imu.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            std::array::from_fn(|i| v[i])
        })
        .collect();
    let changed = |name: &str, f: fn(&mut [f64; 7])| {
        let mut r = rows.clone();
        r.iter_mut().for_each(f);
        write_log(d, name, HEADER, &r)
    };
    let cases = [
        (changed("ms.csv", |r| r[0] *= 1000.0), "the times look like milliseconds"),
        (changed("shifted.csv", |r| r[0] += 10000.0), "the log covers 10000.000"),
        (changed("deg.csv", |r| r[1..4].iter_mut().for_each(|g| *g = g.to_degrees())), "in deg/s, not rad/s"),
    ];
    for (log, needle) in &cases {
        refused(
            &["scale", path(&ws), "--imu", path(log)],
            1,
            &[log.file_name().unwrap().to_str().unwrap(), needle],
            &ws,
        );
    }

    // The walk at 64×48: another run.
    let small = d.join("small");
    let mut args = sim.to_vec();
    args[4..8].copy_from_slice(&["--width", "64", "--height", "48"]);
    args.extend(["--fps", "10", "--format", "mp4", "--out", path(&small)]);
    assert!(markerless_within(120, &args).status.success());
    let (tiny, tiny_cam) = (small.join("video.mp4"), small.join("camera.json"));

    // Its tracks.bin copied over the workspace's, or the workspace's model edited: the commands
    // that read the workspace refuse with one line naming the file, and change nothing.
    let other = d.join("other");
    let run = markerless_within(
        LIMIT_S,
        &["track", "--video", path(&tiny), "--camera", path(&tiny_cam), "--out", path(&other)],
    );
    assert!(run.status.success(), "{}", stderr(&run));
    let (tracks, scene) = (ws.join("tracks.bin"), ws.join("sparse/scene.bin"));
    let (own_tracks, own_scene) = (std::fs::read(&tracks).unwrap(), std::fs::read(&scene).unwrap());
    let mut flipped = own_scene.clone();
    flipped[40] ^= 1;
    let ply = d.join("model.ply");
    let imu = rec.join("imu.csv");
    let rerun = "run `markerless reconstruct` again or use a fresh --out";
    let another = format!("{} was made from another tracks.bin", ws.join("sparse/").display());
    let edited = format!("{} is not the file `markerless reconstruct` wrote here", scene.display());
    let rows = [
        (&tracks, std::fs::read(other.join("tracks.bin")).unwrap(), &another, own_tracks),
        (&scene, flipped, &edited, own_scene),
    ];
    for (file, bytes, needle, own) in rows {
        std::fs::write(file, bytes).unwrap();
        refused(&["scale", path(&ws), "--imu", path(&imu)], 1, &[needle.as_str(), rerun], &ws);
        refused(&["export", path(&ws), "--ply", path(&ply)], 1, &[needle.as_str(), rerun], &ws);
        assert!(!ply.exists());
        std::fs::write(file, own).unwrap();
    }
    // A workspace from before the record (no stages.json) is read as it is.
    std::fs::remove_file(ws.join("stages.json")).unwrap();
    let run = markerless_within(LIMIT_S, &["export", path(&ws), "--ply", path(&ply)]);
    assert!(run.status.success(), "{}", stderr(&run));
    std::fs::remove_file(&ply).unwrap();

    // A reconstruct that fails in mapping (the walk at 64×48: too few common tracks) over the
    // workspace: its new tracks.bin must not sit beside the old sparse/ and metric/, and nothing
    // half-written stays.
    let old_tracks = std::fs::read(ws.join("tracks.bin")).unwrap();
    let run = markerless_within(
        LIMIT_S,
        &["reconstruct", "--video", path(&tiny), "--camera", path(&tiny_cam), "--out", path(&ws)],
    );
    assert_eq!(run.status.code(), Some(1), "{}", stderr(&run));
    assert_ne!(std::fs::read(ws.join("tracks.bin")).unwrap(), old_tracks);
    let mut left: Vec<String> =
        std::fs::read_dir(&ws).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    left.sort();
    assert_eq!(left, ["stages.json", "tracks.bin"], "{left:?}");
    refused(&["export", path(&ws), "--ply", path(&ply)], 1, &["scene.bin", "check the path"], &ply);
}
