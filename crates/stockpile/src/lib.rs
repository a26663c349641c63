//! The stockpile job as a library: a walk once around a pile filmed with a phone (video, camera
//! intrinsics and, when there is one, the IMU log) becomes the pile's volume in m³ with a 95 %
//! interval, a report and the 3D model.
//!
//! The stages are typed functions — [`track`] a video, [`map`] its keyframes (or both at once:
//! [`reconstruct`]), [`metric_scale`] from the IMU and/or a ruler, the volume
//! ([`markerless_volume::estimate_volume`]) and [`write_report`] — and [`measure`] runs them all,
//! writing every stage's files into a [`Workspace`] folder. Long stages report to a [`Progress`].
//!
//! Frames and units: the model is up to scale until [`metric_scale`]; then metres in a world
//! frame with +z up (opposite to gravity). Poses are `cam_from_world` ([`markerless_geom::Se3`]).
//!
//! Measuring a pile takes a few lines; here on a small simulated walk (480×270, 16 s at 10 fps,
//! with the phone's IMU log):
//!
//! ```
//! use markerless_sim::{write_recording, Config, ImageFormat};
//! use markerless_stockpile::{measure, MeasureOptions, Recording, Silent, VideoInput, Workspace};
//!
//! let dir = tempfile::tempdir()?;
//! let config = Config { seed: 3, width: 480, height: 270, seconds: 16.0, fps: 10.0, ..Config::default() };
//! let truth = write_recording(&config, dir.path(), ImageFormat::Mp4, &mut |_| {})?.truth;
//!
//! let recording = Recording {
//!     input: VideoInput {
//!         video: dir.path().join("video.mp4"),
//!         camera: dir.path().join("camera.json"),
//!         frames: None,
//!     },
//!     imu: Some(dir.path().join("imu.csv")),
//! };
//! let workspace = Workspace::at(&dir.path().join("workspace"));
//! let measured = measure(&recording, &MeasureOptions::default(), &workspace, &Silent)?;
//! let [lo, hi] = measured.report.ci95_m3();
//! println!("{:.2} m³ (95 %: {lo:.2} – {hi:.2}), truth {:.2} m³", measured.report.volume_m3(), truth.volume_m3);
//! assert!((measured.report.volume_m3() / truth.volume_m3 - 1.0).abs() < 0.05);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod measure;
mod progress;
mod report;
mod scale;
mod track;

pub use error::{StockpileError, Untrackable};
pub use markerless_sfm::Workspace;
pub use markerless_video::{Progress, Silent};
pub use measure::{
    measure, reconstruct, scale_workspace, ImuOptions, MeasureOptions, Measurement, Reconstruction,
    Recording, ScaleInputs,
};
pub use progress::Stage;
pub use report::{imu_fit_plot, write_report, Report, Timings};
pub use scale::{
    metric_from_imu, metric_from_ruler, metric_scale, metric_scene, read_imu, timed_poses, video_views,
    views_of, ImuInput, Metric, RulerInput, RulerReport, ScaleReport, ScaleSource,
};
pub use track::{map, track, video_span, VideoInput};
