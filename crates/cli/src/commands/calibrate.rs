//! `markerless calibrate`: camera intrinsics from a folder of chessboard photos.

use std::path::PathBuf;

use anyhow::{bail, Context};
use markerless_calib::{calibrate_folder, BoardSize, Lens, OUTLIER_FACTOR};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder of chessboard photos (.png/.jpg/.jpeg, one camera, one resolution).
    #[arg(long)]
    images: PathBuf,
    /// Inner corners of the board as COLSxROWS (a board of 10x7 squares has 9x6 inner corners).
    #[arg(long, value_parser = parse_board)]
    board: BoardSize,
    /// Side of one square in metres.
    #[arg(long)]
    square: f64,
    /// Calibrate a Kannala–Brandt fisheye (`kannala_brandt`) instead of pinhole + OpenCV distortion.
    #[arg(long)]
    fisheye: bool,
    /// Where to write camera.json.
    #[arg(long)]
    out: PathBuf,
}

fn parse_board(text: &str) -> Result<BoardSize, String> {
    let parse = |s: &str| s.trim().parse::<usize>().ok().filter(|&n| n >= 2);
    match text.split_once(['x', 'X']).map(|(c, r)| (parse(c), parse(r))) {
        Some((Some(cols), Some(rows))) => Ok(BoardSize { cols, rows }),
        _ => Err(format!("`{text}` is not COLSxROWS inner corners, each at least 2 (e.g. 9x6)")),
    }
}

/// One image in the summary.
#[derive(Serialize)]
struct ImageSummary {
    file: String,
    detected: bool,
    /// Why the board was not found (absent when detected).
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    rms_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    outlier: Option<bool>,
}

/// What `calibrate` prints (`--json`).
#[derive(Serialize)]
struct Summary {
    camera_file: PathBuf,
    camera: serde_json::Value,
    rms_px: f64,
    /// One-sigma standard deviations, keyed like the camera.json fields.
    std: serde_json::Map<String, serde_json::Value>,
    images: Vec<ImageSummary>,
    detected: usize,
    rejected: usize,
    outliers: Vec<String>,
    outlier_factor: f64,
    iterations: usize,
    converged: bool,
    timings_s: Timings,
}

#[derive(Serialize)]
struct Timings {
    detection: f64,
    calibration: f64,
    per_image: f64,
}

fn file_name(path: &std::path::Path) -> String {
    path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Detects the board in every image, calibrates and writes camera.json.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    if !(args.square.is_finite() && args.square > 0.0) {
        bail!("--square {} is invalid: give the side of one square in metres (e.g. 0.025)", args.square);
    }
    let lens = if args.fisheye { Lens::KannalaBrandt } else { Lens::Pinhole };
    let result = calibrate_folder(&args.images, args.board, args.square, lens)?;
    let cal = &result.calibration;
    let text = cal.camera.to_json_string();
    std::fs::write(&args.out, format!("{text}\n")).with_context(|| {
        format!("{}: cannot write camera.json (is the folder writable?)", args.out.display())
    })?;

    let mut views = cal.views.iter();
    let mut images = Vec::with_capacity(result.images.len());
    let mut outliers = Vec::new();
    for d in &result.images {
        let file = file_name(&d.path);
        images.push(match &d.corners {
            Ok(_) => {
                let v = views.next().context("internal: one calibrated view per detected image")?;
                if v.outlier {
                    outliers.push(file.clone());
                }
                ImageSummary {
                    file,
                    detected: true,
                    reason: None,
                    rms_px: Some(v.rms_px),
                    outlier: Some(v.outlier),
                }
            }
            Err(e) => ImageSummary {
                file,
                detected: false,
                reason: Some(e.to_string()),
                rms_px: None,
                outlier: None,
            },
        });
    }
    let distortion_names: &[&str] =
        if args.fisheye { &["k1", "k2", "k3", "k4"] } else { &["k1", "k2", "p1", "p2", "k3"] };
    let std = ["fx", "fy", "cx", "cy"]
        .iter()
        .chain(distortion_names)
        .zip(&cal.intrinsics_std)
        .map(|(name, s)| (name.to_string(), serde_json::json!(s)))
        .collect();
    let detected = cal.views.len();
    let summary = Summary {
        camera_file: args.out.clone(),
        camera: serde_json::from_str(&text)?,
        rms_px: cal.rms_px,
        std,
        detected,
        rejected: result.images.len() - detected,
        images,
        outliers,
        outlier_factor: OUTLIER_FACTOR,
        iterations: cal.iterations,
        converged: cal.converged,
        timings_s: Timings {
            detection: result.detection_s,
            calibration: result.calibration_s,
            per_image: (result.detection_s + result.calibration_s) / result.images.len() as f64,
        },
    };
    out.emit(&summary, &human(&summary, &cal.camera))
}

fn human(s: &Summary, camera: &markerless_geom::Camera) -> String {
    let (fx, fy) = camera.focal();
    let (cx, cy) = camera.principal_point();
    let mut text = format!(
        "{} camera: fx {fx:.2} fy {fy:.2} cx {cx:.2} cy {cy:.2}, distortion {:?}\n\
         RMS reprojection error {:.3} px over {} of {} images -> {}",
        camera.model().name(),
        camera.model().distortion(),
        s.rms_px,
        s.detected,
        s.images.len(),
        s.camera_file.display()
    );
    for image in &s.images {
        match (&image.reason, image.rms_px) {
            (Some(reason), _) => text += &format!("\n  {}: rejected: {reason}", image.file),
            (None, Some(rms)) => {
                let flag = if image.outlier == Some(true) { "  OUTLIER" } else { "" };
                text += &format!("\n  {}: {rms:.3} px{flag}", image.file);
            }
            (None, None) => {}
        }
    }
    if !s.converged {
        text += "\nwarning: the refinement did not converge; add images with the board tilted in several directions";
    }
    text
}
