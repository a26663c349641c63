//! `markerless reconstruct`: tracking and incremental mapping of a video (into `DIR/tracks.bin`),
//! or SIFT matching and incremental mapping of a folder of photos, into the sparse model
//! `DIR/sparse/` (`scene.bin`, `summary.json`, COLMAP text files).

use std::path::{Path, PathBuf};

use anyhow::Context;
use markerless_geom::Camera;
use markerless_sfm::photoset::{self, PhotoSetOptions};
use markerless_sfm::{
    LoopReport, MapReport, MapperOptions, RefineIntrinsics, RegistrationFailure, Workspace,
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
    /// A folder of unordered photos (`.png`/`.jpg`), matched with SIFT; all taken with `--camera`.
    #[arg(long)]
    images: Option<PathBuf>,
    /// Camera intrinsics (`camera.json`); its width and height must match the frames' or photos'.
    #[arg(long)]
    camera: PathBuf,
    /// Frame timestamps of the video (`frames.csv`, header `frame,t`).
    #[arg(long, conflicts_with = "images")]
    frames: Option<PathBuf>,
    /// Workspace folder; receives `sparse/` (and `tracks.bin` for a video).
    #[arg(long)]
    out: PathBuf,
    /// Number of live tracks aimed for (video).
    #[arg(long, default_value_t = 1100)]
    max_corners: usize,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Also register every frame that is not a keyframe (P3P against the finished model; video).
    #[arg(long, conflicts_with = "images")]
    all_frames: bool,
    /// Intrinsics the global bundle adjustments refine, comma-separated (pinhole cameras; fixed
    /// by default): the refined values are in the model's cameras.txt and the summary.
    #[arg(long, value_enum, value_delimiter = ',')]
    refine_intrinsics: Vec<Intrinsic>,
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
}

impl Args {
    /// The mapper options of these arguments on top of `base`.
    fn mapper(&self, base: MapperOptions) -> MapperOptions {
        let has = |i| self.refine_intrinsics.contains(&i);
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
    sparse: PathBuf,
}

/// What made the model (written to the workspace).
struct Mapped {
    report: MapReport,
    timings: Timings,
    /// Image name per scene frame (photos), for the failure lines.
    names: Option<Vec<String>>,
}

/// Tracks the video and maps its keyframes, writing `tracks.bin` and `sparse/`.
fn from_video(args: &Args, video: &Path, camera: &Camera, out: &Output) -> anyhow::Result<Mapped> {
    let input =
        VideoInput { video: video.to_owned(), camera: args.camera.clone(), frames: args.frames.clone() };
    let workspace = Workspace::at(&args.out);
    let options = args.mapper(MapperOptions::default());
    let r = reconstruct(&input, camera, args.max_corners, &options, &workspace, &out.bars())?;
    let timings =
        Timings { track: Some(r.track_s), features: None, matching: None, tracks: None, sfm: r.sfm_s };
    Ok(Mapped { report: r.map, timings, names: None })
}

/// Matches the photos of `dir` and maps them.
fn from_photos(args: &Args, dir: &Path, camera: &Camera, out: &Output) -> anyhow::Result<Mapped> {
    let photos = photoset::list_photos(dir)?;
    let bar = out.progress(0, &format!("matching and mapping {} photos", photos.len()));
    let options = PhotoSetOptions {
        mapper: args.mapper(PhotoSetOptions::default().mapper),
        ..PhotoSetOptions::default()
    };
    let result = photoset::reconstruct(&photos, camera, &options);
    bar.finish_and_clear();
    let (scene, report) = result.with_context(|| format!("{}: reconstruction failed", dir.display()))?;
    Workspace::at(&args.out).save_sparse(&scene)?;
    let t = report.timings_s;
    let timings = Timings {
        track: None,
        features: Some(t.features),
        matching: Some(t.matching),
        tracks: Some(t.tracks),
        sfm: t.mapping,
    };
    Ok(Mapped { report: report.map, timings, names: Some(report.images) })
}

/// Builds the model from the video or the photos and writes the workspace.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let camera = Camera::from_json_file(&args.camera)?;
    let Mapped { report, timings, names } = match (&args.video, &args.images) {
        (Some(video), None) => from_video(args, video, &camera, out)?,
        (None, Some(dir)) => from_photos(args, dir, &camera, out)?,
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
    if !args.refine_intrinsics.is_empty() {
        let k = &summary.intrinsics;
        human.push_str(&format!(
            "; refined fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2} px",
            k[0], k[1], k[2], k[3]
        ));
        if k.len() > 4 {
            human.push_str(&format!(", distortion {:?}", &k[4..]));
        }
    }
    for f in &summary.failures {
        match names.as_ref().and_then(|n| n.get(f.frame as usize)) {
            Some(name) => human.push_str(&format!("\n  photo {name} not registered: {}", f.reason)),
            None => human.push_str(&format!("\n  frame {} not registered: {}", f.frame, f.reason)),
        }
    }
    out.emit(&summary, &human)
}
