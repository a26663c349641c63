//! `markerless reconstruct`: tracking and incremental mapping of a video (into `DIR/tracks.bin`),
//! or SIFT matching and incremental mapping of a folder of photos, into the sparse model
//! `DIR/sparse/` (`scene.bin`, `summary.json`, COLMAP text files).

use std::path::{Path, PathBuf};

use anyhow::Context;
use markerless_geom::Camera;
use markerless_sfm::photoset::{self, PhotoSetOptions};
use markerless_sfm::{
    Inputs, LoopReport, MapReport, MapperOptions, RefineIntrinsics, RegistrationFailure, Workspace,
};
use markerless_stockpile::{reconstruct, VideoInput};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `reconstruct`: exactly one of `--video` and `--images`.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["video", "images"])))]
pub struct Args {
    /// The video: an MP4/MOV file or a folder of frames (sorted by name), tracked with KLT.
    #[arg(long)]
    video: Option<PathBuf>,
    /// A folder of unordered photos (`.png`/`.jpg`, one size), matched with SIFT; all taken with
    /// `--camera`, or without it with a camera from the first photo's EXIF focal length (else
    /// 1.2 × its larger side), refined.
    #[arg(long)]
    images: Option<PathBuf>,
    /// Camera intrinsics (`camera.json`, from `markerless calibrate`); its width and height must
    /// match the frames' or photos'.
    /// Required for a video; optional for photos.
    #[arg(long, required_unless_present = "images")]
    camera: Option<PathBuf>,
    /// Frame timestamps of the video (`frames.csv` from the recording app, header `frame,t`,
    /// seconds).
    #[arg(long, conflicts_with = "images")]
    frames: Option<PathBuf>,
    /// Workspace folder; receives `sparse/` (and `tracks.bin` for a video).
    #[arg(long)]
    out: PathBuf,
    /// Number of live tracks aimed for (video).
    #[arg(long, default_value_t = 1100, value_parser = crate::args::positive_count)]
    max_corners: usize,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also register every frame that is not a keyframe (P3P against the finished model; video).
    #[arg(long, conflicts_with = "images")]
    all_frames: bool,
    /// Intrinsics the global bundle adjustments refine, comma-separated (pinhole cameras), or
    /// `none`: the refined values are in the model's cameras.txt and the summary. Default: fixed
    /// for a video and for a camera.json with `"calibrated": true`, else (photos) `focal,distortion`.
    #[arg(long, value_enum, value_delimiter = ',')]
    refine_intrinsics: Vec<Intrinsic>,
    /// Most SIFT keypoints kept per photo (a count), the strongest spread over the photo.
    #[arg(long, default_value_t = 8192, conflicts_with = "video")]
    max_features: usize,
    /// SIFT runs on photos shrunk to at most this many pixels (px) on their larger side (0: never);
    /// keypoints and the model stay in full-resolution pixels.
    #[arg(long, default_value_t = 3200, conflicts_with = "video")]
    max_image_size: usize,
}

/// A group of intrinsics `--refine-intrinsics` can free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Intrinsic {
    /// `fx` and `fy` by one scale (the pixel aspect ratio stays as calibrated).
    Focal,
    /// `cx`, `cy`.
    PrincipalPoint,
    /// `k1, k2, p1, p2, k3`.
    Distortion,
    /// Nothing (all intrinsics fixed).
    None,
}

/// Refined distortion moving a pixel more than this from where the given camera.json's
/// distortion puts it (pixels, anywhere in the image) is reported as a warning.
const DISTORTION_WARNING_PX: f64 = 4.0;

impl Args {
    /// The mapper options of these arguments on top of `base`; `calibrated`: whether the
    /// camera is known calibrated (else photos refine focal and distortion by default).
    fn mapper(&self, base: MapperOptions, calibrated: bool) -> MapperOptions {
        let by_default = [Intrinsic::Focal, Intrinsic::Distortion];
        let chosen = match self.refine_intrinsics.as_slice() {
            [] if !calibrated => by_default.as_slice(),
            list => list,
        };
        let has = |i| chosen.contains(&i);
        let refine_intrinsics = RefineIntrinsics {
            focal: has(Intrinsic::Focal),
            principal_point: has(Intrinsic::PrincipalPoint),
            distortion: has(Intrinsic::Distortion),
        };
        MapperOptions { seed: self.seed, register_non_keyframes: self.all_frames, refine_intrinsics, ..base }
    }
}

/// Wall time per stage, seconds (tracking for a video; features, matching and tracks for photos).
#[derive(Serialize)]
struct Timings {
    #[serde(skip_serializing_if = "Option::is_none")]
    track: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    features: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    matching: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    tracks: Option<f64>,
    sfm: f64,
}

/// The camera photos were matched with before refinement.
#[derive(Serialize)]
struct InitialCamera {
    /// `file` (`--camera`), `exif_35mm`, `exif_sensor` or `prior`.
    source: String,
    /// Whether it was taken as calibrated (intrinsics fixed by default).
    calibrated: bool,
    /// `[fx, fy, cx, cy, distortion…]` before mapping.
    intrinsics: Vec<f64>,
    /// Largest pixel shift of the refined distortion against this camera's (refined runs).
    #[serde(skip_serializing_if = "Option::is_none")]
    distortion_change_px: Option<f64>,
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
    /// Photo groups merged in after the first model (photos).
    merged_models: usize,
    /// `[fx, fy, cx, cy, distortion…]` after mapping (refined with `--refine-intrinsics`).
    intrinsics: Vec<f64>,
    timings_s: Timings,
    /// Photos: the camera before refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    initial_camera: Option<InitialCamera>,
    /// Things the user should check (e.g. a given distortion far from the refined one).
    warnings: Vec<String>,
    sparse: PathBuf,
}

/// What made the model (written to the workspace).
struct Mapped {
    report: MapReport,
    timings: Timings,
    /// Image name per scene frame (photos), for the failure lines.
    names: Option<Vec<String>>,
    /// Photos: the camera before refinement.
    initial_camera: Option<InitialCamera>,
    /// Whether intrinsics were refined.
    refined: bool,
}

/// Tracks the video and maps its keyframes, writing `tracks.bin` and `sparse/`.
fn from_video(args: &Args, video: &Path, out: &Output) -> anyhow::Result<Mapped> {
    let camera_file = args.camera.clone().context("--camera is required with --video")?;
    let camera = Camera::from_json_file(&camera_file)?;
    let input = VideoInput { video: video.to_owned(), camera: camera_file, frames: args.frames.clone() };
    let options = args.mapper(MapperOptions::default(), true);
    let r = reconstruct(&input, &camera, args.max_corners, &options, &Workspace::at(&args.out), &out.bars())?;
    let timings =
        Timings { track: Some(r.track_s), features: None, matching: None, tracks: None, sfm: r.sfm_s };
    let refined = options.refine_intrinsics.any();
    Ok(Mapped { report: r.map, timings, names: None, initial_camera: None, refined })
}

/// The camera of the photos `photos`: `--camera` (calibrated when it says so) or one from the
/// first photo's EXIF (not calibrated).
fn photo_camera(args: &Args, photos: &[PathBuf]) -> anyhow::Result<(Camera, String, bool)> {
    match &args.camera {
        Some(file) => {
            let text =
                std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display()))?;
            let camera = Camera::from_json_file(file)?;
            Ok((camera, "file".into(), photoset::declared_calibrated(&text)))
        }
        None => {
            let prior = photoset::camera_prior(photos)?;
            let source = serde_json::to_value(prior.source)?.as_str().unwrap_or("prior").to_owned();
            Ok((prior.camera, source, false))
        }
    }
}

/// Matches the photos of `dir` and maps them.
fn from_photos(args: &Args, dir: &Path, out: &Output) -> anyhow::Result<Mapped> {
    let photos = photoset::list_photos(dir)?;
    let (camera, source, calibrated) = photo_camera(args, &photos)?;
    let bar = out.progress(0, &format!("matching and mapping {} photos", photos.len()));
    let base = PhotoSetOptions::default();
    let mut options = PhotoSetOptions {
        mapper: args.mapper(base.mapper.clone(), calibrated),
        max_image_size: args.max_image_size,
        ..base
    };
    options.sift.max_features = Some(args.max_features);
    let result = photoset::reconstruct(&photos, &camera, &options);
    bar.finish_and_clear();
    let (scene, report) = result.with_context(|| format!("{}: reconstruction failed", dir.display()))?;
    let mut inputs = Inputs::default();
    inputs.file("images", dir)?;
    if let Some(camera) = &args.camera {
        inputs.file("camera.json", camera)?;
    }
    inputs.mapper(&options.mapper);
    inputs.setting("max_features", args.max_features);
    inputs.setting("max_image_size", args.max_image_size);
    Workspace::at(&args.out).save_untracked_sparse(&scene, &inputs)?;
    let t = report.timings_s;
    let timings = Timings {
        track: None,
        features: Some(t.features),
        matching: Some(t.matching),
        tracks: Some(t.tracks),
        sfm: t.mapping,
    };
    let refined = options.mapper.refine_intrinsics.any();
    let distortion_change_px =
        refined.then(|| photoset::distortion_change_px(&camera, &report.map.intrinsics)).flatten();
    let initial_camera =
        InitialCamera { source, calibrated, intrinsics: camera.params(), distortion_change_px };
    Ok(Mapped {
        report: report.map,
        timings,
        names: Some(report.images),
        initial_camera: Some(initial_camera),
        refined,
    })
}

/// Builds the model from the video or the photos and writes the workspace.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    Workspace::at(&args.out).check_writable()?;
    let Mapped { report, timings, names, initial_camera, refined } = match (&args.video, &args.images) {
        (Some(video), None) => from_video(args, video, out)?,
        (None, Some(dir)) => from_photos(args, dir, out)?,
        _ => anyhow::bail!("pass exactly one of --video and --images"),
    };

    let sparse = Workspace::at(&args.out).sparse_dir();
    let stages: Vec<String> = [
        ("tracking", timings.track),
        ("features", timings.features),
        ("matching", timings.matching),
        ("tracks", timings.tracks),
        ("mapping", Some(timings.sfm)),
    ]
    .iter()
    .filter_map(|(name, t)| t.map(|t| format!("{name} {t:.1} s")))
    .collect();
    let summary = Summary {
        keyframes: report.keyframes,
        registered_frames: report.registered,
        non_keyframes_registered: report.non_keyframes_registered,
        points: report.points,
        mean_track_length: report.mean_track_length,
        reprojection_rmse_px: report.reprojection_rmse_px,
        failures: report.failures,
        loop_closure: report.loop_closure,
        merged_models: report.merged_models,
        intrinsics: report.intrinsics,
        timings_s: timings,
        warnings: distortion_warning(initial_camera.as_ref()).into_iter().collect(),
        initial_camera,
        sparse,
    };
    let unit = if names.is_some() { "photos" } else { "keyframes" };
    let l = &summary.loop_closure;
    let loops = if names.is_some() {
        String::new()
    } else {
        format!(
            ", {} loop pairs ({} observations linked, {} points merged)",
            l.pairs.len(),
            l.linked,
            l.merged
        )
    };
    let mut human = format!(
        "{}/{} {unit} registered, {} points (mean track length {:.1}), reprojection RMSE {:.3} px{loops}; {} -> {}",
        summary.registered_frames,
        summary.keyframes,
        summary.points,
        summary.mean_track_length,
        summary.reprojection_rmse_px,
        stages.join(", "),
        summary.sparse.display()
    );
    if args.all_frames {
        human.push_str(&format!("; {} other frames registered", summary.non_keyframes_registered));
    }
    if refined {
        let k = &summary.intrinsics;
        human.push_str(&format!(
            "; refined fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2} px",
            k[0], k[1], k[2], k[3]
        ));
        if k.len() > 4 {
            human.push_str(&format!(", distortion {:?}", &k[4..]));
        }
    }
    if let Some(c) = &summary.initial_camera {
        human.push_str(&format!("; initial fx {:.1} px ({})", c.intrinsics[0], c.source));
    }
    for w in &summary.warnings {
        human.push_str(&format!("\n  warning: {w}"));
    }
    for f in &summary.failures {
        match names.as_ref().and_then(|n| n.get(f.frame as usize)) {
            Some(name) => human.push_str(&format!("\n  photo {name} not registered: {}", f.reason)),
            None => human.push_str(&format!("\n  frame {} not registered: {}", f.frame, f.reason)),
        }
    }
    out.emit(&summary, &human)
}

/// The warning for a camera file whose distortion the refinement moved far.
fn distortion_warning(camera: Option<&InitialCamera>) -> Option<String> {
    let c = camera.filter(|c| c.source == "file")?;
    let shift = c.distortion_change_px.filter(|&s| s > DISTORTION_WARNING_PX)?;
    Some(format!(
        "the refined distortion moves pixels up to {shift:.1} px from where the camera file's distortion puts them: the camera file's lens model looks wrong (calibrate it, or leave distortion refined)"
    ))
}
