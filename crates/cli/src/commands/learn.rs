//! `markerless learn`: a studio's learn sequence (TV video + upward fisheye video, each with its
//! own frame times) into the map folder `MAP/`.

use std::path::{Path, PathBuf};

use markerless_geom::Camera;
use markerless_studio::{learn, FisheyeRoute, LearnInputs, LearnOptions, MapFolder, StreamInput};

use crate::output::Output;

/// Arguments of `learn`.
#[derive(clap::Args)]
pub struct Args {
    /// The TV camera's video: an MP4/MOV file or a folder of frames (sorted by name).
    #[arg(long)]
    tv: PathBuf,
    /// The TV camera's intrinsics (`camera.json`, pinhole; from `markerless calibrate`).
    #[arg(long)]
    tv_camera: PathBuf,
    /// The TV frames' times on the TV's clock (`frame,t` CSV, seconds; default: the video's).
    #[arg(long)]
    tv_frames: Option<PathBuf>,
    /// The upward fisheye's video (MP4/MOV or folder of frames), filmed with the TV's.
    #[arg(long)]
    fisheye: PathBuf,
    /// The fisheye's intrinsics (`camera.json` with `"model": "fisheye_equidistant"` or
    /// `"kannala_brandt"`; from `markerless calibrate --fisheye`).
    #[arg(long)]
    fisheye_camera: PathBuf,
    /// The fisheye frames' times on the fisheye's own clock (`frame,t` CSV, seconds).
    #[arg(long)]
    fisheye_frames: Option<PathBuf>,
    /// Map folder to write (`map.json`, `map.bin`, `tv/`, `fisheye/`, `*_poses.csv`).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the robust estimators.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How the fisheye video is reconstructed: on its own images with the fisheye model, or on a
    /// virtual perspective view of each frame (the published route; see `--virtual-fov`).
    #[arg(long, value_enum, default_value_t = Route::Native)]
    fisheye_route: Route,
    /// Horizontal field of view of the virtual perspective view, degrees (above 0, at most 170).
    #[arg(long, default_value_t = 160.0)]
    virtual_fov: f64,
}

/// `--fisheye-route`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Route {
    /// The fisheye images with the fisheye model (all 180°).
    Native,
    /// A virtual perspective camera rendered from each fisheye frame.
    VirtualPerspective,
}

fn stream(video: &Path, camera: &Path, frames: &Option<PathBuf>) -> anyhow::Result<StreamInput> {
    Ok(StreamInput {
        video: video.to_owned(),
        camera_path: camera.to_owned(),
        camera: Camera::from_json_file(camera)?,
        frames: frames.clone(),
    })
}

/// Learns the studio and writes the map folder.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let inputs = LearnInputs {
        tv: stream(&args.tv, &args.tv_camera, &args.tv_frames)?,
        fisheye: stream(&args.fisheye, &args.fisheye_camera, &args.fisheye_frames)?,
    };
    let fisheye_route = match args.fisheye_route {
        Route::Native => FisheyeRoute::Native,
        Route::VirtualPerspective => FisheyeRoute::VirtualPerspective(args.virtual_fov.to_radians()),
    };
    let options = LearnOptions { seed: args.seed, fisheye_route, ..LearnOptions::default() };
    let (map, report) = learn(&inputs, &options, &out.bars())?;
    MapFolder::at(&args.out).save(&map)?;
    let rig = &report.rig;
    let mut human = format!(
        "learned {}: TV {} of {} frames posed ({} keyframes, {} points, {:.2} px), fisheye {} of {} ({} keyframes, {:.2} px)\n\
         fisheye time offset {:.4} s (residual {:.3}°), rig rotation from {} of {} motion pairs ({:.3}° RMS), fisheye scale {:.4}, lever arm [{:.4}, {:.4}, {:.4}] ± [{:.4}, {:.4}, {:.4}] map units\n\
         {} lamps, {} described landmarks; {:.1} s",
        args.out.display(),
        report.tv.posed_frames,
        report.tv.frames,
        report.tv.keyframes[0],
        report.tv.points,
        report.tv.reprojection_rmse_px,
        report.fisheye.posed_frames,
        report.fisheye.frames,
        report.fisheye.keyframes[0],
        report.fisheye.reprojection_rmse_px,
        report.fisheye_time_offset_s,
        report.time_alignment_residual_deg,
        rig.rotation_inliers,
        rig.rotation_pairs,
        rig.rotation_rms_deg,
        rig.fisheye_scale,
        map.rig.tv_from_fisheye.translation.x,
        map.rig.tv_from_fisheye.translation.y,
        map.rig.tv_from_fisheye.translation.z,
        rig.lever_arm_std[0],
        rig.lever_arm_std[1],
        rig.lever_arm_std[2],
        report.lamps,
        report.landmarks,
        report.timings_s.tv + report.timings_s.fisheye + report.timings_s.align,
    );
    for w in &report.warnings {
        human.push_str(&format!("\nwarning: {w}"));
    }
    out.emit(&report, &human)
}
