//! Synthetic video tracks with exact ground truth: points on a ground disk and a pile, a
//! camera walking a circle around them looking at the pile, projected with Gaussian noise and a
//! few gross outliers.

#![allow(dead_code)]

use markerless_geom::{Camera, Se3, Sim3};
use markerless_sfm::Scene;
use markerless_track::{Observation, Track, Tracks};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A synthetic recording: tracks, camera and the ground-truth pose of every frame.
pub struct Synthetic {
    pub tracks: Tracks,
    pub camera: Camera,
    pub poses: Vec<Se3>,
}

/// `cam_from_world` of a camera at `centre` looking at `target`, world +z up.
pub fn look_at(centre: Vector3<f64>, target: Vector3<f64>) -> Se3 {
    let z = (target - centre).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let world_from_cam = Matrix3::from_columns(&[x, y, z]);
    let r =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(world_from_cam.transpose()));
    Se3::new(r, -(r * centre))
}

/// Options of [`make`].
pub struct Setup {
    pub frames: usize,
    pub keyframe_every: usize,
    /// Fraction of the circle walked.
    pub arc: f64,
    /// Radius of the walk, metres (0: a tripod turning in place).
    pub radius: f64,
    pub noise_px: f64,
    pub outlier_rate: f64,
    pub seed: u64,
}

impl Default for Setup {
    fn default() -> Self {
        Self {
            frames: 60,
            keyframe_every: 2,
            arc: 0.75,
            radius: 8.0,
            noise_px: 0.3,
            outlier_rate: 0.02,
            seed: 7,
        }
    }
}

/// World points: 500 on the ground disk of radius 7 m, 400 on a pile of radius 3 m, 2 m high.
pub fn points(rng: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    let mut pts = Vec::new();
    for i in 0..900 {
        let a = rng.gen_range(0.0..std::f64::consts::TAU);
        if i < 500 {
            let r = 7.0 * rng.gen::<f64>().sqrt();
            pts.push(Vector3::new(r * a.cos(), r * a.sin(), 0.0));
        } else {
            let r = 3.0 * rng.gen::<f64>().sqrt();
            let h = 2.0 * (1.0 - (r / 3.0).powi(2));
            pts.push(Vector3::new(r * a.cos(), r * a.sin(), h));
        }
    }
    pts
}

pub fn make(setup: &Setup) -> Synthetic {
    let mut rng = ChaCha8Rng::seed_from_u64(setup.seed);
    let camera = Camera::pinhole(640, 480, 500.0, 500.0, 319.5, 239.5).unwrap();
    let world = points(&mut rng);
    let poses: Vec<Se3> = (0..setup.frames)
        .map(|i| {
            let a = setup.arc * std::f64::consts::TAU * i as f64 / setup.frames as f64;
            let bob = if setup.radius > 0.0 { 0.1 * (3.0 * a).sin() } else { 0.0 };
            let c = Vector3::new(setup.radius * a.cos(), setup.radius * a.sin(), 1.6 + bob);
            let target = if setup.radius > 0.0 {
                Vector3::new(0.0, 0.0, 0.6)
            } else {
                c + Vector3::new((a + 1.0).cos(), (a + 1.0).sin(), -0.4)
            };
            look_at(c, target)
        })
        .collect();
    let noise = Normal::new(0.0, setup.noise_px.max(1e-12)).unwrap();
    let mut tracks = Vec::new();
    for x in &world {
        // A track follows the point over each run of consecutive frames where it is visible.
        let mut current: Vec<Observation> = Vec::new();
        for (f, pose) in poses.iter().enumerate() {
            let seen = camera.project(&pose.act(x)).filter(|p| camera.contains(p) && pose.act(x).z > 0.5);
            match seen {
                Some(p) => {
                    let mut q = p + Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng));
                    if rng.gen::<f64>() < setup.outlier_rate {
                        q += Vector2::new(rng.gen_range(-25.0..25.0), rng.gen_range(-25.0..25.0));
                    }
                    current.push(Observation { frame: f as u32, x: q.x as f32, y: q.y as f32 });
                }
                None if !current.is_empty() => {
                    tracks.push(Track { id: tracks.len() as u64, observations: std::mem::take(&mut current) })
                }
                None => {}
            }
        }
        if !current.is_empty() {
            tracks.push(Track { id: tracks.len() as u64, observations: current });
        }
    }
    let tracks = Tracks {
        width: 640,
        height: 480,
        timestamps: (0..setup.frames).map(|i| i as f64 / 30.0).collect(),
        keyframes: (0..setup.frames as u32).step_by(setup.keyframe_every).collect(),
        tracks,
    };
    Synthetic { tracks, camera, poses }
}

/// Pose accuracy of the registered frames of `scene` against `truth` (indexed by frame):
/// (largest centre error / trajectory length, largest rotation error in degrees) after a
/// Sim(3) alignment of the centres.
pub fn pose_errors(scene: &Scene, truth: &[Se3]) -> (f64, f64) {
    let reg: Vec<_> = scene.frames.iter().filter(|f| f.registered).collect();
    let est: Vec<Vector3<f64>> = reg.iter().map(|f| f.cam_from_world.centre()).collect();
    let gt: Vec<Vector3<f64>> = reg.iter().map(|f| truth[f.index as usize].centre()).collect();
    let s: Sim3 = markerless_geom::umeyama(&est, &gt, true).unwrap();
    let length: f64 = gt.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let centre = est.iter().zip(&gt).map(|(e, g)| (s.act(e) - g).norm()).fold(0.0, f64::max) / length;
    let rotation = reg
        .iter()
        .map(|f| {
            let aligned = s.transform_pose(&f.cam_from_world);
            markerless_geom::rotation_distance(&aligned.rotation, &truth[f.index as usize].rotation)
                .to_degrees()
        })
        .fold(0.0, f64::max);
    (centre, rotation)
}

/// Largest rotation error (degrees) of the registered frames relative to the first registered
/// one (`R_i R_0ᵀ` against the truth): free of any alignment.
pub fn relative_rotation_error(scene: &Scene, truth: &[Se3]) -> f64 {
    let reg: Vec<_> = scene.frames.iter().filter(|f| f.registered).collect();
    let (e0, g0) = (reg[0].cam_from_world.rotation, truth[reg[0].index as usize].rotation);
    reg.iter()
        .map(|f| {
            let e = f.cam_from_world.rotation * e0.inverse();
            let g = truth[f.index as usize].rotation * g0.inverse();
            markerless_geom::rotation_distance(&e, &g).to_degrees()
        })
        .fold(0.0, f64::max)
}

/// `../shared/data/<rel>` seen from this crate; panics naming the path when the project's
/// shared data folder is missing (a test on real data must not pass without it).
pub fn shared_data(rel: &str) -> std::path::PathBuf {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data").join(rel);
    assert!(
        p.exists(),
        "{} missing: the tests need the project's shared data folder beside the repo (CI has it)",
        p.display()
    );
    p
}
