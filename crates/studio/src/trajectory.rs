//! A camera's poses over time, interpolated between frames: rotation by slerp, centre linearly.

use markerless_geom::{Se3, Sim3};
use nalgebra::Vector3;

/// One posed frame: index in its stream, time (s, the stream's clock) and `cam_from_world`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PosedFrame {
    /// Frame index in the stream (from 0).
    pub frame: u32,
    /// Time, seconds on the stream's clock.
    pub t: f64,
    /// `cam_from_world` in the stream's reconstruction frame.
    pub cam_from_world: Se3,
}

/// The posed frames of one stream in time order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    frames: Vec<PosedFrame>,
}

impl Trajectory {
    /// A trajectory of `frames`, sorted by time (frames with equal or non-finite times are
    /// dropped after the first).
    pub fn new(mut frames: Vec<PosedFrame>) -> Self {
        frames.retain(|f| f.t.is_finite());
        frames.sort_by(|a, b| a.t.total_cmp(&b.t));
        frames.dedup_by(|b, a| b.t <= a.t);
        Self { frames }
    }

    /// The posed frames in time order.
    pub fn frames(&self) -> &[PosedFrame] {
        &self.frames
    }

    /// The trajectory in the frame `world' = sim(world)`.
    pub fn transformed(&self, sim: &Sim3) -> Trajectory {
        let frames = self
            .frames
            .iter()
            .map(|f| PosedFrame { cam_from_world: sim.transform_pose(&f.cam_from_world), ..*f })
            .collect();
        Trajectory { frames }
    }

    /// First and last time, seconds; `None` when empty.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.frames.first()?.t, self.frames.last()?.t))
    }

    /// Median spacing of the posed frames, seconds; `None` with fewer than two.
    pub fn median_period(&self) -> Option<f64> {
        let mut dt: Vec<f64> = self.frames.windows(2).map(|w| w[1].t - w[0].t).collect();
        dt.sort_by(f64::total_cmp);
        dt.get(dt.len() / 2).copied()
    }

    /// `cam_from_world` at time `t` (s), interpolated between the posed frames around it;
    /// `None` outside the span or across a gap longer than `max_gap` seconds.
    pub fn at(&self, t: f64, max_gap: f64) -> Option<Se3> {
        let i = self.frames.partition_point(|f| f.t <= t);
        if i == 0 {
            return None;
        }
        let a = &self.frames[i - 1];
        if a.t == t {
            return Some(a.cam_from_world);
        }
        let b = self.frames.get(i)?;
        if b.t - a.t > max_gap {
            return None;
        }
        Some(interpolate(&a.cam_from_world, &b.cam_from_world, (t - a.t) / (b.t - a.t)))
    }
}

/// The pose a fraction `s` ∈ [0, 1] of the way from `a` to `b`: world-frame rotation slerped,
/// camera centre on the straight line.
pub fn interpolate(a: &Se3, b: &Se3, s: f64) -> Se3 {
    let rotation = a.rotation.slerp(&b.rotation, s);
    let centre: Vector3<f64> = a.centre() * (1.0 - s) + b.centre() * s;
    Se3::new(rotation, -(rotation * centre))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn pose(angle: f64, centre: Vector3<f64>) -> Se3 {
        let r = UnitQuaternion::from_euler_angles(0.1, angle, 0.0);
        Se3::new(r, -(r * centre))
    }

    #[test]
    fn interpolates_rotation_and_centre_between_frames() {
        let a = PosedFrame { frame: 0, t: 1.0, cam_from_world: pose(0.0, Vector3::new(0.0, 0.0, 0.0)) };
        let b = PosedFrame { frame: 1, t: 2.0, cam_from_world: pose(0.2, Vector3::new(1.0, 2.0, 0.0)) };
        let traj = Trajectory::new(vec![b, a]);
        let mid = traj.at(1.25, 1.5).unwrap();
        assert!((mid.centre() - Vector3::new(0.25, 0.5, 0.0)).norm() < 1e-12);
        let expected = a.cam_from_world.rotation.slerp(&b.cam_from_world.rotation, 0.25);
        assert!(mid.rotation.angle_to(&expected) < 1e-12);
        assert_eq!(traj.at(1.0, 1.5), Some(a.cam_from_world));
        assert!(traj.at(0.9, 1.5).is_none() && traj.at(2.1, 1.5).is_none());
        assert!(traj.at(1.5, 0.5).is_none(), "a gap longer than max_gap is not bridged");
        assert_eq!(traj.span(), Some((1.0, 2.0)));
    }
}
