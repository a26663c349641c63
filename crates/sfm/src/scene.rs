//! The scene model: cameras (intrinsics), frames with `cam_from_world` poses and 2D keypoints,
//! and 3D points with colours and tracks. Ids are indices: a frame's `camera` indexes
//! [`Scene::cameras`], a keypoint's `point` indexes [`Scene::points`], and a track element names
//! a frame index into [`Scene::frames`] and a keypoint index into that frame's keypoints.

use markerless_geom::{Camera, Se3, Sim3};
use nalgebra::{Vector2, Vector3};
use serde::Serialize;

/// A 2D observation in a frame: pixel position and the 3D point it observes, if any.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keypoint {
    /// Pixel position (pixel centres at integers).
    pub xy: Vector2<f64>,
    /// Index into [`Scene::points`] of the observed point.
    pub point: Option<u32>,
}

/// One image of the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Image name, e.g. `000042.png` (COLMAP `NAME`).
    pub name: String,
    /// Frame index in the video (from 0).
    pub index: u32,
    /// Index into [`Scene::cameras`].
    pub camera: u32,
    /// Pose `cam_from_world`; meaningful only when `registered`.
    pub cam_from_world: Se3,
    /// Whether the pose was estimated.
    pub registered: bool,
    /// 2D keypoints (COLMAP `POINTS2D`).
    pub keypoints: Vec<Keypoint>,
}

/// One observation of a 3D point: which frame and which keypoint in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrackElement {
    /// Index into [`Scene::frames`].
    pub frame: u32,
    /// Index into that frame's `keypoints`.
    pub keypoint: u32,
}

/// A triangulated world point.
#[derive(Clone, Debug, PartialEq)]
pub struct Point3D {
    /// Position, world frame (model units).
    pub xyz: Vector3<f64>,
    /// Colour, 8-bit RGB.
    pub colour: [u8; 3],
    /// The frames and keypoints observing it.
    pub track: Vec<TrackElement>,
}

/// A reconstruction.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Scene {
    /// Camera intrinsics.
    pub cameras: Vec<Camera>,
    /// Frames, registered or not.
    pub frames: Vec<Frame>,
    /// 3D points.
    pub points: Vec<Point3D>,
}

/// An inconsistent scene: a dangling id, a non-finite value or a broken track.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("inconsistent scene: {0}")]
pub struct SceneError(pub String);

/// Reprojection statistics over every observation of every point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ReprojectionStats {
    /// Observations measured.
    pub observations: usize,
    /// Observations whose point does not project (behind the camera or outside the model).
    pub unprojectable: usize,
    /// Root mean square reprojection error, pixels.
    pub rmse_px: f64,
    /// Mean reprojection error, pixels.
    pub mean_px: f64,
    /// Largest reprojection error, pixels.
    pub max_px: f64,
}

fn finite_pose(pose: &Se3) -> bool {
    pose.rotation.coords.iter().chain(pose.translation.iter()).all(|v| v.is_finite())
}

impl Scene {
    /// Number of registered frames.
    pub fn num_registered(&self) -> usize {
        self.frames.iter().filter(|f| f.registered).count()
    }

    /// The scene in the frame `world' = sim(world)`: poses and points mapped, the rest kept.
    pub fn transformed(&self, sim: &Sim3) -> Scene {
        let mut out = self.clone();
        for f in &mut out.frames {
            f.cam_from_world = sim.transform_pose(&f.cam_from_world);
        }
        for p in &mut out.points {
            p.xyz = sim.act(&p.xyz);
        }
        out
    }

    /// The registered frames that `keep` accepts, with the points they still see from two or
    /// more of them (observations in other frames dropped, keypoints kept).
    pub fn subset(&self, keep: impl Fn(&Frame) -> bool) -> Scene {
        let mut new_index = vec![None; self.frames.len()];
        let mut frames = Vec::new();
        for (i, f) in self.frames.iter().enumerate().filter(|(_, f)| f.registered && keep(f)) {
            new_index[i] = Some(frames.len() as u32);
            let mut frame = f.clone();
            frame.keypoints.iter_mut().for_each(|k| k.point = None);
            frames.push(frame);
        }
        let mut points = Vec::new();
        for p in &self.points {
            let track: Vec<TrackElement> = p
                .track
                .iter()
                .filter_map(|e| {
                    Some(TrackElement { frame: new_index[e.frame as usize]?, keypoint: e.keypoint })
                })
                .collect();
            if track.len() < 2 {
                continue;
            }
            for e in &track {
                frames[e.frame as usize].keypoints[e.keypoint as usize].point = Some(points.len() as u32);
            }
            points.push(Point3D { xyz: p.xyz, colour: p.colour, track });
        }
        Scene { cameras: self.cameras.clone(), frames, points }
    }

    /// Mean number of observations per point (0 without points).
    pub fn mean_track_length(&self) -> f64 {
        if self.points.is_empty() {
            return 0.0;
        }
        self.points.iter().map(|p| p.track.len()).sum::<usize>() as f64 / self.points.len() as f64
    }

    /// Checks every id and back-reference, the finiteness of poses and points, and that every
    /// observation is in a registered frame.
    pub fn validate(&self) -> Result<(), SceneError> {
        let err = |s: String| Err(SceneError(s));
        let mut seen: Vec<Vec<bool>> = Vec::with_capacity(self.frames.len());
        for (f, frame) in self.frames.iter().enumerate() {
            if frame.camera as usize >= self.cameras.len() {
                return err(format!(
                    "frame {f} ({}) uses camera {} of {}",
                    frame.name,
                    frame.camera,
                    self.cameras.len()
                ));
            }
            if frame.registered && !finite_pose(&frame.cam_from_world) {
                return err(format!("frame {f} ({}) has a non-finite pose", frame.name));
            }
            for (k, kp) in frame.keypoints.iter().enumerate() {
                if !kp.xy.iter().all(|v| v.is_finite()) {
                    return err(format!("frame {f} ({}) keypoint {k} is not finite", frame.name));
                }
                if let Some(p) = kp.point {
                    if p as usize >= self.points.len() {
                        return err(format!(
                            "frame {f} keypoint {k} observes point {p} of {}",
                            self.points.len()
                        ));
                    }
                }
            }
            seen.push(vec![false; frame.keypoints.len()]);
        }
        let mut observations = 0usize;
        for (p, point) in self.points.iter().enumerate() {
            if !point.xyz.iter().all(|v| v.is_finite()) {
                return err(format!("point {p} is not finite"));
            }
            if point.track.is_empty() {
                return err(format!("point {p} has an empty track"));
            }
            for e in &point.track {
                let Some(frame) = self.frames.get(e.frame as usize) else {
                    return err(format!(
                        "point {p} is observed in frame {} of {}",
                        e.frame,
                        self.frames.len()
                    ));
                };
                if !frame.registered {
                    return err(format!(
                        "point {p} is observed in unregistered frame {} ({})",
                        e.frame, frame.name
                    ));
                }
                match frame.keypoints.get(e.keypoint as usize) {
                    Some(kp) if kp.point == Some(p as u32) => {}
                    _ => {
                        return err(format!(
                            "point {p}: frame {} keypoint {} does not point back to it",
                            e.frame, e.keypoint
                        ))
                    }
                }
                let flag = &mut seen[e.frame as usize][e.keypoint as usize];
                if *flag {
                    return err(format!("frame {} keypoint {} is in a track twice", e.frame, e.keypoint));
                }
                *flag = true;
                observations += 1;
            }
        }
        let referenced = self.frames.iter().flat_map(|f| &f.keypoints).filter(|k| k.point.is_some()).count();
        if referenced != observations {
            return err(format!(
                "{referenced} keypoints name a point but the tracks hold {observations} observations"
            ));
        }
        Ok(())
    }

    /// Reprojection error of every track element, pixels. Assumes a valid scene.
    pub fn reprojection_errors(&self) -> Vec<Option<f64>> {
        let mut out = Vec::with_capacity(self.points.iter().map(|p| p.track.len()).sum());
        for point in &self.points {
            for e in &point.track {
                let frame = &self.frames[e.frame as usize];
                let camera = &self.cameras[frame.camera as usize];
                let kp = &frame.keypoints[e.keypoint as usize];
                out.push(camera.project(&frame.cam_from_world.act(&point.xyz)).map(|px| (px - kp.xy).norm()));
            }
        }
        out
    }

    /// Reprojection statistics over all observations (zeros without observations).
    pub fn reprojection_stats(&self) -> ReprojectionStats {
        let errors = self.reprojection_errors();
        let valid: Vec<f64> = errors.iter().flatten().copied().collect();
        let n = valid.len().max(1) as f64;
        ReprojectionStats {
            observations: errors.len(),
            unprojectable: errors.len() - valid.len(),
            rmse_px: (valid.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
            mean_px: valid.iter().sum::<f64>() / n,
            max_px: valid.iter().copied().fold(0.0, f64::max),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    /// A small valid scene: two cameras, three frames (one unregistered), points seen twice or
    /// three times with exact projections.
    pub(crate) fn sample_scene() -> Scene {
        let cameras = vec![
            Camera::pinhole(640, 480, 500.0, 510.0, 319.5, 239.5).unwrap(),
            Camera::new(
                320,
                240,
                200.0,
                200.0,
                160.0,
                120.0,
                markerless_geom::CameraModel::KannalaBrandt { distortion: [0.01, -0.002, 0.0005, 0.0] },
            )
            .unwrap(),
        ];
        let poses = [
            Se3::identity(),
            Se3::new(UnitQuaternion::from_euler_angles(0.01, -0.05, 0.02), Vector3::new(-0.3, 0.02, 0.01)),
            Se3::new(UnitQuaternion::from_euler_angles(-0.02, 0.04, 0.0), Vector3::new(0.25, -0.01, 0.05)),
        ];
        let mut frames: Vec<Frame> = (0..3)
            .map(|i| Frame {
                name: format!("{:06}.png", i * 5),
                index: i * 5,
                camera: i % 2,
                cam_from_world: poses[i as usize],
                registered: i != 2,
                keypoints: vec![Keypoint { xy: Vector2::new(1.0, 2.0), point: None }],
            })
            .collect();
        let mut points = Vec::new();
        for j in 0..12 {
            let xyz = Vector3::new(-1.0 + 0.2 * j as f64, 0.3 - 0.05 * j as f64, 4.0 + 0.1 * j as f64);
            let mut track = Vec::new();
            for (f, frame) in frames.iter_mut().enumerate().filter(|(_, fr)| fr.registered) {
                let px = cameras[frame.camera as usize].project(&frame.cam_from_world.act(&xyz)).unwrap();
                track.push(TrackElement { frame: f as u32, keypoint: frame.keypoints.len() as u32 });
                frame.keypoints.push(Keypoint { xy: px, point: Some(j) });
            }
            points.push(Point3D { xyz, colour: [j as u8 * 20, 100, 255 - j as u8], track });
        }
        Scene { cameras, frames, points }
    }

    #[test]
    fn sample_is_valid_and_reprojects_exactly() {
        let scene = sample_scene();
        scene.validate().unwrap();
        let stats = scene.reprojection_stats();
        assert_eq!(stats.observations, 24);
        assert_eq!(stats.unprojectable, 0);
        assert!(stats.rmse_px < 1e-9, "{stats:?}");
        assert_eq!(scene.num_registered(), 2);
        assert!((scene.mean_track_length() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_subset_keeps_the_points_seen_twice_in_it() {
        let scene = sample_scene();
        let both = scene.subset(|_| true);
        assert_eq!((both.frames.len(), both.points.len()), (2, 12), "the unregistered frame goes");
        both.validate().unwrap();
        assert_eq!(both.points[3].xyz, scene.points[3].xyz);
        let one = scene.subset(|f| f.index == 0);
        assert_eq!((one.frames.len(), one.points.len()), (1, 0));
        one.validate().unwrap();
        assert!(one.frames[0].keypoints.iter().all(|k| k.point.is_none()));
    }

    #[test]
    fn validate_names_broken_references() {
        let mut s = sample_scene();
        s.frames[0].keypoints[1].point = Some(3);
        assert!(s.validate().unwrap_err().0.contains("does not point back"));
        let mut s = sample_scene();
        s.points[0].track.push(TrackElement { frame: 2, keypoint: 0 });
        assert!(s.validate().unwrap_err().0.contains("unregistered frame 2"));
        let mut s = sample_scene();
        s.frames[1].camera = 7;
        assert!(s.validate().unwrap_err().0.contains("camera 7"));
        let mut s = sample_scene();
        s.points[4].xyz.x = f64::NAN;
        assert!(s.validate().unwrap_err().0.contains("point 4"));
        let mut s = sample_scene();
        s.frames[0].keypoints[0].point = Some(0);
        assert!(s.validate().unwrap_err().0.contains("keypoints name a point"));
    }

    #[test]
    fn reprojection_stats_measure_a_shift() {
        let mut s = sample_scene();
        for f in &mut s.frames {
            for k in &mut f.keypoints {
                k.xy.x += 3.0;
                k.xy.y -= 4.0;
            }
        }
        let stats = s.reprojection_stats();
        assert!((stats.rmse_px - 5.0).abs() < 1e-9 && (stats.max_px - 5.0).abs() < 1e-9);
    }
}
