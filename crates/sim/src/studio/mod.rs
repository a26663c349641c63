//! A TV-studio recording with exact ground truth (`markerless simulate studio`).
//!
//! A TV camera (pinhole, 25 fps) with a rigidly mounted upward fisheye (180°, 10 fps) films a
//! textured room with a table, lamps and, in the show, a person walking behind the table. Both
//! cameras expose on ticks of one 100 Hz master clock; each stream's frame times start at 0 on
//! its own clock, the fisheye a seeded 0.5–2 s after the TV. The show is also rendered with a
//! virtual object (the toy car of `assets/`) on the table, lit and shadowed by the lamps, with a
//! mask of the pixels it changed. [`write_recording`] writes the whole folder; see
//! `docs/FORMATS.md` ("Studio recording") for every file.

mod clock;
mod figure;
mod paths;
mod record;
mod room;
mod truth;

use std::path::PathBuf;
use std::sync::Arc;

use markerless_geom::{Camera, CameraModel};
use markerless_image::{CodecError, GrayImage, RgbImage};
use markerless_render::{
    parse_obj, render_detailed, render_detailed_where, CubeRenderer, CubeShadowMap, Fisheye, Lighting,
    ObjError, Object, Pinhole, PointLight, Scene,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub use clock::{tick_time, Rig, Timeline, FISHEYE_TICKS, MASTER_HZ, TV_TICKS};
pub use figure::figure_objects;
pub use paths::{CameraPath, FigurePath, Move};
pub use record::{mp4_video, write_recording, VideoOpener, VideoSink};
pub use room::{Lamp, Room, ROOM, TABLE_HEIGHT, TABLE_SIZE, TABLE_TOP_OBJECT};
pub use truth::{
    FigureSample, FigureTruth, LampTruth, ObjectTruth, PlaneTruth, PoseTruth, RigTruth, SequenceTruth,
    StreamTruth, StudioTruth, TableTruth,
};

/// The virtual object, `assets/toy_car.obj` with its material library.
const OBJECT_OBJ: &str = include_str!("../../../../assets/toy_car.obj");
const OBJECT_MTL: &str = include_str!("../../../../assets/toy_car.mtl");
/// Where the object's OBJ lives, relative to the repository root.
pub const OBJECT_PATH: &str = "assets/toy_car.obj";
/// The figure's height (m).
const FIGURE_HEIGHT: f64 = 1.745;
/// Texels per cube face of the moving figure's shadow maps.
const FIGURE_SHADOW_RESOLUTION: usize = 256;
/// Walking line of the figure behind the table, seen from the show camera (world y, m).
const FIGURE_Y: f64 = 1.25;

/// The fisheye lens model of the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FisheyeModel {
    /// r = f·θ.
    Equidistant,
    /// r = f·θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸) with fixed coefficients [`KB_COEFFICIENTS`].
    KannalaBrandt,
}

/// Kannala–Brandt coefficients of the simulated fisheye lens.
pub const KB_COEFFICIENTS: [f64; 4] = [-0.012, 0.004, -0.0006, 0.00003];

/// What to simulate. `Default` is the standard recording: 960×540 TV, 512×512 equidistant
/// fisheye, 15 s learn, 10 s show, seed 1.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StudioConfig {
    /// Seed of every random choice.
    pub seed: u64,
    /// TV image width (px), even.
    pub tv_width: usize,
    /// TV image height (px), even.
    pub tv_height: usize,
    /// Fisheye image side (px), even.
    pub fisheye_size: usize,
    /// Fisheye lens model.
    pub fisheye_model: FisheyeModel,
    /// Length of the learning sequence (s).
    pub learn_seconds: f64,
    /// Length of the show sequence (s).
    pub show_seconds: f64,
    /// Texels per cube face of the static lamp shadow maps.
    pub shadow_resolution: usize,
}

impl Default for StudioConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            tv_width: 960,
            tv_height: 540,
            fisheye_size: 512,
            fisheye_model: FisheyeModel::Equidistant,
            learn_seconds: 15.0,
            show_seconds: 10.0,
            shadow_resolution: 512,
        }
    }
}

/// The studio recording could not be set up or written.
#[derive(Debug, thiserror::Error)]
pub enum StudioError {
    /// A configuration value is out of range.
    #[error("studio setting `{field}` = {value} is invalid: {requirement}")]
    Config {
        /// The setting's name.
        field: &'static str,
        /// Its value.
        value: String,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A file or folder could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A mask image could not be encoded.
    #[error(transparent)]
    Image(#[from] CodecError),
    /// A video could not be written.
    #[error("cannot write video {path}: {message}")]
    Video {
        /// The video file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The built-in object's OBJ is invalid.
    #[error(transparent)]
    Object(#[from] ObjError),
}

fn invalid(field: &'static str, value: impl ToString, requirement: &'static str) -> StudioError {
    StudioError::Config { field, value: value.to_string(), requirement }
}

fn check_config(c: &StudioConfig) -> Result<(), StudioError> {
    let even = |v: usize| v.is_multiple_of(2);
    if !(16..=1920).contains(&c.tv_width) || !even(c.tv_width) {
        return Err(invalid("tv_width", c.tv_width, "must be even, 16 to 1920 pixels"));
    }
    if !(16..=1080).contains(&c.tv_height) || !even(c.tv_height) {
        return Err(invalid("tv_height", c.tv_height, "must be even, 16 to 1080 pixels"));
    }
    if !(32..=2048).contains(&c.fisheye_size) || !even(c.fisheye_size) {
        return Err(invalid("fisheye_size", c.fisheye_size, "must be even, 32 to 2048 pixels"));
    }
    for (field, v) in [("learn_seconds", c.learn_seconds), ("show_seconds", c.show_seconds)] {
        if !(v.is_finite() && (0.2..=120.0).contains(&v)) {
            return Err(invalid(field, v, "must be 0.2 to 120 seconds"));
        }
    }
    if !(32..=4096).contains(&c.shadow_resolution) {
        return Err(invalid("shadow_resolution", c.shadow_resolution, "must be 32 to 4096 texels"));
    }
    Ok(())
}

/// One sequence: its clocks, camera path and (show) walking figure.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Folder name (`learn` or `show`).
    pub name: &'static str,
    /// Exposure ticks of both cameras.
    pub timeline: Timeline,
    /// The TV camera's path.
    pub path: CameraPath,
    /// The person walking through, if any.
    pub figure: Option<FigurePath>,
}

/// A fully set-up studio; frames render on demand.
pub struct Studio {
    config: StudioConfig,
    room: Room,
    bulbs: Vec<Object>,
    /// Static shadow layer per lamp.
    room_shadows: Vec<Arc<CubeShadowMap>>,
    /// The virtual object in the world and its shadow layer per lamp.
    object: Vec<Object>,
    object_shadows: Vec<Arc<CubeShadowMap>>,
    object_pose: Isometry3<f64>,
    rig: Rig,
    tv: Pinhole,
    tv_camera: Camera,
    fisheye_camera: Camera,
    fisheye_renderer: CubeRenderer,
    learn: Sequence,
    show: Sequence,
}

/// A show frame with the virtual object: the image and its mask (255 object, 128 its shadow,
/// 0 unchanged).
pub struct AugmentedFrame {
    /// The augmented TV image.
    pub image: RgbImage,
    /// The mask.
    pub mask: GrayImage,
}

/// Mask value of pixels showing the virtual object.
pub const MASK_OBJECT: u8 = 255;
/// Mask value of pixels darkened by the virtual object's shadow.
pub const MASK_SHADOW: u8 = 128;

impl Studio {
    /// Draws the room, lamps, rig, paths, figure and object pose for `config` and builds the
    /// static shadow maps.
    pub fn new(config: &StudioConfig) -> Result<Self, StudioError> {
        check_config(config)?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let room = Room::random(&mut rng);
        let rig = Rig::random(&mut rng);
        let centre = Point3::origin();
        let learn = Sequence {
            name: "learn",
            timeline: Timeline::random(&mut rng, config.learn_seconds),
            path: CameraPath::random(&mut rng, Move::Learn, centre, config.learn_seconds),
            figure: None,
        };
        let show = Sequence {
            name: "show",
            timeline: Timeline::random(&mut rng, config.show_seconds),
            path: CameraPath::random(&mut rng, Move::Show, centre, config.show_seconds),
            figure: Some(FigurePath::random(&mut rng, FIGURE_Y, config.show_seconds)),
        };
        let object_pose = Isometry3::from_parts(
            Translation3::new(rng.gen_range(-0.45..0.45), rng.gen_range(-0.18..0.18), TABLE_HEIGHT),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.gen_range(-3.1..3.1)),
        );
        let object_local = parse_obj("toy_car.obj", OBJECT_OBJ, &|name| {
            (name == "toy_car.mtl").then(|| OBJECT_MTL.to_string())
        })?;
        let place = object_pose.cast::<f32>();
        let object: Vec<Object> = object_local
            .into_iter()
            .map(|o| Object { mesh: o.mesh.transformed(&place), material: o.material })
            .collect();
        let bulbs = room.bulbs();
        let layers = |casters: &[Object], resolution: usize| -> Vec<Arc<CubeShadowMap>> {
            room.lamps.iter().map(|l| Arc::new(CubeShadowMap::new(casters, &l.centre, resolution))).collect()
        };
        let room_shadows = layers(&room.objects, config.shadow_resolution);
        let object_shadows = layers(&object, config.shadow_resolution);

        let (w, h) = (config.tv_width, config.tv_height);
        let f = 0.8 * w as f64;
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        let tv = Pinhole::new(w, h, f, f, cx, cy)
            .map_err(|e| invalid("tv_width", e, "must give a valid camera"))?;
        let tv_camera =
            Camera::new(w as u32, h as u32, f, f, cx, cy, CameraModel::Pinhole { distortion: [0.0; 5] })
                .map_err(|e| invalid("tv_width", e, "must give a valid camera"))?;
        let n = config.fisheye_size;
        let (k, model) = match config.fisheye_model {
            FisheyeModel::Equidistant => ([0.0; 4], CameraModel::FisheyeEquidistant),
            FisheyeModel::KannalaBrandt => {
                (KB_COEFFICIENTS, CameraModel::KannalaBrandt { distortion: KB_COEFFICIENTS })
            }
        };
        let c = (n as f64 - 1.0) / 2.0;
        let half_pi = std::f64::consts::FRAC_PI_2;
        let unit = Fisheye::new(n, n, 1.0, c, c, k, half_pi)
            .map_err(|e| invalid("fisheye_size", e, "must give a valid lens"))?;
        // The image circle (θ = 90°) ends two pixels inside the image.
        let ff = (n as f64 / 2.0 - 2.0) / unit.theta_d(half_pi);
        let fisheye = Fisheye { f: ff, ..unit };
        let fisheye_camera = Camera::new(n as u32, n as u32, ff, ff, c, c, model)
            .map_err(|e| invalid("fisheye_size", e, "must give a valid camera"))?;
        // Cube faces sharper than the fisheye's centre resolution.
        let fisheye_renderer = CubeRenderer::new(&fisheye, (2.5 * ff) as usize + 1);
        Ok(Self {
            config: config.clone(),
            room,
            bulbs,
            room_shadows,
            object,
            object_shadows,
            object_pose,
            rig,
            tv,
            tv_camera,
            fisheye_camera,
            fisheye_renderer,
            learn,
            show,
        })
    }

    /// The configuration simulated.
    pub fn config(&self) -> &StudioConfig {
        &self.config
    }

    /// The learning sequence.
    pub fn learn(&self) -> &Sequence {
        &self.learn
    }

    /// The show sequence.
    pub fn show(&self) -> &Sequence {
        &self.show
    }

    /// The room and its lamps.
    pub fn room(&self) -> &Room {
        &self.room
    }

    /// The fisheye mount.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The TV camera (what `tv.json` holds).
    pub fn tv_camera(&self) -> &Camera {
        &self.tv_camera
    }

    /// The fisheye camera (what `fisheye.json` holds).
    pub fn fisheye_camera(&self) -> &Camera {
        &self.fisheye_camera
    }

    /// world_from_tv at master `tick` of `seq`.
    pub fn tv_pose(&self, seq: &Sequence, tick: u64) -> Isometry3<f64> {
        seq.path.world_from_camera(tick_time(tick))
    }

    /// world_from_fisheye at master `tick` of `seq`.
    pub fn fisheye_pose(&self, seq: &Sequence, tick: u64) -> Isometry3<f64> {
        self.rig.fisheye_pose(&self.tv_pose(seq, tick))
    }

    /// The scene at master `tick` of `seq`: room, bulbs, the figure where it walks, lamps with
    /// the room's and the figure's shadows (shadow layers 0 and 1).
    pub fn scene(&self, seq: &Sequence, tick: u64) -> Scene {
        let mut objects = self.room.objects.clone();
        objects.extend(self.bulbs.iter().cloned());
        let t = tick_time(tick);
        let figure = seq.figure.as_ref().map(|f| figure_objects(&f.position(t), f.heading(), t));
        let lights = self
            .room
            .lamps
            .iter()
            .zip(&self.room_shadows)
            .map(|(lamp, room)| {
                let mut shadows = vec![room.clone()];
                if let Some(figure) = &figure {
                    shadows.push(Arc::new(CubeShadowMap::new(
                        figure,
                        &lamp.centre,
                        FIGURE_SHADOW_RESOLUTION,
                    )));
                }
                PointLight { position: lamp.centre.cast(), intensity: room::LAMP_INTENSITY, shadows }
            })
            .collect();
        objects.extend(figure.into_iter().flatten());
        Scene { objects, lighting: Lighting::indoor(room::AMBIENT, lights) }
    }

    /// `scene` with the virtual object added (its objects last, its shadow the last layer of
    /// every lamp); returns the scene, the object's first object index and its layer index.
    fn with_object(&self, scene: &Scene) -> (Scene, usize, usize) {
        let mut scene = scene.clone();
        let first = scene.objects.len();
        scene.objects.extend(self.object.iter().cloned());
        let mut layer = 0;
        for (light, shadow) in scene.lighting.point_lights.iter_mut().zip(&self.object_shadows) {
            layer = light.shadows.len();
            light.shadows.push(shadow.clone());
        }
        (scene, first, layer)
    }

    /// TV frame `frame` of `seq`.
    pub fn render_tv(&self, seq: &Sequence, frame: usize) -> RgbImage {
        let tick = seq.timeline.tv_ticks[frame];
        let pose = self.tv_pose(seq, tick).inverse();
        render_detailed(&self.scene(seq, tick), &self.tv, &pose).image
    }

    /// TV frame `frame` of `seq`, plain and with the virtual object plus its mask.
    pub fn render_tv_augmented(&self, seq: &Sequence, frame: usize) -> (RgbImage, AugmentedFrame) {
        let tick = seq.timeline.tv_ticks[frame];
        let pose = self.tv_pose(seq, tick).inverse();
        let plain_scene = self.scene(seq, tick);
        let (scene, first, layer) = self.with_object(&plain_scene);
        let aug = render_detailed(&scene, &self.tv, &pose);
        let (w, h) = (self.tv.width, self.tv.height);
        let objects = first as u32..(first + self.object.len()) as u32;
        let mask = GrayImage::from_fn(w, h, |x, y| {
            if objects.clone().any(|o| aug.covers(x, y, o)) {
                MASK_OBJECT
            } else if aug.shadow_layers[y * w + x] & (1 << layer) != 0 {
                MASK_SHADOW
            } else {
                0
            }
        });
        // Outside the mask the object changed nothing (no sample sees it, its shadow layer let
        // all light through), so only the masked pixels are shaded again without it.
        let masked = |x: usize, y: usize| mask.get(x, y) != 0;
        let redone = render_detailed_where(&plain_scene, &self.tv, &pose, &masked);
        let plain =
            RgbImage::from_fn(
                w,
                h,
                |x, y| if masked(x, y) { redone.image.get(x, y) } else { aug.image.get(x, y) },
            );
        (plain, AugmentedFrame { image: aug.image, mask })
    }

    /// Object index seen by most samples of each pixel of TV frame `frame` of `seq`
    /// (row-major; [`markerless_render::NO_OBJECT`] for none). Objects are numbered as in
    /// [`Studio::scene`]: the room's first (see [`TABLE_TOP_OBJECT`]), then the bulbs, then the
    /// figure.
    pub fn tv_labels(&self, seq: &Sequence, frame: usize) -> Vec<u32> {
        let tick = seq.timeline.tv_ticks[frame];
        let pose = self.tv_pose(seq, tick).inverse();
        let r = render_detailed(&self.scene(seq, tick), &self.tv, &pose);
        let (w, h) = (self.tv.width, self.tv.height);
        (0..w * h).map(|i| r.object_at(i % w, i / w)).collect()
    }

    /// Fisheye frame `frame` of `seq`.
    pub fn render_fisheye(&self, seq: &Sequence, frame: usize) -> RgbImage {
        let tick = seq.timeline.fisheye_ticks[frame];
        let pose = self.fisheye_pose(seq, tick).inverse();
        self.fisheye_renderer.render(&self.scene(seq, tick), &pose)
    }

    /// The hidden truth of the recording.
    pub fn truth(&self) -> StudioTruth {
        record::truth(self)
    }
}
