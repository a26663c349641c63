//! `markerless track`: KLT tracks and keyframes of a video, written to `DIR/tracks.bin`.

use std::path::PathBuf;
use std::time::Instant;

use markerless_geom::Camera;
use markerless_stockpile::{track, Workspace};
use serde::Serialize;

use crate::args::VideoArgs;
use crate::output::Output;

/// Arguments of `track`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: VideoArgs,
    /// Workspace folder; receives `tracks.bin`.
    #[arg(long)]
    out: PathBuf,
    /// Number of live tracks aimed for.
    #[arg(long, default_value_t = 1100, value_parser = crate::args::positive_count)]
    max_corners: usize,
}

/// What `track` prints (`--json`).
#[derive(Serialize)]
struct Summary {
    frames: usize,
    width: u32,
    height: u32,
    keyframes: usize,
    tracks: usize,
    tracks_alive: usize,
    mean_track_length: f64,
    seconds: f64,
    frames_per_second: f64,
    tracks_file: PathBuf,
}

/// Decodes the video frame by frame, tracks it and writes `DIR/tracks.bin`.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let camera = Camera::from_json_file(&args.input.camera)?;
    let workspace = Workspace::at(&args.out);
    workspace.check_writable()?;
    let start = Instant::now();
    let tracked = track(&args.input.input(), &camera, args.max_corners, &out.bars())?;
    let seconds = start.elapsed().as_secs_f64();
    let tracks = &tracked.tracks;
    let mut inputs = args.input.input().inputs()?;
    inputs.setting("max_corners", args.max_corners);
    let tracks_file = workspace.save_tracks(tracks, &inputs)?;
    let summary = Summary {
        frames: tracks.timestamps.len(),
        width: tracks.width,
        height: tracks.height,
        keyframes: tracks.keyframes.len(),
        tracks: tracks.tracks.len(),
        tracks_alive: tracked.alive,
        mean_track_length: tracks.mean_track_length(),
        seconds,
        frames_per_second: tracks.timestamps.len() as f64 / seconds.max(1e-9),
        tracks_file,
    };
    let human = format!(
        "{} frames at {:.1} frames/s: {} tracks ({} alive at the end), mean length {:.1} frames, {} keyframes -> {}",
        summary.frames,
        summary.frames_per_second,
        summary.tracks,
        summary.tracks_alive,
        summary.mean_track_length,
        summary.keyframes,
        summary.tracks_file.display()
    );
    out.emit(&summary, &human)
}
