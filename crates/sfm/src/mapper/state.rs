//! The mapper's working state: keyframe views with their observations (bearings), landmarks
//! with their observations, and the per-track lookup that links them; triangulation, outlier
//! filtering and conversion to a [`Scene`].

use markerless_geom::triangulate::{triangulate_multiview, triangulation_angle};
use markerless_geom::{Camera, Se3};
use markerless_track::Tracks;
use nalgebra::{Vector2, Vector3};

use super::{MapError, MapperOptions};
use crate::scene::{Frame, Keypoint, Point3D, Scene, TrackElement};

/// `(view, observation)` indices of one observation.
type ObsRef = (u32, u32);

/// One observation of a track in a keyframe view.
#[derive(Clone, Copy, Debug)]
pub(super) struct Obs {
    /// Index into [`Tracks::tracks`].
    pub track: u32,
    /// Pixel position.
    pub px: Vector2<f64>,
    /// Unit bearing (camera frame).
    pub bearing: Vector3<f64>,
    /// Landmark it is an inlier observation of.
    pub landmark: Option<u32>,
}

/// A keyframe (or photo).
#[derive(Clone, Debug)]
pub(super) struct View {
    /// Frame index in the video (photo index in a photo set).
    pub frame: u32,
    /// Image name in the scene.
    pub name: String,
    /// Observations, in track order.
    pub obs: Vec<Obs>,
    /// `cam_from_world` once registered.
    pub pose: Option<Se3>,
}

/// A triangulated track.
#[derive(Clone, Debug)]
pub(super) struct Landmark {
    /// World position.
    pub xyz: Vector3<f64>,
    /// `(view, observation)` pairs.
    pub obs: Vec<(u32, u32)>,
    /// False once filtered out.
    pub alive: bool,
}

/// Views, landmarks and the track → observations lookup.
#[derive(Clone)]
pub(super) struct Map {
    pub camera: Camera,
    pub views: Vec<View>,
    pub landmarks: Vec<Landmark>,
    /// Per track, its `(view, observation)` pairs in view order.
    pub track_obs: Vec<Vec<(u32, u32)>>,
    /// Per track, its landmark.
    pub track_landmark: Vec<Option<u32>>,
    /// Per track, the colour its point gets.
    pub track_colour: Vec<[u8; 3]>,
}

/// Grey, the colour of points whose images were not kept (video tracks).
const GREY: [u8; 3] = [128, 128, 128];

impl Map {
    /// Keyframe views of `tracks` with bearings unprojected by `camera`.
    pub fn new(tracks: &Tracks, camera: &Camera) -> Result<Map, MapError> {
        tracks.validate().map_err(|e| MapError::InvalidTracks(e.to_string()))?;
        if (tracks.width, tracks.height) != (camera.width(), camera.height()) {
            return Err(MapError::InvalidTracks(format!(
                "tracks are {}x{} but the camera is {}x{}; use the camera.json of this video",
                tracks.width,
                tracks.height,
                camera.width(),
                camera.height()
            )));
        }
        let n_frames = tracks.timestamps.len();
        let mut view_of_frame = vec![None; n_frames];
        for (v, &k) in tracks.keyframes.iter().enumerate() {
            view_of_frame[k as usize] = Some(v as u32);
        }
        let views = tracks.keyframes.iter().map(|&k| (k, format!("{k:06}.png"))).collect();
        let observations: Vec<Vec<(u32, Vector2<f64>)>> = tracks
            .tracks
            .iter()
            .map(|track| {
                track
                    .observations
                    .iter()
                    .filter_map(|o| {
                        let v = view_of_frame.get(o.frame as usize).copied().flatten()?;
                        Some((v, Vector2::new(o.x as f64, o.y as f64)))
                    })
                    .collect()
            })
            .collect();
        let colours = vec![GREY; observations.len()];
        Ok(Map::from_observations(camera, views, &observations, colours))
    }

    /// Views `(frame, name)` and tracks of `(view, pixel)` observations in increasing view
    /// order, with one colour per track; observations `camera` cannot unproject are dropped.
    pub fn from_observations(
        camera: &Camera,
        views: Vec<(u32, String)>,
        tracks: &[Vec<(u32, Vector2<f64>)>],
        track_colour: Vec<[u8; 3]>,
    ) -> Map {
        let mut views: Vec<View> = views
            .into_iter()
            .map(|(frame, name)| View { frame, name, obs: Vec::new(), pose: None })
            .collect();
        let mut track_obs = vec![Vec::new(); tracks.len()];
        for (t, track) in tracks.iter().enumerate() {
            for &(v, px) in track {
                let Some(bearing) = camera.unproject(&px) else { continue };
                let view = &mut views[v as usize];
                track_obs[t].push((v, view.obs.len() as u32));
                view.obs.push(Obs { track: t as u32, px, bearing, landmark: None });
            }
        }
        let track_landmark = vec![None; tracks.len()];
        Map { camera: camera.clone(), views, landmarks: Vec::new(), track_obs, track_landmark, track_colour }
    }

    /// Adds frame `frame` of `tracks` (not a keyframe) as an unregistered view with its
    /// observations; returns the view index. Views added this way come after every keyframe
    /// view, so each track's `(view, observation)` list stays in view order.
    pub fn add_frame_view(&mut self, tracks: &Tracks, frame: u32) -> usize {
        let v = self.views.len();
        let mut obs = Vec::new();
        for (t, track) in tracks.tracks.iter().enumerate() {
            let Ok(i) = track.observations.binary_search_by_key(&frame, |o| o.frame) else { continue };
            let o = &track.observations[i];
            let px = Vector2::new(o.x as f64, o.y as f64);
            let Some(bearing) = self.camera.unproject(&px) else { continue };
            self.track_obs[t].push((v as u32, obs.len() as u32));
            obs.push(Obs { track: t as u32, px, bearing, landmark: None });
        }
        self.views.push(View { frame, name: format!("{frame:06}.png"), obs, pose: None });
        v
    }

    /// Replaces the camera (refined intrinsics) and unprojects every observation again; an
    /// observation the new camera cannot unproject keeps its bearing.
    pub fn set_camera(&mut self, camera: Camera) {
        for o in self.views.iter_mut().flat_map(|v| v.obs.iter_mut()) {
            if let Some(b) = camera.unproject(&o.px) {
                o.bearing = b;
            }
        }
        self.camera = camera;
    }

    /// The live landmark of `track`, if any.
    pub fn live_landmark(&self, track: u32) -> Option<u32> {
        self.track_landmark[track as usize].filter(|&l| self.landmarks[l as usize].alive)
    }

    /// Observation index of `track` in view `v`, if seen there.
    pub fn obs_in(&self, track: u32, v: u32) -> Option<u32> {
        let list = &self.track_obs[track as usize];
        list.binary_search_by_key(&v, |&(view, _)| view).ok().map(|i| list[i].1)
    }

    /// Reprojection error in pixels of world point `x` at observation `(v, o)`; `None` when the
    /// view is unregistered or the point does not project.
    pub fn error_px(&self, v: u32, o: u32, x: &Vector3<f64>) -> Option<f64> {
        let view = &self.views[v as usize];
        let pose = view.pose?;
        self.camera.project(&pose.act(x)).map(|p| (p - view.obs[o as usize].px).norm())
    }

    /// Registered views.
    pub fn registered(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.views.len()).filter(|&v| self.views[v].pose.is_some())
    }

    /// Creates a landmark from observations `obs`, linking them.
    pub fn add_landmark(&mut self, xyz: Vector3<f64>, obs: Vec<(u32, u32)>) {
        let id = self.landmarks.len() as u32;
        let track = self.views[obs[0].0 as usize].obs[obs[0].1 as usize].track;
        for &(v, o) in &obs {
            self.views[v as usize].obs[o as usize].landmark = Some(id);
        }
        self.track_landmark[track as usize] = Some(id);
        self.landmarks.push(Landmark { xyz, obs, alive: true });
    }

    /// Triangulates `track` from all its registered observations, accepting it only when the
    /// rays span `min_angle` and every observation reprojects within `max_error_px` in front
    /// of its camera.
    pub fn triangulate_track(&mut self, track: u32, opts: &MapperOptions) -> bool {
        let obs: Vec<(u32, u32)> = self.track_obs[track as usize]
            .iter()
            .copied()
            .filter(|&(v, _)| self.views[v as usize].pose.is_some())
            .collect();
        if obs.len() < 2 {
            return false;
        }
        let poses: Vec<Se3> =
            obs.iter().map(|&(v, _)| self.views[v as usize].pose.expect("registered")).collect();
        let bearings: Vec<Vector3<f64>> =
            obs.iter().map(|&(v, o)| self.views[v as usize].obs[o as usize].bearing).collect();
        let Ok(x) = triangulate_multiview(&poses, &bearings) else { return false };
        let angle = poses.iter().skip(1).map(|p| triangulation_angle(&poses[0], p, &x)).fold(0.0, f64::max);
        if angle < opts.min_triangulation_angle_deg.to_radians() {
            return false;
        }
        if obs.iter().any(|&(v, o)| self.error_px(v, o, &x).is_none_or(|e| e > opts.max_error_px)) {
            return false;
        }
        self.add_landmark(x, obs);
        true
    }

    /// Links the observations of view `v` whose track already has a live landmark that they
    /// see within `max_error_px`; returns how many were linked.
    pub fn extend_landmarks(&mut self, v: u32, max_error_px: f64) -> usize {
        let mut linked = 0;
        for o in 0..self.views[v as usize].obs.len() as u32 {
            let track = self.views[v as usize].obs[o as usize].track;
            let Some(l) = self.track_landmark[track as usize] else { continue };
            let lm = &self.landmarks[l as usize];
            // A merged landmark spans several tracks: one observation per view at most.
            if !lm.alive
                || self.views[v as usize].obs[o as usize].landmark.is_some()
                || lm.obs.iter().any(|&(view, _)| view == v)
            {
                continue;
            }
            if self.error_px(v, o, &lm.xyz).is_some_and(|e| e <= max_error_px) {
                self.views[v as usize].obs[o as usize].landmark = Some(l);
                self.landmarks[l as usize].obs.push((v, o));
                linked += 1;
            }
        }
        linked
    }

    /// Links observation `o` of view `v` (which has no landmark) to `landmark`, and its track too.
    pub fn link_observation(&mut self, landmark: u32, v: u32, o: u32) {
        let ob = &mut self.views[v as usize].obs[o as usize];
        ob.landmark = Some(landmark);
        self.track_landmark[ob.track as usize] = Some(landmark);
        self.landmarks[landmark as usize].obs.push((v, o));
    }

    /// Adds an observation of `landmark` at `px` (unit `bearing`) to view `v`, on the track of
    /// the landmark's first observation (which must not be seen in `v`).
    pub fn add_observation(&mut self, landmark: u32, v: u32, px: Vector2<f64>, bearing: Vector3<f64>) {
        let (v0, o0) = self.landmarks[landmark as usize].obs[0];
        let track = self.views[v0 as usize].obs[o0 as usize].track;
        let o = self.views[v as usize].obs.len() as u32;
        self.views[v as usize].obs.push(Obs { track, px, bearing, landmark: Some(landmark) });
        let list = &mut self.track_obs[track as usize];
        let at = list.partition_point(|&(view, _)| view < v);
        list.insert(at, (v, o));
        self.landmarks[landmark as usize].obs.push((v, o));
    }

    /// Moves every observation of landmark `other` to `keep` (they are the same point), unless
    /// both are seen in one view; returns whether they were merged.
    pub fn merge_landmarks(&mut self, keep: u32, other: u32) -> bool {
        let views_of = |l: u32| self.landmarks[l as usize].obs.iter().map(|&(v, _)| v);
        if keep == other || views_of(other).any(|v| views_of(keep).any(|w| w == v)) {
            return false;
        }
        let moved = std::mem::take(&mut self.landmarks[other as usize].obs);
        self.landmarks[other as usize].alive = false;
        for &(v, o) in &moved {
            let ob = &mut self.views[v as usize].obs[o as usize];
            ob.landmark = Some(keep);
            self.track_landmark[ob.track as usize] = Some(keep);
        }
        self.landmarks[keep as usize].obs.extend(moved);
        true
    }

    /// Unlinks observations reprojecting worse than `max_error_px` (or not at all) and kills
    /// landmarks left with fewer than two observations or a triangulation angle below the
    /// minimum; returns the number of observations removed.
    pub fn filter_outliers(&mut self, max_error_px: f64, min_angle_rad: f64) -> usize {
        let mut removed = 0;
        for l in 0..self.landmarks.len() {
            if !self.landmarks[l].alive {
                continue;
            }
            let x = self.landmarks[l].xyz;
            let (keep, drop): (Vec<ObsRef>, Vec<ObsRef>) = self.landmarks[l]
                .obs
                .iter()
                .partition(|&&(v, o)| self.error_px(v, o, &x).is_some_and(|e| e <= max_error_px));
            let poses: Vec<Se3> = keep.iter().filter_map(|&(v, _)| self.views[v as usize].pose).collect();
            let angle =
                poses.iter().skip(1).map(|p| triangulation_angle(&poses[0], p, &x)).fold(0.0, f64::max);
            let dead = keep.len() < 2 || angle < min_angle_rad;
            let unlink = if dead { self.landmarks[l].obs.clone() } else { drop };
            removed += unlink.len();
            for (v, o) in unlink {
                self.views[v as usize].obs[o as usize].landmark = None;
            }
            if dead {
                self.landmarks[l].alive = false;
                self.landmarks[l].obs.clear();
            } else {
                self.landmarks[l].obs = keep;
            }
        }
        removed
    }

    /// The scene: every view as a frame with its name and frame index, in frame order, live
    /// landmarks as points coloured by their track, keypoints from the observations.
    pub fn to_scene(&self) -> Scene {
        let mut order: Vec<usize> = (0..self.views.len()).collect();
        order.sort_by_key(|&v| self.views[v].frame);
        let mut position = vec![0u32; self.views.len()];
        for (i, &v) in order.iter().enumerate() {
            position[v] = i as u32;
        }
        let mut new_id = vec![None; self.landmarks.len()];
        let mut points = Vec::new();
        for (l, lm) in self.landmarks.iter().enumerate().filter(|(_, l)| l.alive && l.obs.len() >= 2) {
            new_id[l] = Some(points.len() as u32);
            let (v, o) = lm.obs[0];
            points.push(Point3D {
                xyz: lm.xyz,
                colour: self.track_colour[self.views[v as usize].obs[o as usize].track as usize],
                track: lm
                    .obs
                    .iter()
                    .map(|&(v, o)| TrackElement { frame: position[v as usize], keypoint: o })
                    .collect(),
            });
        }
        let frames = order
            .iter()
            .map(|&v| &self.views[v])
            .map(|view| Frame {
                name: view.name.clone(),
                index: view.frame,
                camera: 0,
                cam_from_world: view.pose.unwrap_or_else(Se3::identity),
                registered: view.pose.is_some(),
                keypoints: view
                    .obs
                    .iter()
                    .map(|o| Keypoint { xy: o.px, point: o.landmark.and_then(|l| new_id[l as usize]) })
                    .collect(),
            })
            .collect();
        Scene { cameras: vec![self.camera.clone()], frames, points }
    }
}
