//! `learn`: both streams reconstructed, their clocks and rig found, the lamps triangulated and
//! the TV landmarks described, into a [`StudioMap`].

use std::time::Instant;

use markerless_geom::camera::MAX_VIRTUAL_FOV;
use markerless_geom::Se3;
use rayon::prelude::*;
use serde::Serialize;

use crate::error::StudioError;
use crate::lamps::{detect_spots, triangulate_lamps, DetectOptions, LampOptions, Ray};
use crate::map::{describe_landmarks, StudioMap};
use crate::rig::{calibrate_rig, Rig, RigOptions};
use crate::stream::{image_circle, open_checked, reconstruct_stream, FisheyeRoute, StreamInput, StreamModel};
use crate::time_align::{align_time, TimeAlignOptions};
use crate::{Progress, Stage};

/// The two recordings of a learn sequence.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnInputs {
    /// The TV camera's video, camera and frame times.
    pub tv: StreamInput,
    /// The fisheye's video, camera and frame times.
    pub fisheye: StreamInput,
}

/// Settings of `learn`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LearnOptions {
    /// Seed of every randomised step.
    pub seed: u64,
    /// Temporal alignment.
    pub time: TimeAlignOptions,
    /// Lamp spots.
    pub spots: DetectOptions,
    /// Lamp triangulation.
    pub lamps: LampOptions,
    /// How the fisheye stream is reconstructed.
    pub fisheye_route: FisheyeRoute,
}

/// What `learn` did, as `learn --json` prints it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LearnReport {
    /// TV frames in the video, keyframes mapped and frames posed.
    pub tv: StreamSummary,
    /// Fisheye frames in the video, keyframes mapped and frames posed.
    pub fisheye: StreamSummary,
    /// `t_tv = t_fisheye + offset`, seconds.
    pub fisheye_time_offset_s: f64,
    /// Mean absolute rotation-angle difference at the offset, degrees.
    pub time_alignment_residual_deg: f64,
    /// The rig fit.
    pub rig: Rig,
    /// Lamps found.
    pub lamps: usize,
    /// TV points with descriptors.
    pub landmarks: usize,
    /// Things the user should know (an ambiguous time offset, no lamp).
    pub warnings: Vec<String>,
    /// Wall time per stage, seconds.
    pub timings_s: LearnTimings,
}

/// One stream's reconstruction in numbers.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StreamSummary {
    /// Frames in the video.
    pub frames: usize,
    /// Keyframes registered / in the tracks.
    pub keyframes: [usize; 2],
    /// Frames with a pose (keyframes and the others).
    pub posed_frames: usize,
    /// Points of the model.
    pub points: usize,
    /// Reprojection RMSE, pixels.
    pub reprojection_rmse_px: f64,
}

/// Wall time per stage, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LearnTimings {
    /// TV tracking and mapping.
    pub tv: f64,
    /// Fisheye tracking and mapping.
    pub fisheye: f64,
    /// Time offset, rig, lamps and descriptors.
    pub align: f64,
}

fn summary(model: &StreamModel) -> StreamSummary {
    StreamSummary {
        frames: model.frame_count,
        keyframes: [model.report.registered, model.report.keyframes],
        posed_frames: model.trajectory.frames().len(),
        points: model.report.points,
        reprojection_rmse_px: model.report.reprojection_rmse_px,
    }
}

/// Learns the studio from a learn sequence.
pub fn learn(
    inputs: &LearnInputs,
    options: &LearnOptions,
    progress: &dyn Progress,
) -> Result<(StudioMap, LearnReport), StudioError> {
    let clock = Instant::now();
    // The options and both recordings are checked before the long work starts.
    if let FisheyeRoute::VirtualPerspective(fov) = options.fisheye_route {
        if !(fov > 0.0 && fov <= MAX_VIRTUAL_FOV) {
            return Err(StudioError::Options(format!(
                "the virtual perspective view's field of view {:.1}° must be above 0° and at most {:.0}°",
                fov.to_degrees(),
                MAX_VIRTUAL_FOV.to_degrees()
            )));
        }
    }
    open_checked(&inputs.tv)?;
    open_checked(&inputs.fisheye)?;
    let mut tv = reconstruct_stream(&inputs.tv, FisheyeRoute::Native, Stage::Tv, options.seed, progress)?;
    let tv_seconds = clock.elapsed().as_secs_f64();
    let fisheye =
        reconstruct_stream(&inputs.fisheye, options.fisheye_route, Stage::Fisheye, options.seed, progress)?;
    let fisheye_seconds = clock.elapsed().as_secs_f64() - tv_seconds;

    progress.begin(Stage::Align.name(), None);
    let coarse = align_time(&tv.trajectory, &fisheye.trajectory, &options.time)?;
    let (rig, offset_s) = calibrate_rig(
        &tv.trajectory,
        &fisheye.trajectory,
        coarse.offset_s,
        &RigOptions { seed: options.seed, ..RigOptions::default() },
    )?;
    // The rig fit refines the offset on whole rotations, not just their angles.
    let time = coarse.moved_to(offset_s, &tv.trajectory, &fisheye.trajectory);
    let rays = lamp_rays(&inputs.fisheye, &fisheye, &rig, &options.spots)?;
    let views: Vec<Se3> = fisheye
        .trajectory
        .frames()
        .iter()
        .map(|f| rig.map_from_fisheye_world.transform_pose(&f.cam_from_world))
        .collect();
    let surface: Vec<nalgebra::Vector3<f64>> =
        fisheye.scene.points.iter().map(|p| rig.map_from_fisheye_world.act(&p.xyz)).collect();
    let lamps =
        triangulate_lamps(&rays, &views, &surface, &LampOptions { seed: options.seed, ..options.lamps });
    let tv_keyframes: std::collections::HashSet<u32> = tv.keyframe_gray.iter().map(|(k, _)| *k).collect();
    let tv_scene = tv.scene.subset(|f| tv_keyframes.contains(&f.index));
    let landmarks = describe_landmarks(&tv_scene, &tv.keyframe_gray);
    let registered: std::collections::HashSet<u32> = tv_scene.frames.iter().map(|f| f.index).collect();
    let keyframe_images =
        std::mem::take(&mut tv.keyframe_colour).into_iter().filter(|(k, _)| registered.contains(k)).collect();
    let fisheye_keyframes: std::collections::HashSet<u32> =
        fisheye.keyframe_gray.iter().map(|(k, _)| *k).collect();
    progress.end();
    let mut warnings: Vec<String> = time.warning().into_iter().collect();
    if lamps.is_empty() {
        warnings.push(format!(
            "no lamp found in {} spots of {} fisheye frames: lamps must saturate the fisheye image",
            rays.len(),
            fisheye.trajectory.frames().len()
        ));
    }
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let report = LearnReport {
        tv: summary(&tv),
        fisheye: summary(&fisheye),
        fisheye_time_offset_s: time.offset_s,
        time_alignment_residual_deg: time.residual_deg,
        rig: rig.clone(),
        lamps: lamps.len(),
        landmarks: landmarks.len(),
        warnings,
        timings_s: LearnTimings {
            tv: tv_seconds,
            fisheye: fisheye_seconds,
            align: clock.elapsed().as_secs_f64() - tv_seconds - fisheye_seconds,
        },
    };
    let map = StudioMap {
        metres_per_unit: None,
        time,
        rig,
        lamps,
        tv: tv_scene,
        fisheye: fisheye.scene.subset(|f| fisheye_keyframes.contains(&f.index)),
        tv_trajectory: tv.trajectory,
        fisheye_trajectory: fisheye.trajectory,
        landmarks,
        keyframe_images,
        plane: None,
        object: None,
    };
    Ok((map, report))
}

/// Rays towards the bright spots of every posed fisheye frame, in the TV map frame.
fn lamp_rays(
    input: &StreamInput,
    model: &StreamModel,
    rig: &Rig,
    spots: &DetectOptions,
) -> Result<Vec<Ray>, StudioError> {
    let circle = image_circle(&input.camera);
    let posed: std::collections::HashMap<u32, Se3> =
        model.trajectory.frames().iter().map(|f| (f.frame, f.cam_from_world)).collect();
    let mut frames = Vec::new();
    for frame in open_checked(input)? {
        let frame = frame?;
        if let Some(pose) = posed.get(&(frame.index as u32)) {
            frames.push((frame.index as u32, *pose, frame.image));
        }
    }
    let rays = frames
        .par_iter()
        .flat_map_iter(|(index, pose, image)| {
            let cam_from_map = rig.map_from_fisheye_world.transform_pose(pose);
            detect_spots(image, circle, spots).into_iter().filter_map(move |s| {
                let bearing = input.camera.unproject(&s.pixel)?;
                Some(Ray { frame: *index, cam_from_world: cam_from_map, bearing })
            })
        })
        .collect();
    Ok(rays)
}
