//! A simulated pile recording written to a folder: the metadata (`frames.csv`, `imu.csv`,
//! `camera.json`, `gt.json`) and the rendered frames as `video.mp4` and/or `frames/*.png`.

use std::path::Path;

use markerless_image::save_rgb;
use markerless_video::Mp4Writer;
use rayon::prelude::*;

use crate::{Config, GroundTruth, PileSim, SimError};

/// Which image outputs to write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImageFormat {
    /// `video.mp4` (H.264) and `frames/*.png`.
    Both,
    /// `video.mp4` only.
    Mp4,
    /// `frames/*.png` only.
    Png,
}

/// What [`write_recording`] wrote.
#[derive(Clone, Debug)]
pub struct Recorded {
    /// The exact answers (also in `gt.json`).
    pub truth: GroundTruth,
    /// Frames rendered.
    pub frames: usize,
    /// Files written, relative to the folder.
    pub files: Vec<String>,
}

/// Frames rendered in parallel before they are written in order.
const BATCH: usize = 16;

/// Simulates `config` into `dir`, rendering each frame once; `on_frames` is called after each
/// batch with the number of frames written so far.
pub fn write_recording(
    config: &Config,
    dir: &Path,
    format: ImageFormat,
    on_frames: &mut dyn FnMut(usize),
) -> Result<Recorded, SimError> {
    let sim = PileSim::new(config)?;
    sim.write_metadata(dir)?;
    let count = sim.frame_count();
    let frames_dir = dir.join("frames");
    if format != ImageFormat::Mp4 {
        std::fs::create_dir_all(&frames_dir)
            .map_err(|source| SimError::Io { path: frames_dir.clone(), source })?;
    }
    let mut video = match format {
        ImageFormat::Png => None,
        _ => Some(Mp4Writer::create(&dir.join("video.mp4"), config.width, config.height, config.fps)?),
    };
    for start in (0..count).step_by(BATCH) {
        let images = (start..(start + BATCH).min(count))
            .into_par_iter()
            .map(|i| {
                let image = sim.render_frame(i)?;
                if format != ImageFormat::Mp4 {
                    save_rgb(&image, &frames_dir.join(format!("{i:06}.png")))?;
                }
                Ok(image)
            })
            .collect::<Result<Vec<_>, SimError>>()?;
        if let Some(video) = video.as_mut() {
            for image in &images {
                video.write_frame(image)?;
            }
        }
        on_frames(start + images.len());
    }
    if let Some(video) = video {
        video.finish()?;
    }
    let mut files: Vec<String> = ["frames.csv", "imu.csv", "camera.json", "gt.json"].map(String::from).into();
    if format != ImageFormat::Png {
        files.push("video.mp4".into());
    }
    if format != ImageFormat::Mp4 {
        files.push("frames/".into());
    }
    Ok(Recorded { truth: sim.ground_truth(), frames: count, files })
}
