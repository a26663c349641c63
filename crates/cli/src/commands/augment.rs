//! `markerless augment`: a show video tracked against the map and composited with the placed
//! object, into `DIR/composite.mp4`, `DIR/poses.csv`, `DIR/report.json` (and `DIR/masks/`), or
//! in a live chain from raw frames on standard input to raw frames on standard output.

use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use markerless_image::RgbImage;
use markerless_image::{save_gray, GrayImage};
use markerless_studio::composite::load_object;
use markerless_studio::{poses_csv, AugmentOptions, Augmenter, MapFolder, PoseSource, PosedFrame};
use markerless_video::{Frame, FrameTimes, Mp4Writer, OpenOptions};
use serde::Serialize;

use crate::output::Output;

/// Arguments of `augment`.
#[derive(clap::Args)]
pub struct Args {
    /// The map folder, learned (`markerless learn`) and with a placed object (`markerless place`).
    map: PathBuf,
    /// The show: an MP4/MOV file or a folder of frames from the TV camera that learned the map;
    /// `-` reads raw frames from standard input (rgb24, the map camera's size, e.g. from
    /// `ffmpeg … -f rawvideo -pix_fmt rgb24 -`).
    #[arg(long)]
    video: PathBuf,
    /// Frame rate of raw frames on standard input without `--frames`, Hz.
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    /// The show frames' times (`frame,t` CSV, seconds; default: the video's).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Output folder: composite.mp4, poses.csv, report.json (and masks/); `-` writes the raw
    /// composited frames (rgb24) to standard output instead, and the report to standard error.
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
    let camera = map.tv_camera().with_context(|| args.map.display().to_string())?.clone();
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let (mut source, fps, frame_count): (
        Box<dyn Iterator<Item = anyhow::Result<Frame>>>,
        f64,
        Option<usize>,
    ) = if args.video.as_os_str() == "-" {
        if !(args.fps.is_finite() && args.fps > 0.0) {
            anyhow::bail!("--fps {}: give the frame rate of the raw frames in Hz, e.g. 25", args.fps);
        }
        let times = args.frames.as_deref().map(FrameTimes::read).transpose()?;
        (Box::new(RawFrames { width: w, height: h, fps: args.fps, times, index: 0 }), args.fps, None)
    } else {
        let options = OpenOptions { frames_csv: args.frames.clone(), ..OpenOptions::default() };
        let source = markerless_video::open(&args.video, &options)?;
        let info = source.info().clone();
        if (info.width, info.height) != (w, h) {
            anyhow::bail!(
                    "{}: the show is {}x{} but the map's TV camera is {w}x{h}; pass the show of the camera that learned this map",
                    args.video.display(),
                    info.width,
                    info.height,
                );
        }
        (Box::new(source.map(|f| f.map_err(anyhow::Error::from))), info.fps, info.frame_count)
    };
    let live = args.out.as_os_str() == "-";
    if live && args.masks {
        anyhow::bail!("--masks needs an output folder, not --out -");
    }
    if !live {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("cannot create {}", args.out.display()))?;
    }
    if args.masks {
        std::fs::create_dir_all(args.out.join("masks"))?;
    }
    let mut augmenter = Augmenter::new(&map, camera, &parts, AugmentOptions::default())?;
    let mut sink = if live {
        Sink::Raw(BufWriter::new(std::io::stdout().lock()))
    } else {
        Sink::Mp4(Box::new(Mp4Writer::create(&args.out.join("composite.mp4"), w, h, fps)?))
    };
    let mut poses = Vec::new();
    let bar = out.progress(frame_count.unwrap_or(0) as u64, "augmenting");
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
            sink.write(&done.composite.image)?;
            stages.encode += t.elapsed().as_secs_f64() * 1e3;
            match done.cam_from_world {
                Some(cam_from_world) => {
                    poses.push(PosedFrame { frame: done.index as u32, t: done.t, cam_from_world })
                }
                None => lost += 1,
            }
            relocalised += usize::from(done.how == PoseSource::Relocalised);
            if args.masks {
                let mask = GrayImage::from_vec(w, h, done.composite.mask).expect("one mask value per pixel");
                save_gray(&mask, &mask_file(&args.out, done.index))?;
            }
            frames += 1;
            bar.inc(1);
        }
    })();
    bar.finish_and_clear();
    sink.finish()?;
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
    if !live {
        let poses_file = args.out.join("poses.csv");
        std::fs::write(&poses_file, poses_csv(&poses))
            .with_context(|| format!("cannot write {}", poses_file.display()))?;
        std::fs::write(args.out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    }
    result.with_context(|| {
        format!("{}: stopped after {frames} frames (their composite is written)", args.video.display())
    })?;
    let human = format!(
        "augmented {frames} frames of {} ({lost} lost, {relocalised} relocalisations) at {:.1} fps -> {}",
        args.video.display(),
        report.fps,
        args.out.join("composite.mp4").display()
    );
    if live {
        // Standard output carries the frames.
        eprintln!("{human}");
        return Ok(());
    }
    out.emit(&report, &human)
}

/// Where composited frames go.
enum Sink<'a> {
    Mp4(Box<Mp4Writer>),
    Raw(BufWriter<std::io::StdoutLock<'a>>),
}

impl Sink<'_> {
    fn write(&mut self, image: &RgbImage) -> anyhow::Result<()> {
        match self {
            Sink::Mp4(w) => Ok(w.write_frame(image)?),
            Sink::Raw(w) => {
                let bytes: Vec<u8> = image.as_slice().iter().flatten().copied().collect();
                w.write_all(&bytes).and_then(|()| w.flush()).context("standard output closed")
            }
        }
    }

    fn finish(self) -> anyhow::Result<()> {
        match self {
            Sink::Mp4(w) => Ok(w.finish().map(|_| ())?),
            Sink::Raw(mut w) => w.flush().context("standard output closed"),
        }
    }
}

/// Raw rgb24 frames of one size from standard input.
struct RawFrames {
    width: usize,
    height: usize,
    fps: f64,
    times: Option<FrameTimes>,
    index: usize,
}

impl Iterator for RawFrames {
    type Item = anyhow::Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut bytes = vec![0u8; self.width * self.height * 3];
        let mut filled = 0;
        let mut input = std::io::stdin().lock();
        while filled < bytes.len() {
            match input.read(&mut bytes[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Some(Err(anyhow::anyhow!("standard input: {e}"))),
            }
        }
        if filled == 0 {
            return None;
        }
        let index = self.index;
        if filled < bytes.len() {
            return Some(Err(anyhow::anyhow!(
                "standard input ended {filled} bytes into frame {index}; each frame is {}x{}x3 bytes of rgb24",
                self.width,
                self.height
            )));
        }
        self.index += 1;
        let t = match &self.times {
            None => index as f64 / self.fps,
            Some(times) => match times.time_of(index) {
                Some(t) => t,
                None => {
                    return Some(Err(anyhow::anyhow!(
                        "--frames has no time for frame {index}; give every frame's time"
                    )))
                }
            },
        };
        let pixels = bytes.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let image = RgbImage::from_vec(self.width, self.height, pixels).expect("width × height pixels");
        Some(Ok(Frame { index, t, image }))
    }
}

fn mask_file(dir: &Path, frame: usize) -> PathBuf {
    dir.join("masks").join(format!("{frame:06}.png"))
}
