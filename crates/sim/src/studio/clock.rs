//! The rig's clocks and mounting: one 100 Hz master clock, the TV exposing every 4th tick and
//! the fisheye every 10th from a later start, and the fisheye's rigid mount on the TV camera.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Master clock rate (Hz); all exposure times are ticks of it.
pub const MASTER_HZ: f64 = 100.0;
/// Master ticks between TV frames (25 fps).
pub const TV_TICKS: u64 = 4;
/// Master ticks between fisheye frames (10 fps).
pub const FISHEYE_TICKS: u64 = 10;

/// Exposure ticks of both streams of one sequence. The TV's first frame is master tick 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    /// Master tick of each TV frame.
    pub tv_ticks: Vec<u64>,
    /// Master tick of each fisheye frame.
    pub fisheye_ticks: Vec<u64>,
    /// Master tick at which the fisheye's clock reads 0 (its first frame when it has any).
    pub fisheye_start: u64,
}

impl Timeline {
    /// A sequence of `seconds` of TV frames; the fisheye starts a seeded 0.5–2 s later (whole
    /// ticks, an even number) and runs while the TV does. Draws one number from `rng`.
    pub fn random(rng: &mut ChaCha8Rng, seconds: f64) -> Self {
        // An even tick, so every other fisheye frame shares its tick with a TV frame.
        let start = 2 * rng.gen_range(25..=100u64);
        let tv_count = ((seconds * MASTER_HZ / TV_TICKS as f64).round() as u64).max(1);
        let tv_ticks: Vec<u64> = (0..tv_count).map(|i| i * TV_TICKS).collect();
        let last = *tv_ticks.last().expect("at least one frame");
        let fisheye_ticks = (0..).map(|j| start + j * FISHEYE_TICKS).take_while(|&k| k <= last).collect();
        Self { tv_ticks, fisheye_ticks, fisheye_start: start }
    }

    /// `offset` (s) with t_tv = t_fisheye + offset, each stream's clock starting at its first
    /// frame.
    pub fn fisheye_time_offset(&self) -> f64 {
        self.fisheye_start as f64 / MASTER_HZ
    }
}

/// Master time (s) of a tick.
pub fn tick_time(tick: u64) -> f64 {
    tick as f64 / MASTER_HZ
}

/// The fisheye's mount on the TV camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// tv_from_fisheye: maps fisheye-camera coordinates to TV-camera coordinates; its
    /// translation is the fisheye centre in TV coordinates (m).
    pub tv_from_fisheye: Isometry3<f64>,
    /// Angle of the fixed misalignment from the nominal mount (rad).
    pub misalignment: f64,
}

impl Rig {
    /// The nominal mount (fisheye axis = TV up, fisheye image "down" = TV forward) turned by a
    /// seeded 1–4° misalignment, the fisheye 4–9 cm above the TV's centre with a few cm of
    /// sideways and fore-aft offset.
    pub fn random(rng: &mut ChaCha8Rng) -> Self {
        // Columns: fisheye x, y, z axes in TV coordinates (TV: x right, y down, z forward).
        let nominal = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[
            Vector3::x(),
            Vector3::z(),
            -Vector3::y(),
        ]));
        let axis = Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
        let misalignment = rng.gen_range(1.0f64..4.0).to_radians();
        let turn = UnitQuaternion::from_scaled_axis(axis.normalize() * misalignment);
        let rotation = turn * UnitQuaternion::from_rotation_matrix(&nominal);
        let lever =
            Vector3::new(rng.gen_range(-0.04..0.04), rng.gen_range(-0.09..-0.04), rng.gen_range(-0.05..0.03));
        Self { tv_from_fisheye: Isometry3::from_parts(Translation3::from(lever), rotation), misalignment }
    }

    /// world_from_fisheye for a TV pose `world_from_tv`.
    pub fn fisheye_pose(&self, world_from_tv: &Isometry3<f64>) -> Isometry3<f64> {
        world_from_tv * self.tv_from_fisheye
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn streams_tick_at_their_rates_and_the_fisheye_starts_late() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let t = Timeline::random(&mut rng, 15.0);
        assert_eq!(t.tv_ticks.len(), 375);
        assert!(t.tv_ticks.windows(2).all(|w| w[1] - w[0] == TV_TICKS));
        assert!(t.fisheye_ticks.windows(2).all(|w| w[1] - w[0] == FISHEYE_TICKS));
        assert!((0.5..=2.0).contains(&t.fisheye_time_offset()));
        assert!(*t.fisheye_ticks.last().unwrap() <= *t.tv_ticks.last().unwrap());
    }

    #[test]
    fn the_fisheye_looks_along_tv_up_within_the_misalignment() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let rig = Rig::random(&mut rng);
        let axis_in_tv = rig.tv_from_fisheye.rotation * Vector3::z();
        let angle = axis_in_tv.angle(&-Vector3::y());
        assert!(angle <= rig.misalignment + 1e-12 && rig.misalignment < 4.1f64.to_radians());
        assert!(rig.tv_from_fisheye.translation.vector.norm() < 0.12);
    }
}
