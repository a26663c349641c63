//! The learned studio map and its folder: `map.json` (time offset, rig, lamps; the contract
//! fields), `map.bin` (landmarks with descriptors and every frame's pose, in the project's
//! binary container), `tv/` and `fisheye/` (each reconstruction's keyframes as a COLMAP text
//! model and `scene.bin`), `keyframes/NNNNNN.png` (the TV keyframes' pictures), and
//! `tv_poses.csv` / `fisheye_poses.csv` for people and other tools.

mod bin;
mod json;
mod landmarks;

use std::path::{Path, PathBuf};

use markerless_geom::{Camera, Sim3};
use markerless_image::{load_rgb, save_rgb, RgbImage};
use markerless_sfm::{colmap, Scene};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

pub use bin::{decode as decode_map_bin, Body as MapBody};
pub use json::{decode as decode_map_json, Header as MapHeader};
pub use landmarks::{describe_landmarks, Landmark};

use crate::error::StudioError;
use crate::lamps::Lamp;
use crate::place::{PlacedObject, PlacedPlane};
use crate::rig::Rig;
use crate::time_align::TimeAlignment;
use crate::trajectory::{PosedFrame, Trajectory};

/// What `learn` knows about a studio.
#[derive(Clone, Debug, PartialEq)]
pub struct StudioMap {
    /// Metres per map unit once a known length made the map metric (`None` before).
    pub metres_per_unit: Option<f64>,
    /// `t_tv = t_fisheye + offset` and its fit.
    pub time: TimeAlignment,
    /// The rig between the two cameras.
    pub rig: Rig,
    /// The lamps, map frame.
    pub lamps: Vec<Lamp>,
    /// The TV keyframes and their points (the map frame).
    pub tv: Scene,
    /// The fisheye keyframes and their points (the fisheye reconstruction's own frame).
    pub fisheye: Scene,
    /// Every posed TV frame (TV clock, map frame).
    pub tv_trajectory: Trajectory,
    /// Every posed fisheye frame (fisheye clock, fisheye reconstruction frame).
    pub fisheye_trajectory: Trajectory,
    /// TV points with ORB descriptors for relocalisation.
    pub landmarks: Vec<Landmark>,
    /// Colour picture of each TV keyframe (every frame of [`StudioMap::tv`], in its order);
    /// empty when read by [`MapFolder::load_geometry`].
    pub keyframe_images: Vec<(u32, RgbImage)>,
    /// The plane the object stands on, once `place` found it.
    pub plane: Option<PlacedPlane>,
    /// The virtual object, once placed.
    pub object: Option<PlacedObject>,
}

impl StudioMap {
    /// The TV camera (the intrinsics of the TV model).
    pub fn tv_camera(&self) -> Result<&Camera, StudioError> {
        self.tv.cameras.first().ok_or_else(|| {
            StudioError::Options("the map's TV model has no camera; learn the map again".into())
        })
    }

    /// The map with every length multiplied by `s` (the TV map frame scaled about its origin;
    /// the fisheye reconstruction keeps its own units, its scale to the map grows by `s`).
    pub fn scaled(&self, s: f64) -> StudioMap {
        let mut m = self.clone();
        let scaling = Sim3 { rotation: UnitQuaternion::identity(), translation: Vector3::zeros(), scale: s };
        m.metres_per_unit = self.metres_per_unit.map(|v| v / s);
        m.rig.tv_from_fisheye.translation *= s;
        m.rig.fisheye_scale *= s;
        m.rig.map_from_fisheye_world = Sim3 {
            scale: s * self.rig.map_from_fisheye_world.scale,
            translation: s * self.rig.map_from_fisheye_world.translation,
            ..self.rig.map_from_fisheye_world
        };
        m.rig.lever_arm_std = self.rig.lever_arm_std.map(|v| v * s);
        m.rig.centre_rms *= s;
        for lamp in &mut m.lamps {
            lamp.position = lamp.position.map(|v| v * s);
            lamp.std *= s;
        }
        m.tv = self.tv.transformed(&scaling);
        m.tv_trajectory = self.tv_trajectory.transformed(&scaling);
        for l in &mut m.landmarks {
            l.xyz = l.xyz.map(|v| v * s);
        }
        if let Some(p) = &mut m.plane {
            p.plane.d *= s;
            p.polygon.iter_mut().for_each(|v| *v *= s);
            p.rms *= s;
        }
        if let Some(o) = &mut m.object {
            o.world_from_object.translation *= s;
            o.scale *= s;
        }
        m
    }
}

/// The files of a map folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapFolder {
    dir: PathBuf,
}

impl MapFolder {
    /// The map folder at `dir`.
    pub fn at(dir: &Path) -> Self {
        Self { dir: dir.to_owned() }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `map.json`.
    pub fn json_file(&self) -> PathBuf {
        self.dir.join("map.json")
    }

    /// `map.bin`.
    pub fn bin_file(&self) -> PathBuf {
        self.dir.join("map.bin")
    }

    /// `keyframes/NNNNNN.png`: the picture of TV keyframe `frame`.
    pub fn keyframe_image_file(&self, frame: u32) -> PathBuf {
        self.dir.join("keyframes").join(format!("{frame:06}.png"))
    }

    /// `tv/` or `fisheye/`.
    pub fn model_dir(&self, stream: &str) -> PathBuf {
        self.dir.join(stream)
    }

    /// Writes every file of `map` (folders created as needed).
    pub fn save(&self, map: &StudioMap) -> Result<(), StudioError> {
        let pictures = self.dir.join("keyframes");
        std::fs::create_dir_all(&pictures).map_err(|e| io(&pictures, e))?;
        for (frame, image) in &map.keyframe_images {
            let path = self.keyframe_image_file(*frame);
            save_rgb(image, &path).map_err(|e| StudioError::MapFile {
                reason: format!("{e}; check that the folder is writable"),
                path,
            })?;
        }
        self.save_geometry(map)
    }

    /// Writes every file of `map` but the keyframe pictures (what a rescaling changes).
    pub fn save_geometry(&self, map: &StudioMap) -> Result<(), StudioError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| io(&self.dir, e))?;
        for (name, scene, trajectory) in
            [("tv", &map.tv, &map.tv_trajectory), ("fisheye", &map.fisheye, &map.fisheye_trajectory)]
        {
            let dir = self.model_dir(name);
            colmap::export(scene, &dir, colmap::Format::Text)?;
            scene.save(&dir.join("scene.bin"))?;
            let csv = self.dir.join(format!("{name}_poses.csv"));
            std::fs::write(&csv, poses_csv(trajectory.frames())).map_err(|e| io(&csv, e))?;
        }
        let bin = self.bin_file();
        std::fs::write(&bin, bin::encode(map)).map_err(|e| io(&bin, e))?;
        self.save_json(map)
    }

    /// Writes `map.json` only (what `place` changes when the scale stays), atomically: a
    /// reader sees the old file or the new one, never a part.
    pub fn save_json(&self, map: &StudioMap) -> Result<(), StudioError> {
        let json = self.json_file();
        let part = markerless_sfm::workspace::temporary(&json);
        std::fs::write(&part, json::encode(map)).and_then(|()| std::fs::rename(&part, &json)).map_err(|e| {
            StudioError::MapFile { path: json, reason: format!("{e}; check that the folder is writable") }
        })
    }

    /// Reads a map written by [`MapFolder::save`].
    pub fn load(&self) -> Result<StudioMap, StudioError> {
        self.read(true)
    }

    /// [`MapFolder::load`] but for the keyframe pictures (`keyframe_images` is empty): what
    /// tracking and compositing need, without decoding a picture per keyframe.
    pub fn load_geometry(&self) -> Result<StudioMap, StudioError> {
        self.read(false)
    }

    fn read(&self, pictures: bool) -> Result<StudioMap, StudioError> {
        let read = |path: PathBuf| {
            std::fs::read(&path).map_err(|e| StudioError::MapFile {
                reason: format!("{e}; pass a folder written by `markerless learn`"),
                path,
            })
        };
        let scene = |name: &str| Scene::load(&self.model_dir(name).join("scene.bin"));
        let json_path = self.json_file();
        let text = read(json_path.clone())?;
        let header =
            json::decode(&text).map_err(|reason| StudioError::MapFile { path: json_path, reason })?;
        let bin_path = self.bin_file();
        let bytes = read(bin_path.clone())?;
        let body = bin::decode(&bytes, &bin_path)?;
        let tv = scene("tv")?;
        let keyframe_images = if !pictures {
            Vec::new()
        } else {
            tv.frames
                .par_iter()
                .map(|f| {
                    let path = self.keyframe_image_file(f.index);
                    let image = load_rgb(&path).map_err(|e| StudioError::MapFile {
                        reason: format!(
                        "{e}; every TV keyframe of tv/ needs its picture, as `markerless learn` writes it"
                    ),
                        path,
                    })?;
                    Ok((f.index, image))
                })
                .collect::<Result<_, StudioError>>()?
        };
        Ok(StudioMap {
            metres_per_unit: header.metres_per_unit,
            time: header.time,
            rig: header.rig,
            lamps: header.lamps,
            tv,
            fisheye: scene("fisheye")?,
            tv_trajectory: body.tv_trajectory,
            fisheye_trajectory: body.fisheye_trajectory,
            landmarks: body.landmarks,
            keyframe_images,
            plane: header.plane,
            object: header.object,
        })
    }
}

fn io(path: &Path, e: std::io::Error) -> StudioError {
    StudioError::MapFile { path: path.to_owned(), reason: format!("{e}; check that the folder is writable") }
}

/// `frame,t,qw,qx,qy,qz,cx,cy,cz`: world_from_camera quaternion and camera centre per frame.
pub fn poses_csv(frames: &[PosedFrame]) -> String {
    let mut out = String::from("frame,t,qw,qx,qy,qz,cx,cy,cz\n");
    for f in frames {
        let q = f.cam_from_world.rotation.inverse();
        let c = f.cam_from_world.centre();
        out += &format!("{},{},{},{},{},{},{},{},{}\n", f.frame, f.t, q.w, q.i, q.j, q.k, c.x, c.y, c.z);
    }
    out
}
