//! The volume stage's input: posed keyframes, sparse metric points and gravity.

use markerless_geom::{Camera, Se3};
use markerless_image::RgbImage;
use nalgebra::{Point3, Vector3};

use crate::error::VolumeError;

/// One keyframe: its image and metric pose.
#[derive(Debug, Clone)]
pub struct View {
    /// The keyframe as captured (size of [`Views::camera`]).
    pub image: RgbImage,
    /// Pose, metric world frame to camera frame (x_cam = R·X + t).
    pub cam_from_world: Se3,
}

impl View {
    /// Camera centre in the world frame (m): C = −Rᵀt.
    pub fn centre(&self) -> Point3<f64> {
        self.cam_from_world.inverse() * Point3::origin()
    }
}

/// Everything the volume stage needs from the upstream reconstruction.
#[derive(Debug, Clone)]
pub struct Views {
    /// Intrinsics shared by all keyframes.
    pub camera: Camera,
    /// Keyframes in walk order.
    pub views: Vec<View>,
    /// Sparse metric scene points (world frame, m), ground and pile.
    pub points: Vec<Vector3<f64>>,
    /// Unit vector opposite to gravity in the world frame.
    pub gravity_up: Vector3<f64>,
    /// Relative standard deviation of the metric scale (e.g. 0.004 for 0.4 %).
    pub scale_rel_sigma: f64,
}

impl Views {
    /// Checks sizes, finiteness and counts; names the offending keyframe or point.
    pub fn validate(&self) -> Result<(), VolumeError> {
        let (w, h) = (self.camera.width() as usize, self.camera.height() as usize);
        if self.views.len() < 3 {
            return Err(VolumeError::TooFewKeyframes { given: self.views.len() });
        }
        for (i, v) in self.views.iter().enumerate() {
            if v.image.size() != (w, h) {
                return Err(VolumeError::KeyframeSize {
                    keyframe: i,
                    width: v.image.width(),
                    height: v.image.height(),
                    camera_width: w,
                    camera_height: h,
                });
            }
            let iso = &v.cam_from_world;
            if !(iso.translation.iter().all(|x| x.is_finite())
                && iso.rotation.coords.iter().all(|x| x.is_finite()))
            {
                return Err(VolumeError::NonFinitePose { keyframe: i });
            }
        }
        if let Some(i) = self.points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(VolumeError::NonFinitePoint { index: i });
        }
        let n = self.gravity_up.norm();
        if !(n.is_finite() && (n - 1.0).abs() < 1e-3) {
            return Err(VolumeError::Setting {
                setting: "gravity_up",
                value: format!("a vector of norm {n}"),
                requirement: "a unit vector",
            });
        }
        if !(self.scale_rel_sigma.is_finite() && self.scale_rel_sigma >= 0.0) {
            return Err(VolumeError::Setting {
                setting: "scale_rel_sigma",
                value: self.scale_rel_sigma.to_string(),
                requirement: "finite and non-negative",
            });
        }
        Ok(())
    }
}
