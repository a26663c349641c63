//! Writing a studio recording: videos through a caller-given sink, frame CSVs, cameras, masks
//! and `gt.json`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use markerless_geom::quat_to_wxyz;
use markerless_image::{save_gray, RgbImage};
use markerless_video::Mp4Writer;
use nalgebra::Isometry3;
use rayon::prelude::*;

use super::clock::{tick_time, FISHEYE_TICKS, MASTER_HZ, TV_TICKS};
use super::room::{Room, ROOM, TABLE_HEIGHT, TABLE_SIZE};
use super::truth::*;
use super::{Sequence, Studio, StudioConfig, StudioError, FIGURE_HEIGHT, OBJECT_PATH};

/// An open video file taking frames in order.
pub trait VideoSink {
    /// Appends one frame.
    fn write_frame(&mut self, image: &RgbImage) -> Result<(), String>;
    /// Completes the file.
    fn finish(self: Box<Self>) -> Result<(), String>;
}

/// Opens a video at a path for frames of (width, height) pixels at a frame rate (Hz).
pub type VideoOpener<'a> = dyn Fn(&Path, usize, usize, f64) -> Result<Box<dyn VideoSink>, String> + 'a;

impl VideoSink for Mp4Writer {
    fn write_frame(&mut self, image: &RgbImage) -> Result<(), String> {
        Mp4Writer::write_frame(self, image).map_err(|e| e.to_string())
    }

    fn finish(self: Box<Self>) -> Result<(), String> {
        Mp4Writer::finish(*self).map(drop).map_err(|e| e.to_string())
    }
}

/// A [`VideoOpener`] writing H.264 MP4 files.
pub fn mp4_video(path: &Path, width: usize, height: usize, fps: f64) -> Result<Box<dyn VideoSink>, String> {
    Ok(Box::new(Mp4Writer::create(path, width, height, fps).map_err(|e| e.to_string())?))
}

/// Frames rendered in parallel before they are written in order.
const BATCH: usize = 8;

fn create_dir(dir: &Path) -> Result<(), StudioError> {
    std::fs::create_dir_all(dir).map_err(|source| StudioError::Io { path: dir.to_owned(), source })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), StudioError> {
    std::fs::write(path, bytes).map_err(|source| StudioError::Io { path: path.to_owned(), source })
}

/// A video being written, with its path for error messages.
struct Video {
    path: PathBuf,
    sink: Box<dyn VideoSink>,
}

impl Video {
    fn open(open: &VideoOpener, path: PathBuf, size: (usize, usize), fps: f64) -> Result<Self, StudioError> {
        let sink = open(&path, size.0, size.1, fps)
            .map_err(|message| StudioError::Video { path: path.clone(), message })?;
        Ok(Self { path, sink })
    }

    fn write(&mut self, image: &RgbImage) -> Result<(), StudioError> {
        self.sink
            .write_frame(image)
            .map_err(|message| StudioError::Video { path: self.path.clone(), message })
    }

    fn finish(self) -> Result<(), StudioError> {
        let path = self.path;
        self.sink.finish().map_err(|message| StudioError::Video { path, message })
    }
}

/// `frame,t` rows of frames taken every `ticks_per_frame` master ticks, t from 0.
fn frames_csv(count: usize, ticks_per_frame: u64) -> String {
    let mut s = String::from("frame,t\n");
    for i in 0..count {
        let _ = writeln!(s, "{i},{}", (i as u64 * ticks_per_frame) as f64 / MASTER_HZ);
    }
    s
}

/// Simulates `config` and writes the recording into `dir` (see `docs/FORMATS.md`, "Studio
/// recording"): `tv.json`, `fisheye.json`, `gt.json`, and `learn/`, `show/` with both videos,
/// both frame CSVs, and for the show `tv_augmented.mp4` and `aug_mask/`. Videos go through
/// `open_video`; `progress(done, total)` is called after each rendered frame.
pub fn write_recording(
    config: &StudioConfig,
    dir: &Path,
    open_video: &VideoOpener,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<StudioTruth, StudioError> {
    let studio = Studio::new(config)?;
    create_dir(dir)?;
    write(&dir.join("tv.json"), studio.tv_camera().to_json_string().as_bytes())?;
    write(&dir.join("fisheye.json"), studio.fisheye_camera().to_json_string().as_bytes())?;
    let truth = studio.truth();
    let gt = serde_json::to_string_pretty(&truth).expect("ground truth serializes");
    write(&dir.join("gt.json"), gt.as_bytes())?;
    let total = [studio.learn(), studio.show()]
        .iter()
        .map(|s| s.timeline.tv_ticks.len() + s.timeline.fisheye_ticks.len())
        .sum();
    let done = AtomicUsize::new(0);
    let tick = || progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
    for seq in [studio.learn(), studio.show()] {
        let out = dir.join(seq.name);
        create_dir(&out)?;
        let t = &seq.timeline;
        write(&out.join("tv_frames.csv"), frames_csv(t.tv_ticks.len(), TV_TICKS).as_bytes())?;
        write(&out.join("fisheye_frames.csv"), frames_csv(t.fisheye_ticks.len(), FISHEYE_TICKS).as_bytes())?;
        let tv_size = (config.tv_width, config.tv_height);
        let tv_fps = MASTER_HZ / TV_TICKS as f64;
        let mut tv = Video::open(open_video, out.join("tv.mp4"), tv_size, tv_fps)?;
        let augmented = seq.figure.is_some();
        let mut aug = if augmented {
            create_dir(&out.join("aug_mask"))?;
            Some(Video::open(open_video, out.join("tv_augmented.mp4"), tv_size, tv_fps)?)
        } else {
            None
        };
        for start in (0..t.tv_ticks.len()).step_by(BATCH) {
            let frames: Vec<(RgbImage, Option<RgbImage>)> = (start..(start + BATCH).min(t.tv_ticks.len()))
                .into_par_iter()
                .map(|i| {
                    let result = if augmented {
                        let (plain, a) = studio.render_tv_augmented(seq, i);
                        save_gray(&a.mask, &out.join("aug_mask").join(format!("{i:06}.png")))?;
                        (plain, Some(a.image))
                    } else {
                        (studio.render_tv(seq, i), None)
                    };
                    tick();
                    Ok(result)
                })
                .collect::<Result<_, StudioError>>()?;
            for (plain, a) in &frames {
                tv.write(plain)?;
                if let (Some(video), Some(image)) = (aug.as_mut(), a) {
                    video.write(image)?;
                }
            }
        }
        tv.finish()?;
        if let Some(video) = aug {
            video.finish()?;
        }
        let n = config.fisheye_size;
        let mut fish =
            Video::open(open_video, out.join("fisheye.mp4"), (n, n), MASTER_HZ / FISHEYE_TICKS as f64)?;
        for start in (0..t.fisheye_ticks.len()).step_by(BATCH) {
            let frames: Vec<RgbImage> = (start..(start + BATCH).min(t.fisheye_ticks.len()))
                .into_par_iter()
                .map(|j| {
                    let image = studio.render_fisheye(seq, j);
                    tick();
                    image
                })
                .collect();
            for image in &frames {
                fish.write(image)?;
            }
        }
        fish.finish()?;
    }
    Ok(truth)
}

fn pose_truth(frame: usize, tick: u64, start: u64, pose: &Isometry3<f64>) -> PoseTruth {
    PoseTruth {
        frame,
        tick,
        t: (tick - start) as f64 / MASTER_HZ,
        q_world_from_camera: quat_to_wxyz(&pose.rotation),
        t_world_from_camera: pose.translation.vector.into(),
    }
}

fn sequence_truth(studio: &Studio, seq: &Sequence) -> SequenceTruth {
    let t = &seq.timeline;
    let tv_frames =
        t.tv_ticks.iter().enumerate().map(|(i, &k)| pose_truth(i, k, 0, &studio.tv_pose(seq, k))).collect();
    let fisheye_frames = t
        .fisheye_ticks
        .iter()
        .enumerate()
        .map(|(j, &k)| pose_truth(j, k, t.fisheye_start, &studio.fisheye_pose(seq, k)))
        .collect();
    let figure = seq.figure.as_ref().map(|f| FigureTruth {
        height_m: FIGURE_HEIGHT,
        path: t
            .tv_ticks
            .iter()
            .map(|&k| FigureSample {
                tick: k,
                position: f.position(tick_time(k)).coords.into(),
                heading: f.heading(),
            })
            .collect(),
    });
    SequenceTruth {
        name: seq.name.to_string(),
        fisheye_time_offset_s: t.fisheye_time_offset(),
        tv_start_tick: 0,
        fisheye_start_tick: t.fisheye_start,
        tv_frames,
        fisheye_frames,
        figure,
    }
}

/// The truth of `studio`.
pub(super) fn truth(studio: &Studio) -> StudioTruth {
    let c = studio.config();
    let up = PlaneTruth { normal: [0.0, 0.0, 1.0], d: 0.0 };
    let rig = studio.rig();
    StudioTruth {
        version: 1,
        seed: c.seed,
        master_clock_hz: MASTER_HZ,
        tv: StreamTruth {
            fps: MASTER_HZ / TV_TICKS as f64,
            ticks_per_frame: TV_TICKS,
            width: c.tv_width,
            height: c.tv_height,
            camera: "tv.json".into(),
        },
        fisheye: StreamTruth {
            fps: MASTER_HZ / FISHEYE_TICKS as f64,
            ticks_per_frame: FISHEYE_TICKS,
            width: c.fisheye_size,
            height: c.fisheye_size,
            camera: "fisheye.json".into(),
        },
        rig: RigTruth {
            q_tv_fish: quat_to_wxyz(&rig.tv_from_fisheye.rotation),
            t_tv_fish: rig.tv_from_fisheye.translation.vector.into(),
            misalignment_deg: rig.misalignment.to_degrees(),
        },
        lamps: studio
            .room()
            .lamps
            .iter()
            .map(|l| LampTruth { position: l.centre.coords.into(), radius: l.radius })
            .collect(),
        table: TableTruth {
            plane: PlaneTruth { d: TABLE_HEIGHT, ..up.clone() },
            polygon: Room::table_polygon().iter().map(|p| p.coords.into()).collect(),
            size: TABLE_SIZE,
        },
        floor: up,
        room_size: ROOM,
        object: ObjectTruth {
            path: OBJECT_PATH.into(),
            q_world_object: quat_to_wxyz(&studio.object_pose.rotation),
            t_world_object: studio.object_pose.translation.vector.into(),
            scale: 1.0,
        },
        learn: sequence_truth(studio, studio.learn()),
        show: sequence_truth(studio, studio.show()),
    }
}
