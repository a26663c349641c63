//! The up direction of a metric scene without an IMU: the normal of the ground plane, found
//! near the walk's mean image-up direction (the phone is held roughly upright) and pointing
//! towards the cameras (they are above the ground).

use markerless_geom::Se3;
use nalgebra::{Point3, Vector3};

use crate::base::{fit_ground_plane, PlaneFitParams};
use crate::error::VolumeError;
use crate::frame::GravityFrame;

/// Largest angle (rad) between the cameras' mean image-up and the ground normal searched.
const MAX_PRIOR_TILT_RAD: f64 = 0.6;

/// Unit up vector (world) of the ground plane fitted to metric `points` (m), given the keyframe
/// poses (`cam_from_world`, metric world). The plane is searched within 34° of the mean of the
/// cameras' image-up axes (−y of the camera frame), then refitted around its own normal.
pub fn ground_up(
    points: &[Vector3<f64>],
    poses: &[Se3],
    params: &PlaneFitParams,
) -> Result<Vector3<f64>, VolumeError> {
    let prior: Vector3<f64> = poses.iter().map(|p| p.rotation.inverse() * -Vector3::y()).sum();
    if poses.is_empty() || prior.norm() < 1e-6 * poses.len() as f64 {
        return Err(VolumeError::UpUnknown);
    }
    let mut up = prior.normalize();
    for max_tilt_rad in [MAX_PRIOR_TILT_RAD, params.max_tilt_rad] {
        let frame = GravityFrame::new(up);
        let plane = fit_ground_plane(points, &frame, &PlaneFitParams { max_tilt_rad, ..*params })?;
        let [_, c1, c2] = plane.coeffs;
        up = (frame.up - frame.e1 * c1 - frame.e2 * c2).normalize();
    }
    // Cameras stand above the ground.
    let centre = |p: &Se3| (p.inverse() * Point3::origin()).coords;
    let above = poses.iter().map(|p| centre(p).dot(&up)).sum::<f64>() / poses.len() as f64;
    let ground = points.iter().map(|p| p.dot(&up)).sum::<f64>() / points.len() as f64;
    Ok(if above >= ground { up } else { -up })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn recovers_a_tilted_ground_normal_under_a_mound() {
        let up = Vector3::new(0.2, -0.1, 1.0).normalize();
        let frame = GravityFrame::new(up);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let points: Vec<Vector3<f64>> = (0..800)
            .map(|_| {
                let (a, b): (f64, f64) = (rng.gen_range(-8.0..8.0), rng.gen_range(-8.0..8.0));
                let mound: f64 = (2.0 - 0.5 * (a * a + b * b)).max(0.0);
                frame.to_world(a, b, mound + rng.gen_range(-0.01..0.01)).coords
            })
            .collect();
        // Cameras on a circle 1.6 m up, looking at the centre, tilted 15° off the true up.
        let tilt = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.26);
        let poses: Vec<Se3> = (0..12)
            .map(|k| {
                let t = k as f64 * 0.52;
                let c = frame.to_world(6.0 * t.cos(), 6.0 * t.sin(), 1.6);
                let fwd = (frame.to_world(0.0, 0.0, 0.0) - c).normalize();
                let world_from_cam = UnitQuaternion::face_towards(&fwd, &-up) * tilt;
                Se3::new(world_from_cam, c.coords).inverse()
            })
            .collect();
        let got = ground_up(&points, &poses, &PlaneFitParams::default()).unwrap();
        assert!(got.angle(&up) < 0.005, "{got:?} vs {up:?}");
    }
}
