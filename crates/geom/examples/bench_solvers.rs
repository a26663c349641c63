//! Times and scores the geometry solvers on the problems written by `bench/geom/gen_problems.py`
//! (the same files PoseLib solves in `bench/geom/poselib_bench.py`); writes a JSON summary.
//!
//! Usage: `bench_solvers PROBLEM_DIR OUT.json [--smoke]` (`--smoke`: a few problems, no timing
//! repetitions, for CI). Times are CPU time of the calling thread, fastest of several
//! repetitions.

use markerless_geom::absolute_pose::p3p;
use markerless_geom::robust::{
    ransac, AbsolutePoseEstimator, ImageUnits, RansacOptions, RelativePoseEstimator,
};
use markerless_geom::two_view::{
    essential_8point, homography_dlt, relative_pose_5point, relative_pose_from_essential,
};
use markerless_geom::{angle_between, Camera, Se3};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde_json::{json, Value};
use std::error::Error;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

type Res<T> = Result<T, Box<dyn Error>>;
/// A P3P problem: bearings, world points, true pose.
type P3pItem = ([Vector3<f64>; 3], [Vector3<f64>; 3], Se3);
/// A relative-pose problem: bearings in view 1 and 2, true `cam2_from_cam1`.
type RelItem = (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Se3);
/// What a RANSAC problem gives besides the pixels of (the second) view: world points, or the
/// pixels of view 1.
enum RansacInput {
    Absolute(Vec<Vector3<f64>>),
    Relative(Vec<Vector2<f64>>),
}
/// A RANSAC problem: input, pixels, true pose.
type RansacItem = (RansacInput, Vec<Vector2<f64>>, Se3);
/// A homography problem: pixels in view 1 and 2, true unit-norm H.
type HomItem = (Vec<Vector2<f64>>, Vec<Vector2<f64>>, Matrix3<f64>);

fn vec3s(v: &Value) -> Res<Vec<Vector3<f64>>> {
    let rows = v.as_array().ok_or("expected an array of 3-vectors")?;
    rows.iter()
        .map(|r| {
            let a: Vec<f64> = serde_json::from_value(r.clone())?;
            Ok(Vector3::new(a[0], a[1], a[2]))
        })
        .collect()
}

fn vec2s(v: &Value) -> Res<Vec<Vector2<f64>>> {
    let rows = v.as_array().ok_or("expected an array of 2-vectors")?;
    rows.iter()
        .map(|r| {
            let a: Vec<f64> = serde_json::from_value(r.clone())?;
            Ok(Vector2::new(a[0], a[1]))
        })
        .collect()
}

fn mat3(v: &Value) -> Res<Matrix3<f64>> {
    let a: Vec<f64> = serde_json::from_value(v.clone())?;
    Ok(Matrix3::from_row_slice(&a))
}

/// Ground-truth pose of a problem.
fn truth(p: &Value) -> Res<Se3> {
    let r = mat3(&p["R"])?;
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Se3::new(q, vec3s(&json!([p["t"]]))?[0]))
}

fn rot_err_deg(a: &Se3, b: &Se3) -> f64 {
    markerless_geom::rotation_distance(&a.rotation, &b.rotation).to_degrees()
}

fn load(dir: &Path, name: &str, smoke: bool) -> Res<Vec<Value>> {
    let text = std::fs::read_to_string(dir.join(format!("{name}.json")))
        .map_err(|e| format!("{}: {e} (run bench/geom/gen_problems.py first)", dir.join(name).display()))?;
    let mut problems: Vec<Value> =
        serde_json::from_value(serde_json::from_str::<Value>(&text)?["problems"].clone())?;
    if smoke {
        problems.truncate(5);
    }
    Ok(problems)
}

/// CPU seconds used so far by the calling thread (Linux `/proc/thread-self/schedstat`, updated at
/// scheduler ticks, so only differences over many milliseconds are meaningful), so that other
/// jobs on a shared machine do not inflate the timings; wall-clock seconds elsewhere.
fn thread_seconds(wall_start: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or_else(|| wall_start.elapsed().as_secs_f64(), |ns| ns * 1e-9)
}

/// Repetitions of every timing; the fastest is reported.
const REPETITIONS: usize = 5;

/// CPU seconds per call of `f` over `items`: each of [`REPETITIONS`] passes repeats the list for
/// at least `min_seconds / REPETITIONS`; the fastest pass counts.
fn timed<T, R>(items: &[T], min_seconds: f64, mut f: impl FnMut(&T) -> R) -> f64 {
    let wall = Instant::now();
    let mut best = f64::INFINITY;
    for _ in 0..REPETITIONS {
        let start = thread_seconds(wall);
        let mut reps = 0;
        loop {
            for it in items {
                black_box(f(it));
            }
            reps += 1;
            let elapsed = thread_seconds(wall) - start;
            if elapsed >= min_seconds / REPETITIONS as f64 {
                best = best.min(elapsed / (reps * items.len()) as f64);
                break;
            }
        }
    }
    best
}

fn summary(time: f64, errs: &mut [f64]) -> Value {
    errs.sort_by(f64::total_cmp);
    let success = errs.iter().filter(|&&e| e < 1e-4).count() as f64 / errs.len() as f64;
    json!({"time_us": time * 1e6, "median_err": errs[errs.len() / 2], "success": success})
}

fn main() -> Res<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: bench_solvers PROBLEM_DIR OUT.json [--smoke]".into());
    }
    let (dir, out) = (Path::new(&args[1]), Path::new(&args[2]));
    let smoke = args.iter().any(|a| a == "--smoke");
    let min_seconds = if smoke { 0.0 } else { 1.0 };
    let mut result = serde_json::Map::new();
    result.insert("tool".into(), json!("markerless-geom"));

    // P3P: error = min over solutions of max(rotation °, |t − t_gt|).
    let items: Vec<P3pItem> = load(dir, "p3p", smoke)?
        .iter()
        .map(|p| {
            let (b, x) = (vec3s(&p["bearings"])?, vec3s(&p["points"])?);
            Ok(([b[0], b[1], b[2]], [x[0], x[1], x[2]], truth(p)?))
        })
        .collect::<Res<_>>()?;
    let time = timed(&items, min_seconds, |(b, x, _)| p3p(b, x));
    let mut errs: Vec<f64> = items
        .iter()
        .map(|(b, x, gt)| {
            p3p(b, x)
                .unwrap_or_default()
                .iter()
                .map(|s| rot_err_deg(s, gt).max((s.translation - gt.translation).norm()))
                .fold(180.0, f64::min)
        })
        .collect();
    result.insert("p3p".into(), summary(time, &mut errs));

    // Relative pose: error = min over solutions of max(rotation °, translation direction °).
    let rel_err = |poses: &[Se3], gt: &Se3| {
        poses
            .iter()
            .map(|s| rot_err_deg(s, gt).max(angle_between(&s.translation, &gt.translation).to_degrees()))
            .fold(180.0, f64::min)
    };
    for (name, n) in [("relpose5", 5), ("relpose8", 8)] {
        let items: Vec<RelItem> = load(dir, name, smoke)?
            .iter()
            .map(|p| Ok((vec3s(&p["b1"])?, vec3s(&p["b2"])?, truth(p)?)))
            .collect::<Res<_>>()?;
        let solve = |b1: &[Vector3<f64>], b2: &[Vector3<f64>]| -> Vec<Se3> {
            if n == 5 {
                relative_pose_5point(b1, b2).unwrap_or_default()
            } else {
                essential_8point(b1, b2)
                    .and_then(|e| relative_pose_from_essential(&e, b1, b2))
                    .map(|p| vec![p])
                    .unwrap_or_default()
            }
        };
        let time = timed(&items, min_seconds, |(b1, b2, _)| solve(b1, b2));
        let mut errs: Vec<f64> = items.iter().map(|(b1, b2, gt)| rel_err(&solve(b1, b2), gt)).collect();
        result.insert(name.into(), summary(time, &mut errs));
    }

    // Homography from four pixel pairs: error = Frobenius distance of unit-norm H up to sign.
    let items: Vec<HomItem> = load(dir, "homography4", smoke)?
        .iter()
        .map(|p| Ok((vec2s(&p["x1"])?, vec2s(&p["x2"])?, mat3(&p["H"])?)))
        .collect::<Res<_>>()?;
    let time = timed(&items, min_seconds, |(x1, x2, _)| homography_dlt(x1, x2));
    let mut errs: Vec<f64> = items
        .iter()
        .map(|(x1, x2, gt)| homography_dlt(x1, x2).map_or(1.0, |h| (h - gt).norm().min((h + gt).norm())))
        .collect();
    result.insert("homography4".into(), summary(time, &mut errs));

    // RANSAC with the same settings as the PoseLib side.
    let camera = Camera::pinhole(640, 480, 500.0, 500.0, 320.0, 240.0)?;
    let units = ImageUnits { focal_px: 500.0, width_px: 640.0, height_px: 480.0 };
    let unproject = |px: &[Vector2<f64>]| -> Vec<Vector3<f64>> {
        px.iter().map(|p| camera.unproject(p).unwrap_or_else(Vector3::z)).collect()
    };
    for kind in ["abs", "rel"] {
        let options = RansacOptions {
            threshold: if kind == "abs" { 4.0 } else { 2.0 },
            min_iterations: 10,
            max_iterations: 10_000,
            confidence: 0.9999,
            ..Default::default()
        };
        for ratio in [10, 50, 80] {
            // (pixels or world points of view 1, pixels of view 2, true pose), parsed up front.
            let items: Vec<RansacItem> = load(dir, &format!("ransac_{kind}_{ratio}"), smoke)?
                .iter()
                .map(|p| {
                    Ok(if kind == "abs" {
                        (RansacInput::Absolute(vec3s(&p["points"])?), vec2s(&p["x"])?, truth(p)?)
                    } else {
                        (RansacInput::Relative(vec2s(&p["x1"])?), vec2s(&p["x2"])?, truth(p)?)
                    })
                })
                .collect::<Res<_>>()?;
            let solve = |(first, x2, _): &RansacItem| -> Option<Se3> {
                match first {
                    RansacInput::Absolute(points) => {
                        let est = AbsolutePoseEstimator::new(&unproject(x2), points, units).ok()?;
                        ransac(&est, &options).map(|r| r.model).ok()
                    }
                    RansacInput::Relative(x1) => {
                        // A pose, so inliers must triangulate in front (as PoseLib scores them).
                        let est = RelativePoseEstimator::new(&unproject(x1), &unproject(x2), units)
                            .ok()?
                            .with_cheirality();
                        ransac(&est, &options).map(|r| r.model.pose).ok()
                    }
                }
            };
            // Seeded, so every timing pass solves the same problems the same way.
            let time = timed(&items, min_seconds, solve);
            let ok = items
                .iter()
                .filter(|item| {
                    let gt = &item.2;
                    solve(item).is_some_and(|s| {
                        rot_err_deg(&s, gt) < 1.0
                            && match item.0 {
                                RansacInput::Absolute(_) => (s.centre() - gt.centre()).norm() < 0.1,
                                RansacInput::Relative(_) => {
                                    angle_between(&s.translation, &gt.translation).to_degrees() < 3.0
                                }
                            }
                    })
                })
                .count();
            result.insert(
                format!("ransac_{kind}_{ratio}"),
                json!({"time_us": time * 1e6, "success": ok as f64 / items.len() as f64}),
            );
        }
    }
    result.insert("ransac_problems".into(), json!(load(dir, "ransac_rel_80", smoke)?.len()));
    std::fs::write(out, serde_json::to_string_pretty(&Value::Object(result))?)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
