//! `markerless reconstruct`: tracking and incremental mapping of a video into `DIR/tracks.bin`
//! and the sparse model `DIR/sparse/` (`scene.bin`, `summary.json`, COLMAP text files).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use markerless_geom::Camera;
use markerless_sfm::{colmap, map_tracks, LoopReport, MapperOptions, RegistrationFailure, SceneSummary};
use serde::Serialize;

use super::track::{track_video, Tracked, VideoArgs};
use crate::output::Output;

/// Arguments of `reconstruct`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: VideoArgs,
    /// Workspace folder; receives `tracks.bin` and `sparse/`.
    #[arg(long)]
    out: PathBuf,
    /// Number of live tracks aimed for.
    #[arg(long, default_value_t = 1100)]
    max_corners: usize,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also register every frame that is not a keyframe (P3P against the finished model).
    #[arg(long)]
    all_frames: bool,
}

/// Wall time per stage, seconds.
#[derive(Serialize)]
struct Timings {
    track: f64,
    sfm: f64,
}

/// What `reconstruct` prints (`--json`).
#[derive(Serialize)]
struct Summary {
    keyframes: usize,
    registered_frames: usize,
    non_keyframes_registered: usize,
    points: usize,
    mean_track_length: f64,
    reprojection_rmse_px: f64,
    failures: Vec<RegistrationFailure>,
    loop_closure: LoopReport,
    timings_s: Timings,
    sparse: PathBuf,
}

/// Tracks the video, maps the keyframes and writes the workspace.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let camera = Camera::from_json_file(&args.input.camera)?;
    let Tracked { tracks, keyframe_images, seconds: track_seconds, .. } =
        track_video(&args.input, args.max_corners, out)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    tracks.save(&args.out.join("tracks.bin"))?;

    let bar = out.progress(0, "mapping keyframes");
    let start = Instant::now();
    let options = MapperOptions {
        seed: args.seed,
        register_non_keyframes: args.all_frames,
        ..MapperOptions::default()
    };
    let mapped = map_tracks(&tracks, &camera, Some(&keyframe_images), &options);
    bar.finish_and_clear();
    let (scene, report) =
        mapped.with_context(|| format!("{}: mapping failed", args.input.video.display()))?;
    let sfm_seconds = start.elapsed().as_secs_f64();

    let sparse = args.out.join("sparse");
    std::fs::create_dir_all(&sparse).with_context(|| format!("creating {}", sparse.display()))?;
    scene.save(&sparse.join("scene.bin"))?;
    let summary_file = sparse.join("summary.json");
    std::fs::write(&summary_file, serde_json::to_string_pretty(&SceneSummary::of(&scene))?)
        .with_context(|| format!("writing {}", summary_file.display()))?;
    colmap::export(&scene, &sparse, colmap::Format::Text)?;

    let summary = Summary {
        keyframes: report.keyframes,
        registered_frames: report.registered,
        non_keyframes_registered: report.non_keyframes_registered,
        points: report.points,
        mean_track_length: report.mean_track_length,
        reprojection_rmse_px: report.reprojection_rmse_px,
        failures: report.failures,
        loop_closure: report.loop_closure,
        timings_s: Timings { track: track_seconds, sfm: sfm_seconds },
        sparse,
    };
    let mut human = format!(
        "{}/{} keyframes registered, {} points (mean track length {:.1}), reprojection RMSE {:.3} px, \
         {} loop pairs ({} observations linked, {} points merged); tracking {:.1} s, mapping {:.1} s -> {}",
        summary.registered_frames,
        summary.keyframes,
        summary.points,
        summary.mean_track_length,
        summary.reprojection_rmse_px,
        summary.loop_closure.pairs.len(),
        summary.loop_closure.linked,
        summary.loop_closure.merged,
        track_seconds,
        sfm_seconds,
        summary.sparse.display()
    );
    if args.all_frames {
        human.push_str(&format!("; {} other frames registered", summary.non_keyframes_registered));
    }
    for f in &summary.failures {
        human.push_str(&format!("\n  frame {} not registered: {}", f.frame, f.reason));
    }
    out.emit(&summary, &human)
}
