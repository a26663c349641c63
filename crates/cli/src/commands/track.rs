//! `markerless track`: KLT tracks and keyframes of a video, written to `DIR/tracks.bin`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context};
use markerless_geom::Camera;
use markerless_image::{GrayF32Image, GrayImage, RgbImage};
use markerless_track::{Tracker, TrackerConfig, Tracks};
use markerless_video::OpenOptions;
use serde::Serialize;

use crate::output::Output;

/// The video and its camera, shared by the commands that track one.
#[derive(clap::Args)]
pub struct VideoArgs {
    /// The video: an MP4/MOV file or a folder of images (sorted by name).
    #[arg(long)]
    pub video: PathBuf,
    /// Camera intrinsics (`camera.json`); its width and height must match the video's.
    #[arg(long)]
    pub camera: PathBuf,
    /// Frame timestamps (`frames.csv`, header `frame,t`) replacing the video's own; times on the
    /// IMU clock make the IMU–video offset zero, without them it is estimated.
    #[arg(long)]
    pub frames: Option<PathBuf>,
}

/// Arguments of `track`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    input: VideoArgs,
    /// Workspace folder; receives `tracks.bin`.
    #[arg(long)]
    out: PathBuf,
    /// Number of live tracks aimed for.
    #[arg(long, default_value_t = 1100)]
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

/// Tracks of a whole video, with the grey and colour images of each keyframe (in keyframe
/// order), the number alive at the end and the tracking time (s).
pub(crate) struct Tracked {
    pub(crate) tracks: Tracks,
    pub(crate) keyframe_images: Vec<GrayImage>,
    pub(crate) keyframe_colour: Vec<RgbImage>,
    pub(crate) alive: usize,
    pub(crate) seconds: f64,
}

/// A decoded frame ready for the tracker: its colour, grey and float grey pictures.
struct Prepared {
    index: usize,
    t: f64,
    colour: RgbImage,
    gray: GrayImage,
    gray_f32: GrayF32Image,
}

/// Frames decoded ahead of the tracker on their own thread.
const DECODE_AHEAD: usize = 4;

/// Decodes the video frame by frame (timestamps from `frames.csv` when given) and tracks it;
/// fails when the camera size differs from the video's or the video has no frames.
pub(crate) fn track_video(input: &VideoArgs, max_corners: usize, out: &Output) -> anyhow::Result<Tracked> {
    let VideoArgs { video, camera: camera_file, frames } = input;
    let camera = Camera::from_json_file(camera_file)?;
    let options = OpenOptions { frames_csv: frames.clone(), ..OpenOptions::default() };
    let source = markerless_video::open(video, &options)?;
    let info = source.info().clone();
    if (camera.width() as usize, camera.height() as usize) != (info.width, info.height) {
        bail!(
            "{}: camera is {}x{} but {} is {}x{}; pass the camera.json calibrated for this video",
            camera_file.display(),
            camera.width(),
            camera.height(),
            video.display(),
            info.width,
            info.height
        );
    }
    let mut config = TrackerConfig::default();
    config.detector.max_corners = max_corners;
    let mut tracker = Tracker::new(config)?;
    let bar = out.progress(info.frame_count.unwrap_or(0) as u64, "tracking");
    let start = Instant::now();
    let (mut keyframe_images, mut keyframe_colour) = (Vec::new(), Vec::new());
    // Decoding and the grey conversions run one stage ahead, overlapping the tracking.
    std::thread::scope(|scope| -> anyhow::Result<()> {
        let (send, frames) = std::sync::mpsc::sync_channel(DECODE_AHEAD);
        scope.spawn(move || {
            for frame in source {
                let prepared = frame.map(|f| {
                    let gray = f.image.to_gray();
                    let gray_f32 = gray.to_f32();
                    Prepared { index: f.index, t: f.t, colour: f.image, gray, gray_f32 }
                });
                // A closed channel means the tracker stopped on an error: stop decoding.
                if send.send(prepared).is_err() {
                    break;
                }
            }
        });
        for frame in frames {
            let frame = frame?;
            let stats = tracker
                .push(&frame.gray_f32, frame.t)
                .with_context(|| format!("{}: frame {}", video.display(), frame.index))?;
            if stats.keyframe {
                keyframe_images.push(frame.gray);
                keyframe_colour.push(frame.colour);
            }
            bar.inc(1);
            bar.set_message(format!("{} tracks", stats.tracked + stats.started));
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let alive = tracker.alive();
    let tracks = tracker.into_tracks();
    if tracks.timestamps.is_empty() {
        bail!("{}: the video has no frames", video.display());
    }
    Ok(Tracked { tracks, keyframe_images, keyframe_colour, alive, seconds })
}

/// Decodes the video frame by frame, tracks it and writes `DIR/tracks.bin`.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let Tracked { tracks, alive, seconds, .. } = track_video(&args.input, args.max_corners, out)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let tracks_file = args.out.join("tracks.bin");
    tracks.save(&tracks_file)?;
    let summary = Summary {
        frames: tracks.timestamps.len(),
        width: tracks.width,
        height: tracks.height,
        keyframes: tracks.keyframes.len(),
        tracks: tracks.tracks.len(),
        tracks_alive: alive,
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
