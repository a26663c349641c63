//! The readable JSON summary of a scene (`summary.json` beside `scene.bin`).

use serde::Serialize;

use crate::scene::{ReprojectionStats, Scene};

/// One camera's intrinsics, as in `camera.json`.
#[derive(Clone, Debug, Serialize)]
pub struct CameraSummary {
    /// Model name (`pinhole`, `fisheye_equidistant`, `kannala_brandt`).
    pub model: &'static str,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// `[fx, fy, cx, cy, distortion…]`, pixels and unitless.
    pub params: Vec<f64>,
}

/// One frame's registration state and pose.
#[derive(Clone, Debug, Serialize)]
pub struct FrameSummary {
    /// Frame index in the video.
    pub index: u32,
    /// Image name.
    pub name: String,
    /// Whether the pose was estimated.
    pub registered: bool,
    /// `cam_from_world` rotation `[w, x, y, z]` (registered frames only).
    pub q_cam_from_world: Option<[f64; 4]>,
    /// `cam_from_world` translation, model units (registered frames only).
    pub t_cam_from_world: Option<[f64; 3]>,
    /// Keypoints observing a 3D point.
    pub observations: usize,
}

/// Counts, quality and per-frame poses of a scene.
#[derive(Clone, Debug, Serialize)]
pub struct SceneSummary {
    /// Cameras.
    pub cameras: Vec<CameraSummary>,
    /// Number of frames.
    pub num_frames: usize,
    /// Number of registered frames.
    pub registered_frames: usize,
    /// Number of 3D points.
    pub points: usize,
    /// Mean observations per point.
    pub mean_track_length: f64,
    /// Reprojection error statistics.
    pub reprojection: ReprojectionStats,
    /// Per-frame state.
    pub frames: Vec<FrameSummary>,
}

impl SceneSummary {
    /// Summarises a valid scene.
    pub fn of(scene: &Scene) -> SceneSummary {
        SceneSummary {
            cameras: scene
                .cameras
                .iter()
                .map(|c| CameraSummary {
                    model: c.model().name(),
                    width: c.width(),
                    height: c.height(),
                    params: c.params(),
                })
                .collect(),
            num_frames: scene.frames.len(),
            registered_frames: scene.num_registered(),
            points: scene.points.len(),
            mean_track_length: scene.mean_track_length(),
            reprojection: scene.reprojection_stats(),
            frames: scene
                .frames
                .iter()
                .map(|f| FrameSummary {
                    index: f.index,
                    name: f.name.clone(),
                    registered: f.registered,
                    q_cam_from_world: f
                        .registered
                        .then(|| markerless_geom::quat_to_wxyz(&f.cam_from_world.rotation)),
                    t_cam_from_world: f.registered.then(|| f.cam_from_world.translation.into()),
                    observations: f.keypoints.iter().filter(|k| k.point.is_some()).count(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::sample_scene;

    #[test]
    fn summary_counts_match_the_scene() {
        let s = SceneSummary::of(&sample_scene());
        let json: serde_json::Value = serde_json::to_value(&s).unwrap();
        assert_eq!(json["registered_frames"], 2);
        assert_eq!(json["points"], 12);
        assert_eq!(json["frames"][2]["registered"], false);
        assert!(json["frames"][2]["q_cam_from_world"].is_null());
        assert_eq!(json["frames"][1]["observations"], 12);
        assert_eq!(json["cameras"][1]["model"], "kannala_brandt");
    }
}
