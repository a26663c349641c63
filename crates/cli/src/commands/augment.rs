//! `markerless augment`: a show video tracked against the map and composited with the placed
//! object, into `DIR/composite.mp4`, `DIR/poses.csv`, `DIR/report.json` (and `DIR/masks/`), or
//! in a live chain from raw frames on standard input to raw frames on standard output.

use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};
use std::time::Instant;

use anyhow::Context;
use markerless_image::RgbImage;
use markerless_image::{save_gray, GrayImage};
use markerless_studio::composite::{load_object, Composite};
use markerless_studio::freed::FreedSender;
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
    /// Also send each posed frame's pose as a FreeD D1 packet over UDP to HOST:PORT (studio
    /// frame of the placed object, millimetres; see docs/FORMATS.md).
    #[arg(long, value_name = "HOST:PORT")]
    freed: Option<String>,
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
    let map = folder.load_geometry()?;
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
    let (source, fps, frame_count): (
        Box<dyn Iterator<Item = anyhow::Result<Frame>> + Send>,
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
    let freed = args.freed.as_deref().map(|a| FreedSender::new(a, &map)).transpose()?;
    let mut augmenter = Augmenter::new(&map, camera, &parts, AugmentOptions::default())?;
    if !live {
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("cannot create {}", args.out.display()))?;
    }
    if args.masks {
        std::fs::create_dir_all(args.out.join("masks"))?;
    }
    let sink = if live {
        Sink::Raw(BufWriter::new(std::io::stdout()))
    } else {
        Sink::Mp4(Box::new(Mp4Writer::create(&args.out.join("composite.mp4"), w, h, fps)?))
    };
    let bar = out.progress(frame_count.unwrap_or(0) as u64, "augmenting");
    let clock = Instant::now();
    let pipeline = Pipeline::default();
    // Three stages in their own threads, one frame handed on at a time: decoding, tracking and
    // compositing, encoding. Everything before a failure is written, then the error.
    let (t, done, decode_ms, encoded) = std::thread::scope(|scope| {
        let (frames_in, frames) = std::sync::mpsc::sync_channel::<anyhow::Result<Frame>>(1);
        let (results, results_out) = std::sync::mpsc::sync_channel::<(usize, Composite)>(1);
        let decoder = scope.spawn(|| pipeline.decode(source, frames_in));
        let encoder =
            scope.spawn(|| pipeline.encode(sink, results_out, args.masks.then_some(args.out.as_path())));
        let mut tracked = Tracked::default();
        let done = (|| -> anyhow::Result<()> {
            for frame in frames {
                let done = augmenter.push(frame?)?;
                tracked.stages.track += done.track_ms;
                tracked.stages.render += done.composite.ms[0];
                tracked.stages.composite += done.composite.ms[1];
                match done.cam_from_world {
                    Some(cam_from_world) => {
                        if let Some(freed) = &freed {
                            freed.send(done.index, &cam_from_world)?;
                        }
                        tracked.poses.push(PosedFrame { frame: done.index as u32, t: done.t, cam_from_world })
                    }
                    None => tracked.lost += 1,
                }
                tracked.relocalised += usize::from(done.how == PoseSource::Relocalised);
                if results.send((done.index, done.composite)).is_err() {
                    break; // the encoder stopped: its error is reported below
                }
                bar.inc(1);
            }
            Ok(())
        })();
        drop(results);
        // A failed tracking stage leaves the decoder waiting: dropping `frames` (moved into the
        // loop above) has already told it to stop.
        let encoded = encoder.join().expect("the encoding thread does not panic");
        let decoded = decoder.join().expect("the decoding thread does not panic");
        (tracked, done, decoded, encoded)
    });
    bar.finish_and_clear();
    let seconds = clock.elapsed().as_secs_f64();
    let (encoding, written) = match encoded {
        Ok(e) => (Ok(()), e),
        Err((e, n)) => (Err(e), n),
    };
    let frames = written.frames;
    let per = |v: f64| v / frames.max(1) as f64;
    let report = Report {
        frames,
        lost_frames: t.lost,
        relocalisations: t.relocalised,
        fps: frames as f64 / seconds.max(1e-9),
        latency_frames: pipeline.latency.load(Ordering::Relaxed),
        ms_per_frame: Stages {
            decode: per(decode_ms),
            track: per(t.stages.track),
            render: per(t.stages.render),
            composite: per(t.stages.composite),
            encode: per(written.ms),
        },
    };
    if !live {
        let poses_file = args.out.join("poses.csv");
        std::fs::write(&poses_file, poses_csv(&t.poses))
            .with_context(|| format!("cannot write {}", poses_file.display()))?;
        std::fs::write(args.out.join("report.json"), serde_json::to_string_pretty(&report)? + "\n")?;
    }
    let stopped = |e: anyhow::Error| {
        e.context(format!(
            "{}: stopped after {frames} frames (their composite is written)",
            args.video.display()
        ))
    };
    encoding.map_err(stopped)?;
    done.map_err(stopped)?;
    let to = if live {
        "standard output".to_string()
    } else {
        args.out.join("composite.mp4").display().to_string()
    };
    let human = format!(
        "augmented {frames} frames of {} ({} lost, {} relocalisations) at {:.1} fps, {} frames in flight -> {to}",
        args.video.display(),
        t.lost,
        t.relocalised,
        report.fps,
        report.latency_frames,
    );
    if live {
        // Standard output carries the frames.
        eprintln!("{human}");
        return Ok(());
    }
    out.emit(&report, &human)
}

/// What the tracking stage gathered.
#[derive(Default)]
struct Tracked {
    poses: Vec<PosedFrame>,
    lost: usize,
    relocalised: usize,
    stages: Stages,
}

/// What the encoding stage wrote: frames, and milliseconds spent writing them.
#[derive(Default)]
struct Written {
    frames: usize,
    ms: f64,
}

/// Counts shared by the stages: frames read from the input, frames written, and the most
/// frames ever read but not yet written (the latency).
#[derive(Default)]
struct Pipeline {
    read: AtomicUsize,
    latency: AtomicUsize,
}

impl Pipeline {
    /// Reads frames into `to` until the input ends, fails or nobody listens; milliseconds spent
    /// reading.
    fn decode(
        &self,
        mut source: Box<dyn Iterator<Item = anyhow::Result<Frame>> + Send>,
        to: SyncSender<anyhow::Result<Frame>>,
    ) -> f64 {
        let mut ms = 0.0;
        loop {
            let t = Instant::now();
            let Some(frame) = source.next() else { return ms };
            ms += t.elapsed().as_secs_f64() * 1e3;
            let failed = frame.is_err();
            self.read.fetch_add(1, Ordering::Relaxed);
            if to.send(frame).is_err() || failed {
                return ms;
            }
        }
    }

    /// Writes the composited frames (and masks into `masks_dir`) as they come; on a failure,
    /// the error and what was written before it.
    fn encode(
        &self,
        mut sink: Sink,
        from: Receiver<(usize, Composite)>,
        masks_dir: Option<&Path>,
    ) -> Result<Written, (anyhow::Error, Written)> {
        let mut written = Written::default();
        for (index, composite) in from {
            let t = Instant::now();
            if let Err(e) = sink.write(&composite.image) {
                return Err((e, written));
            }
            written.ms += t.elapsed().as_secs_f64() * 1e3;
            written.frames += 1;
            let in_flight = self.read.load(Ordering::Relaxed) + 1 - written.frames;
            self.latency.fetch_max(in_flight, Ordering::Relaxed);
            if let Some(dir) = masks_dir {
                let (w, h) = composite.image.size();
                let mask = GrayImage::from_vec(w, h, composite.mask).expect("one mask value per pixel");
                if let Err(e) = save_gray(&mask, &mask_file(dir, index)) {
                    return Err((e.into(), written));
                }
            }
        }
        match sink.finish() {
            Ok(()) => Ok(written),
            Err(e) => Err((e, written)),
        }
    }
}

/// Where composited frames go.
enum Sink {
    Mp4(Box<Mp4Writer>),
    Raw(BufWriter<std::io::Stdout>),
}

impl Sink {
    fn write(&mut self, image: &RgbImage) -> anyhow::Result<()> {
        match self {
            Sink::Mp4(w) => Ok(w.write_frame(image)?),
            Sink::Raw(w) => w
                .write_all(image.as_slice().as_flattened())
                .and_then(|()| w.flush())
                .context("standard output closed"),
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
        let mut pixels = vec![[0u8; 3]; self.width * self.height];
        let bytes = pixels.as_flattened_mut();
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
        let image = RgbImage::from_vec(self.width, self.height, pixels).expect("width × height pixels");
        Some(Ok(Frame { index, t, image }))
    }
}

fn mask_file(dir: &Path, frame: usize) -> PathBuf {
    dir.join("masks").join(format!("{frame:06}.png"))
}
