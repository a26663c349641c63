//! Times the show tracker alone (grey conversion, pyramid, forward–backward KLT of the map
//! points, P3P LO-RANSAC) on a show video decoded beforehand, for the side-by-side run with an
//! OpenCV loop doing the same per-frame work (bench/studio/track_opencv.py).
//!
//! Usage: bench_tracking MAP VIDEO OUT.json. Writes the mean and median milliseconds per tracked
//! frame of the fastest of three passes and every frame's `cam_from_world` (`[frame, qw, qx,
//! qy, qz, tx, ty, tz]`, map frame).

use std::path::PathBuf;

use markerless_studio::{AugmentOptions, MapFolder, PoseSource, Tracker};

/// Passes over the frames; the fastest counts.
const PASSES: usize = 3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [map, video, out] = args.as_slice() else {
        return Err("usage: bench_tracking MAP VIDEO OUT.json".into());
    };
    let map = MapFolder::at(map).load()?;
    let camera = map.tv_camera()?.clone();
    let options = AugmentOptions::default();
    let frames: Vec<_> = markerless_video::open(video, &Default::default())?.collect::<Result<_, _>>()?;
    // The fastest of three passes over the frames, each with a new tracker (same poses).
    let mut best: Option<(f64, Vec<f64>, Vec<[f64; 8]>)> = None;
    for _ in 0..PASSES {
        let mut tracker = Tracker::new(&map, camera.clone(), options.clone())?;
        let (mut ms, mut poses) = (Vec::new(), Vec::new());
        for frame in &frames {
            let pose = tracker.push(&frame.image, frame.index)?;
            if pose.how == PoseSource::Tracked {
                ms.push(pose.ms);
            }
            if let Some(p) = pose.cam_from_world {
                let q = p.rotation;
                let t = p.translation;
                poses.push([frame.index as f64, q.w, q.i, q.j, q.k, t.x, t.y, t.z]);
            }
        }
        let mean = ms.iter().sum::<f64>() / ms.len().max(1) as f64;
        if best.as_ref().is_none_or(|b| mean < b.0) {
            best = Some((mean, ms, poses));
        }
    }
    let (mean, ms, poses) = best.expect("at least one pass");
    let mut sorted = ms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    let report = serde_json::json!({
        "frames": frames.len(),
        "tracked_frames": ms.len(),
        "ms_mean": mean,
        "ms_median": median,
        "threads": rayon::current_num_threads(),
        "lk": {"window": options.lk.window, "levels": options.lk.levels, "fb_error_px": options.fb_error_px},
        "threshold_px": options.threshold_px,
        "max_points": options.max_points,
        "margin_px": options.margin_px,
        "cam_from_world": poses,
    });
    std::fs::write(out, serde_json::to_string(&report)?)?;
    println!("markerless tracker: {} tracked frames, {mean:.2} ms mean, {median:.2} ms median", ms.len());
    Ok(())
}
