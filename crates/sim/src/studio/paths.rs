//! Camera paths (a smooth arc around the table plus handheld jitter) and the walking figure's
//! path, both exact functions of master time.

use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Three sinusoids per axis: a smooth, band-limited wobble with zero mean.
#[derive(Debug, Clone, PartialEq)]
struct Jitter {
    /// Per axis: (amplitude, frequency Hz, phase rad) of each component.
    waves: [[(f64, f64, f64); 3]; 3],
}

impl Jitter {
    fn random(rng: &mut ChaCha8Rng, amplitude: f64) -> Self {
        let mut wave = |k: usize| {
            let f = rng.gen_range(0.4..1.0) * [0.6, 1.7, 4.1][k];
            (amplitude * [1.0, 0.5, 0.25][k], f, rng.gen_range(0.0..TAU))
        };
        Self { waves: std::array::from_fn(|_| std::array::from_fn(&mut wave)) }
    }

    fn at(&self, t: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.waves[i].iter().map(|&(a, f, p)| a * (TAU * f * t + p).sin()).sum())
    }
}

/// Which kind of move a path makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Move {
    /// The learning pass: a wide arc, looking at the table and up to the walls and lamps.
    Learn,
    /// The show: a shorter, lower arc kept on the table, shakier.
    Show,
}

/// The TV camera's path: eye on an ellipse around the table centre, looking at a target that
/// moves between the table and the upper walls, plus handheld position and rotation jitter.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraPath {
    centre: Point3<f64>,
    radii: [f64; 2],
    angles: [f64; 2],
    height: f64,
    seconds: f64,
    /// Target height: low (table) and high (walls, lamps) ends (m).
    target_heights: [f64; 2],
    /// Number of up-and-down looks over the sequence.
    looks: f64,
    shake: Jitter,
    wobble: Jitter,
}

impl CameraPath {
    /// A seeded path of `seconds` around `centre` (the table centre on the floor) for `kind`.
    pub fn random(rng: &mut ChaCha8Rng, kind: Move, centre: Point3<f64>, seconds: f64) -> Self {
        let (radii, sweep, height, target_heights, looks, shake, wobble) = match kind {
            Move::Learn => ([2.6, 1.9], 150f64, 1.55, [0.8, 2.0], 1.5, 0.004, 0.25f64),
            Move::Show => ([2.1, 1.7], 60f64, 1.4, [0.78, 1.05], 0.5, 0.01, 0.6),
        };
        let mid = -PI / 2.0 + rng.gen_range(-0.15..0.15);
        let half = sweep.to_radians() / 2.0;
        let angles = if rng.gen_bool(0.5) { [mid - half, mid + half] } else { [mid + half, mid - half] };
        Self {
            centre,
            radii,
            angles,
            height: height + rng.gen_range(-0.08..0.08),
            seconds,
            target_heights,
            looks,
            shake: Jitter::random(rng, shake),
            wobble: Jitter::random(rng, wobble.to_radians()),
        }
    }

    /// world_from_tv at master time `t` (s) from the sequence start: x right, y down, z forward.
    pub fn world_from_camera(&self, t: f64) -> Isometry3<f64> {
        let s = (t / self.seconds).clamp(0.0, 1.0);
        // Eased progress: zero speed at both ends.
        let e = s - (TAU * s).sin() / TAU;
        let a = self.angles[0] + (self.angles[1] - self.angles[0]) * e;
        let eye = self.centre
            + Vector3::new(self.radii[0] * a.cos(), self.radii[1] * a.sin(), self.height)
            + self.shake.at(t);
        let up_down = (PI * self.looks * s).sin().powi(2);
        let [lo, hi] = self.target_heights;
        let target = self.centre + Vector3::new(0.0, 0.0, lo + (hi - lo) * up_down);
        let forward = (target - eye).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let down = forward.cross(&right);
        let look = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[right, down, forward]));
        let rotation =
            UnitQuaternion::from_rotation_matrix(&look) * UnitQuaternion::from_scaled_axis(self.wobble.at(t));
        Isometry3::from_parts(Translation3::from(eye.coords), rotation)
    }
}

/// A person walking in a straight line at constant speed, feet on the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct FigurePath {
    /// Start point on the floor (world, m).
    pub from: Point3<f64>,
    /// End point on the floor (world, m).
    pub to: Point3<f64>,
    /// Walking time from `from` to `to` (s).
    pub seconds: f64,
}

impl FigurePath {
    /// A walk along world x at `y` (m) across the room over `seconds`, either direction.
    pub fn random(rng: &mut ChaCha8Rng, y: f64, seconds: f64) -> Self {
        let (a, b) = (Point3::new(-2.6, y, 0.0), Point3::new(2.6, y, 0.0));
        let (from, to) = if rng.gen_bool(0.5) { (a, b) } else { (b, a) };
        Self { from, to, seconds }
    }

    /// Floor position (world, m) at master time `t` (s) from the sequence start.
    pub fn position(&self, t: f64) -> Point3<f64> {
        let s = (t / self.seconds).clamp(0.0, 1.0);
        self.from + (self.to - self.from) * s
    }

    /// Walking direction as an angle about world +z from world +x (rad).
    pub fn heading(&self) -> f64 {
        let d = self.to - self.from;
        d.y.atan2(d.x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_camera_keeps_the_table_in_front_and_stays_upright() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for kind in [Move::Learn, Move::Show] {
            let path = CameraPath::random(&mut rng, kind, Point3::origin(), 10.0);
            for k in 0..=50 {
                let pose = path.world_from_camera(k as f64 * 0.2);
                let table_in_cam = pose.inverse() * Point3::new(0.0, 0.0, 0.75);
                assert!(table_in_cam.z > 1.0, "{kind:?} {k}: table behind");
                // Camera x stays horizontal within the wobble: roll is small.
                let right = pose.rotation * Vector3::x();
                assert!(right.z.abs() < 0.05, "{kind:?} roll {}", right.z);
                let eye = pose.translation.vector;
                assert!(eye.x.abs() < 3.0 && eye.y.abs() < 2.2 && (1.2..1.8).contains(&eye.z));
            }
        }
    }
}
