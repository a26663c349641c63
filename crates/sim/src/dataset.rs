//! The simulated recording: configuration, frame rendering and the dataset writer.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use markerless_geom::{quat_to_wxyz, Camera, CameraModel};
use markerless_image::{CodecError, RgbImage};
use markerless_render::{render, resample, Pinhole, Projection, Scene};
use nalgebra::{Isometry3, Point2, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::imu::{self, ImuLog, ImuModel, G};
use crate::pile::Pile;
use crate::scene::{Site, RULER_LENGTH};
use crate::walk::Walk;

/// What to simulate. `Default` is the standard clip: 960×540 at 30 fps for 20 s, seed 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Seed of every random choice (shape, site, walk, IMU, image noise).
    pub seed: u64,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Clip length (s).
    pub seconds: f64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Radial distortion `[k1, k2]` (OpenCV model) of the simulated lens; `None` is ideal pinhole.
    pub distortion: Option<[f64; 2]>,
    /// Standard deviation of additive Gaussian image noise (8-bit grey levels).
    pub noise_sigma: f64,
    /// IMU error model.
    pub imu: ImuModel,
}

impl Config {
    /// Number of frames in the clip.
    pub fn frame_count(&self) -> usize {
        ((self.seconds * self.fps).round() as usize).max(1)
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            seed: 1,
            width: 960,
            height: 540,
            seconds: 20.0,
            fps: 30.0,
            distortion: None,
            noise_sigma: 1.0,
            imu: ImuModel::default(),
        }
    }
}

/// The simulation could not be set up or written.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("simulation setting `{field}` = {value} is invalid: {requirement}")]
    Config {
        /// The setting's name.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A frame index past the end of the clip.
    #[error("frame {index} does not exist: the clip has {count} frames")]
    Frame {
        /// Requested frame.
        index: usize,
        /// Frames in the clip.
        count: usize,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A frame image could not be encoded.
    #[error(transparent)]
    Image(#[from] CodecError),
    /// The video could not be written.
    #[error(transparent)]
    Video(#[from] markerless_video::VideoError),
}

/// Ground truth of one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTruth {
    /// Frame index from 0.
    pub frame: usize,
    /// Container time of the frame, index / fps (s).
    pub t_video: f64,
    /// Frame time on the IMU clock (s): t_video + time_offset_s.
    pub t: f64,
    /// cam_from_world rotation, Hamilton `[w, x, y, z]`.
    pub q_cam_from_world: [f64; 4],
    /// cam_from_world translation (m): x_cam = R·X + t.
    pub t_cam_from_world: [f64; 3],
}

/// Everything the recording hides, written as `gt.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    /// The seed.
    pub seed: u64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    /// Pile volume above the ground (m³), from the closed mesh by the divergence theorem.
    pub volume_m3: f64,
    /// Ground plane `normal · X = offset` (world, m).
    pub ground_plane: GroundPlane,
    /// Ruler end points on its top face (world, m) and their distance.
    pub ruler: RulerTruth,
    /// Gravity in the world frame (m/s²).
    pub gravity: [f64; 3],
    /// IMU time of video time 0: t_imu = t_video + offset (s).
    pub time_offset_s: f64,
    /// x_cam = R_cam_imu · x_imu, rows.
    #[serde(rename = "R_cam_imu")]
    pub r_cam_imu: [[f64; 3]; 3],
    /// IMU model and the biases drawn for this recording.
    pub imu: ImuTruth,
    /// Pile footprint centroid `(x, y)`, radius and top height (m).
    pub pile: PileTruth,
    /// Mean radius of the walk around the pile centre (m).
    pub walk_radius_m: f64,
    /// Per-frame poses.
    pub frames: Vec<FrameTruth>,
}

/// A plane `normal · X = offset`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundPlane {
    /// Unit normal (world).
    pub normal: [f64; 3],
    /// Offset (m).
    pub offset: f64,
}

/// Ruler ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RulerTruth {
    /// End points (world, m).
    pub ends: [[f64; 3]; 2],
    /// Distance between the ends (m).
    pub length_m: f64,
}

/// IMU ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImuTruth {
    /// The error model used.
    pub model: ImuModel,
    /// Gyroscope bias, sensor axes (rad/s).
    pub gyro_bias: [f64; 3],
    /// Accelerometer bias, sensor axes (m/s²).
    pub accel_bias: [f64; 3],
}

/// Pile measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PileTruth {
    /// Footprint centroid (world x, y, m).
    pub centroid: [f64; 2],
    /// Footprint radius from the centroid (m).
    pub radius_m: f64,
    /// Top height above the ground (m).
    pub max_height_m: f64,
}

/// A geom camera seen through the renderer's projection interface.
struct LensProjection<'a>(&'a Camera);

impl Projection for LensProjection<'_> {
    fn size(&self) -> (usize, usize) {
        (self.0.width() as usize, self.0.height() as usize)
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        self.0.project(p).map(Point2::from)
    }

    fn ray(&self, q: &Point2<f64>) -> Option<Vector3<f64>> {
        self.0.unproject(&q.coords)
    }
}

/// A fully set-up simulated recording; frames render on demand.
pub struct PileSim {
    config: Config,
    site: Site,
    scene: Scene,
    walk: Walk,
    /// The camera the recording claims (with distortion if any).
    camera: Camera,
    /// The pinhole actually rasterized (wider when the lens distorts).
    raster_camera: Pinhole,
    imu: ImuLog,
    offset: f64,
}

fn invalid(field: &'static str, value: impl ToString, requirement: &'static str) -> SimError {
    SimError::Config { field, value: value.to_string(), requirement }
}

fn check_config(c: &Config) -> Result<(), SimError> {
    let size = "must be 16 to 8192 pixels";
    if !(16..=8192).contains(&c.width) {
        return Err(invalid("width", c.width, size));
    }
    if !(16..=8192).contains(&c.height) {
        return Err(invalid("height", c.height, size));
    }
    if !(c.fps.is_finite() && c.fps > 0.0 && c.fps <= 240.0) {
        return Err(invalid("fps", c.fps, "must be in (0, 240] frames per second"));
    }
    if !(c.seconds.is_finite() && (0.5..=600.0).contains(&c.seconds)) {
        return Err(invalid("seconds", c.seconds, "must be 0.5 to 600 seconds"));
    }
    if !(c.noise_sigma.is_finite() && (0.0..=50.0).contains(&c.noise_sigma)) {
        return Err(invalid("noise_sigma", c.noise_sigma, "must be 0 to 50 grey levels"));
    }
    let m = &c.imu;
    if !(m.rate_hz.is_finite() && (10.0..=2000.0).contains(&m.rate_hz)) {
        return Err(invalid("imu.rate_hz", m.rate_hz, "must be 10 to 2000 Hz"));
    }
    for (field, v) in [
        ("imu.gyro_noise_density", m.gyro_noise_density),
        ("imu.accel_noise_density", m.accel_noise_density),
        ("imu.gyro_bias_sigma", m.gyro_bias_sigma),
        ("imu.accel_bias_sigma", m.accel_bias_sigma),
    ] {
        if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
            return Err(invalid(field, v, "must be a finite value in [0, 1]"));
        }
    }
    if let Some(k) = c.distortion {
        if !k.iter().all(|v| v.is_finite() && v.abs() <= 0.5) {
            return Err(invalid("distortion", format!("{k:?}"), "k1 and k2 must be finite and within ±0.5"));
        }
    }
    Ok(())
}

/// Pinhole at the camera's pixel size whose field of view covers every ray of `camera`'s image
/// border (the camera itself when it has no distortion).
fn covering_pinhole(camera: &Camera) -> Result<Pinhole, SimError> {
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
    let mut scale: f64 = 1.0;
    let border = (0..w).flat_map(|x| [(x, 0), (x, h - 1)]).chain((0..h).flat_map(|y| [(0, y), (w - 1, y)]));
    for (x, y) in border {
        let ray = camera.unproject(&Vector2::new(x as f64, y as f64)).ok_or_else(|| {
            invalid(
                "distortion",
                format!("{:?}", camera.model().distortion()),
                "must keep the lens invertible up to the image corners",
            )
        })?;
        let (u, v) = (ray.x / ray.z, ray.y / ray.z);
        // The pinhole must image (u, v) inside [−0.5, size − 0.5].
        let need_x = if u > 0.0 {
            (w as f64 - 0.5 - cx) / (fx * u)
        } else if u < 0.0 {
            (-0.5 - cx) / (fx * u)
        } else {
            1.0
        };
        let need_y = if v > 0.0 {
            (h as f64 - 0.5 - cy) / (fy * v)
        } else if v < 0.0 {
            (-0.5 - cy) / (fy * v)
        } else {
            1.0
        };
        scale = scale.min(need_x).min(need_y);
    }
    Pinhole::new(w, h, fx * scale, fy * scale, cx, cy).map_err(|_| {
        invalid("distortion", format!("{:?}", camera.model().distortion()), "leaves no usable field of view")
    })
}

/// Seed of an independent random stream for frame `frame`, row `row`.
fn stream_seed(seed: u64, frame: usize, row: usize) -> u64 {
    let mut z = seed
        ^ (frame as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (row as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl PileSim {
    /// Draws the pile, site, walk and IMU log for `config`.
    pub fn new(config: &Config) -> Result<Self, SimError> {
        check_config(config)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let target_volume = rng.gen_range(5.5f64.ln()..38f64.ln()).exp();
        let pile = Pile::random(&mut rng, target_volume);
        let walk = Walk::random(&mut rng, pile.centroid(), pile.radius(), pile.max_height(), config.seconds);
        let site = Site::random(&mut rng, pile, walk.radius());
        // Shadow texels about the pixel footprint at the pile from the walk.
        let scene = site.scene(rng.gen(), walk.radius() / (0.8 * config.width as f64));
        let offset = imu::random_lead(&mut rng);
        let mut imu_rng = ChaCha8Rng::seed_from_u64(config.seed);
        imu_rng.set_stream(1);
        let imu = imu::simulate(&walk, &config.imu, offset, offset + config.seconds + 0.3, &mut imu_rng);
        let (w, h) = (config.width as u32, config.height as u32);
        let f = 0.8 * config.width as f64;
        let (cx, cy) = ((config.width as f64 - 1.0) / 2.0, (config.height as f64 - 1.0) / 2.0);
        let [k1, k2] = config.distortion.unwrap_or([0.0; 2]);
        let camera =
            Camera::new(w, h, f, f, cx, cy, CameraModel::Pinhole { distortion: [k1, k2, 0.0, 0.0, 0.0] })
                .map_err(|e| invalid("camera", e, "must be a valid camera"))?;
        let raster_camera = covering_pinhole(&camera)?;
        Ok(Self { config: config.clone(), site, scene, walk, camera, raster_camera, imu, offset })
    }

    /// The configuration simulated.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The recording's camera (what `camera.json` holds).
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The placed pile, ruler and distractors.
    pub fn site(&self) -> &Site {
        &self.site
    }

    /// The render scene (meshes in world coordinates, materials, lighting).
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The walk (exact camera motion at any video time).
    pub fn walk(&self) -> &Walk {
        &self.walk
    }

    /// The IMU log with its biases.
    pub fn imu(&self) -> &ImuLog {
        &self.imu
    }

    /// IMU time of video time 0 (s): t_imu = t_video + offset.
    pub fn time_offset(&self) -> f64 {
        self.offset
    }

    /// Number of frames in the clip.
    pub fn frame_count(&self) -> usize {
        self.config.frame_count()
    }

    /// Container time of frame `i` (s): i / fps.
    pub fn frame_time(&self, i: usize) -> f64 {
        i as f64 / self.config.fps
    }

    /// Camera pose of frame `i`.
    pub fn cam_from_world(&self, i: usize) -> Isometry3<f64> {
        self.walk.state(self.frame_time(i)).cam_from_world
    }

    /// Renders frame `i`: rasterized pinhole, remapped through the lens when it distorts, plus
    /// image noise.
    pub fn render_frame(&self, i: usize) -> Result<RgbImage, SimError> {
        let count = self.frame_count();
        if i >= count {
            return Err(SimError::Frame { index: i, count });
        }
        let mut img = render(&self.scene, &self.raster_camera, &self.cam_from_world(i));
        if self.config.distortion.is_some() {
            img = resample(&img, &self.raster_camera, &LensProjection(&self.camera));
        }
        if self.config.noise_sigma > 0.0 {
            let noise =
                Normal::new(0.0, self.config.noise_sigma as f32).expect("sigma checked finite and >= 0");
            let w = img.width();
            img.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(self.config.seed, i, y));
                for px in row {
                    // Rounded to nearest: +0.5, then truncation of the clamped non-negative value.
                    *px = px.map(|c| (c as f32 + noise.sample(&mut rng) + 0.5).clamp(0.0, 255.0) as u8);
                }
            });
        }
        Ok(img)
    }

    /// Renders the frames in order, one at a time (for streaming into a video encoder).
    pub fn frames(&self) -> impl Iterator<Item = Result<RgbImage, SimError>> + '_ {
        (0..self.frame_count()).map(|i| self.render_frame(i))
    }

    /// The hidden truth of the recording.
    pub fn ground_truth(&self) -> GroundTruth {
        let pile = &self.site.pile;
        let r = imu::r_cam_imu();
        let frames = (0..self.frame_count())
            .map(|i| {
                let pose = self.cam_from_world(i);
                let t_video = self.frame_time(i);
                FrameTruth {
                    frame: i,
                    t_video,
                    t: t_video + self.offset,
                    q_cam_from_world: quat_to_wxyz(&pose.rotation),
                    t_cam_from_world: pose.translation.vector.into(),
                }
            })
            .collect();
        GroundTruth {
            seed: self.config.seed,
            fps: self.config.fps,
            width: self.config.width,
            height: self.config.height,
            volume_m3: pile.volume(),
            ground_plane: GroundPlane { normal: [0.0, 0.0, 1.0], offset: 0.0 },
            ruler: RulerTruth { ends: self.site.ruler.ends.map(|p| p.coords.into()), length_m: RULER_LENGTH },
            gravity: [0.0, 0.0, -G],
            time_offset_s: self.offset,
            r_cam_imu: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
            imu: ImuTruth {
                model: self.config.imu.clone(),
                gyro_bias: self.imu.gyro_bias.into(),
                accel_bias: self.imu.accel_bias.into(),
            },
            pile: PileTruth {
                centroid: pile.centroid(),
                radius_m: pile.radius(),
                max_height_m: pile.max_height(),
            },
            walk_radius_m: self.walk.radius(),
            frames,
        }
    }

    /// Writes `frames.csv`, `imu.csv`, `camera.json` and `gt.json` into `dir` (created if needed).
    pub fn write_metadata(&self, dir: &Path) -> Result<(), SimError> {
        create_dir(dir)?;
        let mut frames = String::from("frame,t\n");
        for i in 0..self.frame_count() {
            let _ = writeln!(frames, "{i},{}", self.frame_time(i) + self.offset);
        }
        write(&dir.join("frames.csv"), frames.as_bytes())?;
        let mut imu = String::from("t,gx,gy,gz,ax,ay,az\n");
        for s in &self.imu.samples {
            let (g, a) = (s.gyro, s.accel);
            let _ = writeln!(imu, "{},{},{},{},{},{},{}", s.t, g.x, g.y, g.z, a.x, a.y, a.z);
        }
        write(&dir.join("imu.csv"), imu.as_bytes())?;
        write(&dir.join("camera.json"), self.camera.to_json_string().as_bytes())?;
        let gt = serde_json::to_string_pretty(&self.ground_truth()).expect("ground truth serializes");
        write(&dir.join("gt.json"), gt.as_bytes())
    }
}

fn create_dir(dir: &Path) -> Result<(), SimError> {
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.to_owned(), source })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    std::fs::write(path, bytes).map_err(|source| SimError::Io { path: path.to_owned(), source })
}

/// Simulates `config` and writes the complete dataset (PNG frames, CSVs, camera, truth) into `dir`.
pub fn write_dataset(dir: &Path, config: &Config) -> Result<GroundTruth, SimError> {
    Ok(crate::write_recording(config, dir, crate::ImageFormat::Png, &mut |_| {})?.truth)
}
