//! Argument groups several commands share.

use std::path::PathBuf;

use markerless_imu::{ImuToCamera, ScaleMethod};
use markerless_stockpile::{ImuOptions, VideoInput};

/// The video and its camera.
#[derive(clap::Args)]
pub struct VideoArgs {
    /// The phone's video: an MP4/MOV file or a folder of images (sorted by name).
    #[arg(long)]
    pub video: PathBuf,
    /// Camera intrinsics (`camera.json`, from `markerless calibrate`); its width and height must
    /// match the video's.
    #[arg(long)]
    pub camera: PathBuf,
    /// Frame timestamps (`frames.csv` from the recording app, header `frame,t`, seconds) replacing
    /// the video's own;
    /// times on the IMU clock make the IMU–video offset zero, without them it is estimated.
    #[arg(long)]
    pub frames: Option<PathBuf>,
}

impl VideoArgs {
    /// The library's video input.
    pub fn input(&self) -> VideoInput {
        VideoInput { video: self.video.clone(), camera: self.camera.clone(), frames: self.frames.clone() }
    }
}

/// Which scale estimator to use.
#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Method {
    /// Visual–inertial alignment with biases and covariance (default).
    VisualInertial,
    /// The published baseline: double integration over the first 100 keyframes.
    Integrate,
}

/// The IMU options of `scale` and `volume`.
#[derive(clap::Args, Clone)]
pub struct ImuArgs {
    /// IMU-to-camera rotation: android (rear camera, default), identity, estimate, or nine
    /// numbers (row-major R_cam_imu).
    #[arg(long, default_value = "android", value_parser = clap::value_parser!(ImuToCamera))]
    pub imu_to_camera: ImuToCamera,
    /// Scale estimator.
    #[arg(long, value_enum, default_value_t = Method::VisualInertial)]
    pub scale_method: Method,
}

impl ImuArgs {
    /// The library's IMU options.
    pub fn options(&self) -> ImuOptions {
        let method = match self.scale_method {
            Method::VisualInertial => ScaleMethod::VisualInertial,
            Method::Integrate => ScaleMethod::Integrate,
        };
        ImuOptions { imu_to_camera: self.imu_to_camera, method }
    }
}

/// A count of at least 1 (e.g. `--max-corners`).
pub fn positive_count(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(format!("{s:?} is not a whole number of at least 1")),
    }
}

/// `N` finite numbers separated by commas (e.g. `--rect 10,20,300,200`); the message names
/// `flag` and shows `example`.
pub fn finite_numbers<const N: usize>(s: &str, flag: &str, what: &str) -> Result<[f64; N], String> {
    let values: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{flag} {s}: {e}; give {what}"))?;
    match <[f64; N]>::try_from(values) {
        Ok(v) if v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(format!("{flag} {s}: give {N} finite numbers, {what}")),
    }
}

/// A positive, finite length in metres (e.g. `--ruler-length`).
pub fn positive_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive length in metres, e.g. 1.0")),
    }
}
