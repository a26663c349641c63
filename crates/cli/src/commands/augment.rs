//! `markerless augment`: a show video tracked against the map and composited with the placed
//! object, into `DIR/composite.mp4`, `DIR/poses.csv`, `DIR/report.json` (and `DIR/masks/`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use markerless_image::{save_gray, GrayImage};
use markerless_studio::composite::load_object;
use markerless_studio::{AugmentOptions, Augmenter, MapFolder, PoseSource};
use markerless_video::{Mp4Writer, OpenOptions};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `augment`.
#[derive(clap::Args)]
pub struct Args {
    /// The map folder, learned (`markerless learn`) and with a placed object (`markerless place`).
    map: PathBuf,
    /// The show: an MP4/MOV file or a folder of frames from the TV camera that learned the map.
    #[arg(long)]
    video: PathBuf,
    /// The show frames' times (`frame,t` CSV, seconds; default: the video's).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Output folder: composite.mp4, poses.csv, report.json (and masks/).
    #[arg(long)]
    out: PathBuf,
    /// Also write masks/NNNNNN.png per frame (255 = object, 128 = its shadow, 0 = unchanged).
    #[arg(long)]
    masks: bool,
}

/// `report.json` of `augment`.
#[derive(Serialize)]
struct Report {
    frames: usize,
    lost_frames: usize,
    relocalisations: usize,
    fps: f64,
    /// Frames between input and output: each frame is written before the next is read.
    latency_frames: usize,
    ms_per_frame: Stages,
}

/// Mean milliseconds per frame of each stage.
#[derive(Default, Serialize)]
struct Stages {
    decode: f64,
    track: f64,
    render: f64,
    composite: f64,
    encode: f64,
}

/// Tracks the show and writes the composite.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    let folder = MapFolder::at(&args.map);
    let map = folder.load()?;
    let object = map.object.as_ref().ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no object placed in this map; run `markerless place` first",
            folder.json_file().display()
        )
    })?;
    let path = if object.path.is_absolute() { object.path.clone() } else { args.map.join(&object.path) };
    let parts = load_object(&path)?;
    let camera = map.tv.cameras.first().cloned().ok_or_else(|| {
        anyhow::anyhow!("{}: the TV model has no camera; learn the map again", args.map.display())
    })?;
    let options = OpenOptions { frames_csv: args.frames.clone(), ..OpenOptions::default() };
    let mut source = markerless_video::open(&args.video, &options)?;
    let info = source.info().clone();
    if (info.width, info.height) != (camera.width() as usize, camera.height() as usize) {
        anyhow::bail!(
            "{}: the show is {}x{} but the map's TV camera is {}x{}; pass the show of the camera that learned this map",
            args.video.display(),
            info.width,
            info.height,
            camera.width(),
            camera.height()
        );
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    if args.masks {
        std::fs::create_dir_all(args.out.join("masks"))?;
    }
    let mut augmenter = Augmenter::new(&map, camera, &parts, AugmentOptions::default())?;
    let mut writer = Mp4Writer::create(&args.out.join("composite.mp4"), info.width, info.height, info.fps)?;
    let mut poses = String::from("frame,t,qw,qx,qy,qz,cx,cy,cz\n");
    let bar = out.progress(info.frame_count.unwrap_or(0) as u64, "augmenting");
    let (mut stages, mut frames, mut lost, mut relocalised) = (Stages::default(), 0usize, 0usize, 0usize);
    let clock = Instant::now();
    // Everything before a failure is written: the composite of the frames done, then the error.
    let result = (|| -> anyhow::Result<()> {
        loop {
            let t = Instant::now();
            let Some(frame) = source.next() else { return Ok(()) };
            let frame = frame?;
            stages.decode += t.elapsed().as_secs_f64() * 1e3;
            let done = augmenter.push(&frame)?;
            stages.track += done.track_ms;
            stages.render += done.composite.ms[0];
            stages.composite += done.composite.ms[1];
            let t = Instant::now();
            writer.write_frame(&done.composite.image)?;
            stages.encode += t.elapsed().as_secs_f64() * 1e3;
            match done.cam_from_world {
                Some(pose) => {
                    let q = pose.rotation.inverse();
                    let c = pose.centre();
                    poses += &format!(
                        "{},{},{},{},{},{},{},{},{}\n",
                        done.index, done.t, q.w, q.i, q.j, q.k, c.x, c.y, c.z
                    );
                }
                None => lost += 1,
            }
            relocalised += usize::from(done.how == PoseSource::Relocalised);
            if args.masks {
                let (w, h) = (info.width, info.height);
                let mask = GrayImage::from_vec(w, h, done.composite.mask).expect("one mask value per pixel");
                save_gray(&mask, &mask_file(&args.out, done.index))?;
            }
            frames += 1;
            bar.inc(1);
        }
    })();
    bar.finish_and_clear();
    writer.finish()?;
    let poses_file = args.out.join("poses.csv");
    std::fs::File::create(&poses_file)
        .and_then(|mut f| f.write_all(poses.as_bytes()))
        .with_context(|| format!("cannot write {}", poses_file.display()))?;
    let seconds = clock.elapsed().as_secs_f64();
    let per = |v: f64| v / frames.max(1) as f64;
    let report = Report {
        frames,
        lost_frames: lost,
        relocalisations: relocalised,
        fps: frames as f64 / seconds.max(1e-9),
        latency_frames: 1,
        ms_per_frame: Stages {
            decode: per(stages.decode),
            track: per(stages.track),
            render: per(stages.render),
            composite: per(stages.composite),
            encode: per(stages.encode),
        },
    };
    std::fs::write(args.out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    result.with_context(|| {
        format!("{}: stopped after {frames} frames (their composite is written)", args.video.display())
    })?;
    let human = format!(
        "augmented {frames} frames of {} ({lost} lost, {relocalised} relocalisations) at {:.1} fps -> {}",
        args.video.display(),
        report.fps,
        args.out.join("composite.mp4").display()
    );
    out.emit(&report, &human)
}

fn mask_file(dir: &Path, frame: usize) -> PathBuf {
    dir.join("masks").join(format!("{frame:06}.png"))
}
