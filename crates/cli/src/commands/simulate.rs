//! `markerless simulate pile|studio`: a synthetic recording with exact ground truth.

use std::path::PathBuf;

use markerless_sim::studio::{mp4_video, FisheyeModel, StudioConfig};
use markerless_sim::{write_recording, Config, ImageFormat};
use serde::Serialize;

use crate::output::Output;

/// The scenes that can be simulated.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Scene {
    /// A gravel pile on flat ground, filmed walking once around it with a phone (video + IMU).
    Pile,
    /// A TV studio filmed by a TV camera with an upward fisheye on it: `learn/` and `show/`
    /// recordings and the show augmented with a virtual object.
    Studio,
}

/// Fisheye lens of `simulate studio`.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Lens {
    /// r = f·θ.
    Equidistant,
    /// Kannala–Brandt with four coefficients.
    KannalaBrandt,
}

/// Which image outputs to write.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// `video.mp4` (H.264) and `frames/*.png`.
    Both,
    /// `video.mp4` only.
    Mp4,
    /// `frames/*.png` only.
    Png,
}

impl From<Format> for ImageFormat {
    fn from(f: Format) -> ImageFormat {
        match f {
            Format::Both => ImageFormat::Both,
            Format::Mp4 => ImageFormat::Mp4,
            Format::Png => ImageFormat::Png,
        }
    }
}

/// Arguments of `simulate`.
#[derive(clap::Args)]
pub struct Args {
    /// What to simulate.
    scene: Scene,
    /// Folder to write the recording into (created if needed).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the pile's shape, the site, the walk, the IMU noise and the image noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Image width, pixels.
    #[arg(long, default_value_t = 960)]
    width: usize,
    /// Image height, pixels.
    #[arg(long, default_value_t = 540)]
    height: usize,
    /// Clip length, seconds (pile only).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Frame rate, Hz (pile only).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Radial lens distortion `k1,k2` (OpenCV model); ideal pinhole when omitted (pile only).
    #[arg(long, value_delimiter = ',', num_args = 2, value_names = ["K1", "K2"], allow_hyphen_values = true)]
    distortion: Option<Vec<f64>>,
    /// Standard deviation of Gaussian image noise, 8-bit grey levels (pile only).
    #[arg(long, default_value_t = 1.0)]
    noise: f64,
    /// Image outputs to write (pile only).
    #[arg(long, value_enum, default_value_t = Format::Both)]
    format: Format,
    /// Fisheye lens model (studio only).
    #[arg(long, value_enum, default_value_t = Lens::Equidistant)]
    fisheye_model: Lens,
    /// Fisheye image side, pixels (studio only).
    #[arg(long, default_value_t = 512)]
    fisheye_size: usize,
    /// Length of the learn sequence, seconds (studio only).
    #[arg(long, default_value_t = 15.0)]
    learn_seconds: f64,
    /// Length of the show sequence, seconds (studio only).
    #[arg(long, default_value_t = 10.0)]
    show_seconds: f64,
    /// Texels per cube face of each lamp's shadow maps (studio only; lower renders faster with
    /// blockier shadows).
    #[arg(long, default_value_t = 512)]
    shadow_resolution: usize,
}

impl Args {
    /// The simulator configuration these arguments ask for.
    fn config(&self) -> Config {
        Config {
            seed: self.seed,
            width: self.width,
            height: self.height,
            seconds: self.seconds,
            fps: self.fps,
            distortion: self.distortion.as_ref().map(|d| [d[0], d[1]]),
            noise_sigma: self.noise,
            ..Config::default()
        }
    }
}

/// What `simulate` wrote, as printed under `--json`.
#[derive(Serialize)]
struct Summary {
    /// The recording's folder.
    out: PathBuf,
    /// Frames rendered.
    frames: usize,
    /// True pile volume above the ground, m³.
    volume_m3: f64,
    /// True IMU–video offset, s (`t_imu = t_video + offset`).
    time_offset_s: f64,
    /// Files written, relative to `out`.
    files: Vec<String>,
}

/// Writes the recording and prints a summary.
pub fn run(args: &Args, out: &Output) -> anyhow::Result<()> {
    if let Scene::Studio = args.scene {
        return run_studio(args, out);
    }
    let config = args.config();
    let bar = out.progress(config.frame_count() as u64, "rendering");
    let recorded =
        write_recording(&config, &args.out, args.format.into(), &mut |done| bar.set_position(done as u64));
    bar.finish_and_clear();
    let recorded = recorded?;
    let summary = Summary {
        out: args.out.clone(),
        frames: recorded.frames,
        volume_m3: recorded.truth.volume_m3,
        time_offset_s: recorded.truth.time_offset_s,
        files: recorded.files,
    };
    let human = format!(
        "wrote {} frames of a {:.2} m³ pile to {} ({})",
        summary.frames,
        summary.volume_m3,
        summary.out.display(),
        summary.files.join(", ")
    );
    out.emit(&summary, &human)
}

/// What `simulate studio` wrote, as printed under `--json`.
#[derive(Serialize)]
pub struct StudioSummary {
    /// The recording's folder.
    pub out: PathBuf,
    /// TV frames of `learn/` and `show/`.
    pub tv_frames: [usize; 2],
    /// Fisheye frames of `learn/` and `show/`.
    pub fisheye_frames: [usize; 2],
    /// True fisheye clock offsets of `learn/` and `show/`, s (t_tv = t_fisheye + offset).
    pub fisheye_time_offsets_s: [f64; 2],
}

/// `simulate studio`: writes the learn and show recordings with their ground truth.
fn run_studio(args: &Args, out: &Output) -> anyhow::Result<()> {
    let config = StudioConfig {
        seed: args.seed,
        tv_width: args.width,
        tv_height: args.height,
        fisheye_size: args.fisheye_size,
        fisheye_model: match args.fisheye_model {
            Lens::Equidistant => FisheyeModel::Equidistant,
            Lens::KannalaBrandt => FisheyeModel::KannalaBrandt,
        },
        learn_seconds: args.learn_seconds,
        show_seconds: args.show_seconds,
        shadow_resolution: args.shadow_resolution,
    };
    let bar = out.progress(0, "rendering");
    let truth = markerless_sim::studio::write_recording(&config, &args.out, &mp4_video, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let [learn, show] = [&truth.learn, &truth.show];
    let summary = StudioSummary {
        out: args.out.clone(),
        tv_frames: [learn.tv_frames.len(), show.tv_frames.len()],
        fisheye_frames: [learn.fisheye_frames.len(), show.fisheye_frames.len()],
        fisheye_time_offsets_s: [learn.fisheye_time_offset_s, show.fisheye_time_offset_s],
    };
    let human = format!(
        "wrote a studio recording to {}: learn {} TV + {} fisheye frames, show {} + {} (with tv_augmented.mp4, aug_mask/), gt.json",
        summary.out.display(),
        summary.tv_frames[0],
        summary.fisheye_frames[0],
        summary.tv_frames[1],
        summary.fisheye_frames[1]
    );
    out.emit(&summary, &human)
}
