//! The compact binary scene file `scene.bin`.
//!
//! # Version 1
//! All numbers little-endian.
//!
//! | field | type | meaning |
//! |---|---|---|
//! | magic | 8 bytes | `MLSCENE\0` |
//! | version | u32 | 1 |
//! | n_cameras | u32 | then per camera: model u8 (0 pinhole, 1 equidistant, 2 Kannala–Brandt), width u32, height u32, n_params u8, params f64 × n (`fx fy cx cy distortion…`) |
//! | n_frames | u32 | then per frame: index u32, camera u32, registered u8, q `[w x y z]` 4 × f64, t 3 × f64, name (u32 length + UTF-8), n_keypoints u32, per keypoint x f64, y f64, point u32 (`u32::MAX`: none) |
//! | n_points | u32 | then per point: xyz 3 × f64, rgb 3 × u8, track length u32, per element frame u32, keypoint u32 |
//! | checksum | u64 | FNV-1a 64 of every preceding byte |
//!
//! Readers reject a wrong magic or version, a checksum mismatch, truncation, trailing bytes and
//! an inconsistent scene ([`Scene::validate`]), naming what was wrong.

use std::path::Path;

use markerless_container::{ContainerError, Format, Reader};
use markerless_geom::{quat_to_wxyz, Camera, CameraModel, Se3};
use nalgebra::{Vector2, Vector3};

use crate::io::{unit_quaternion, CorruptReason, ModelFileError};
use crate::scene::{Frame, Keypoint, Point3D, Scene, TrackElement};

/// The `scene.bin` container.
const FORMAT: Format = Format {
    name: "scene.bin",
    magic: b"MLSCENE\0",
    version: 1,
    remedy: "re-run `markerless reconstruct` (or `markerless photos`)",
};
const NO_POINT: u32 = u32::MAX;

fn model_code(model: &CameraModel) -> u8 {
    match model {
        CameraModel::Pinhole { .. } => 0,
        CameraModel::FisheyeEquidistant => 1,
        CameraModel::KannalaBrandt { .. } => 2,
    }
}

/// Camera `index` from the binary model code and `[fx, fy, cx, cy, distortion…]`.
fn camera_from_code(
    index: usize,
    code: u8,
    width: u32,
    height: u32,
    p: &[f64],
) -> Result<Camera, CorruptReason> {
    let (model, n) = match code {
        0 => (CameraModel::Pinhole { distortion: [0.0; 5] }, 9),
        1 => (CameraModel::FisheyeEquidistant, 4),
        2 => (CameraModel::KannalaBrandt { distortion: [0.0; 4] }, 8),
        code => return Err(CorruptReason::CameraModel { camera: index, code }),
    };
    if p.len() != n {
        return Err(CorruptReason::CameraParams { camera: index, code, needed: n, found: p.len() });
    }
    Camera::new(width, height, p[0], p[1], p[2], p[3], model)
        .and_then(|c| c.with_params(p))
        .map_err(|source| CorruptReason::Camera { camera: index, source })
}

impl Scene {
    /// Encodes the scene as `scene.bin` bytes (format in [`crate::binary`]); fails on an
    /// inconsistent scene.
    pub fn to_bytes(&self) -> Result<Vec<u8>, crate::SceneError> {
        self.validate()?;
        let mut w = FORMAT.writer(0);
        w.u32(self.cameras.len() as u32);
        for c in &self.cameras {
            w.u8(model_code(c.model()));
            w.u32(c.width());
            w.u32(c.height());
            let params = c.params();
            w.u8(params.len() as u8);
            params.iter().for_each(|&v| w.f64(v));
        }
        w.u32(self.frames.len() as u32);
        for f in &self.frames {
            w.u32(f.index);
            w.u32(f.camera);
            w.u8(f.registered as u8);
            quat_to_wxyz(&f.cam_from_world.rotation).iter().for_each(|&v| w.f64(v));
            f.cam_from_world.translation.iter().for_each(|&v| w.f64(v));
            w.u32(f.name.len() as u32);
            w.bytes(f.name.as_bytes());
            w.u32(f.keypoints.len() as u32);
            for k in &f.keypoints {
                w.f64(k.xy.x);
                w.f64(k.xy.y);
                w.u32(k.point.unwrap_or(NO_POINT));
            }
        }
        w.u32(self.points.len() as u32);
        for p in &self.points {
            p.xyz.iter().for_each(|&v| w.f64(v));
            w.bytes(&p.colour);
            w.u32(p.track.len() as u32);
            for e in &p.track {
                w.u32(e.frame);
                w.u32(e.keypoint);
            }
        }
        Ok(w.finish())
    }

    /// Decodes `scene.bin` bytes; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Scene, ModelFileError> {
        let corrupt = |reason: CorruptReason| ModelFileError::Corrupt { path: path.to_owned(), reason };
        let mut r = FORMAT.open(bytes).map_err(|e| corrupt(e.into()))?;
        let scene = decode(&mut r).map_err(corrupt)?;
        scene.validate().map_err(|source| ModelFileError::Invalid { path: path.to_owned(), source })?;
        Ok(scene)
    }

    /// Writes `scene.bin` to `path`.
    pub fn save(&self, path: &Path) -> Result<(), ModelFileError> {
        let bytes =
            self.to_bytes().map_err(|source| ModelFileError::Invalid { path: path.to_owned(), source })?;
        crate::io::write(path, &bytes)
    }

    /// Reads `scene.bin` from `path`.
    pub fn load(path: &Path) -> Result<Scene, ModelFileError> {
        Scene::from_bytes(&crate::io::read(path)?, path)
    }
}

fn decode(r: &mut Reader) -> Result<Scene, CorruptReason> {
    let n_cameras = r.count_u32(10, "camera count")?;
    let mut cameras = Vec::with_capacity(n_cameras);
    for i in 0..n_cameras {
        let code = r.u8("camera model")?;
        let (width, height) = (r.u32("camera width")?, r.u32("camera height")?);
        let n = r.u8("camera parameter count")? as usize;
        let params = (0..n).map(|_| r.f64("camera parameter")).collect::<Result<Vec<_>, _>>()?;
        cameras.push(camera_from_code(i, code, width, height, &params)?);
    }
    let n_frames = r.count_u32(69, "frame count")?;
    let mut frames = Vec::with_capacity(n_frames);
    for i in 0..n_frames {
        let index = r.u32("frame index")?;
        let camera = r.u32("frame camera")?;
        let registered = match r.u8("registered flag")? {
            0 => false,
            1 => true,
            value => return Err(CorruptReason::RegisteredFlag { frame: i, value }),
        };
        let mut v = [0.0; 7];
        for x in &mut v {
            *x = r.f64("frame pose")?;
        }
        let rotation = unit_quaternion(&[v[0], v[1], v[2], v[3]])
            .map_err(|source| CorruptReason::Rotation { frame: i, source })?;
        let cam_from_world = Se3::new(rotation, Vector3::new(v[4], v[5], v[6]));
        let len = r.u32("frame name length")? as usize;
        let name = r.str(len, "frame name").map_err(|e| match e {
            ContainerError::NotUtf8 { .. } => CorruptReason::FrameName { frame: i },
            e => e.into(),
        })?;
        let name = name.to_owned();
        let n_kp = r.count_u32(20, "keypoint count")?;
        let keypoints = (0..n_kp)
            .map(|_| {
                let xy = Vector2::new(r.f64("keypoint x")?, r.f64("keypoint y")?);
                let p = r.u32("keypoint point")?;
                Ok(Keypoint { xy, point: (p != NO_POINT).then_some(p) })
            })
            .collect::<Result<Vec<_>, CorruptReason>>()?;
        frames.push(Frame { name, index, camera, cam_from_world, registered, keypoints });
    }
    let n_points = r.count_u32(31, "point count")?;
    let mut points = Vec::with_capacity(n_points);
    for _ in 0..n_points {
        let xyz = Vector3::new(r.f64("point x")?, r.f64("point y")?, r.f64("point z")?);
        let rgb = r.take(3, "point colour")?;
        let n = r.count_u32(8, "track length")?;
        let track = (0..n)
            .map(|_| Ok(TrackElement { frame: r.u32("track frame")?, keypoint: r.u32("track keypoint")? }))
            .collect::<Result<Vec<_>, CorruptReason>>()?;
        points.push(Point3D { xyz, colour: [rgb[0], rgb[1], rgb[2]], track });
    }
    r.finish("the last point")?;
    Ok(Scene { cameras, frames, points })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::sample_scene;

    #[test]
    fn round_trip_is_exact() {
        let scene = sample_scene();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.bin");
        scene.save(&path).unwrap();
        assert_eq!(Scene::load(&path).unwrap(), scene);
    }

    #[test]
    fn corrupt_files_are_rejected_with_reasons() {
        let bytes = sample_scene().to_bytes().unwrap();
        let p = Path::new("scene.bin");
        let msg = |b: &[u8]| Scene::from_bytes(b, p).unwrap_err().to_string();
        assert!(msg(b"hello world, not a scene").contains("magic"));
        let mut flipped = bytes.clone();
        flipped[40] ^= 1;
        assert!(msg(&flipped).contains("checksum"));
        assert!(msg(&bytes[..bytes.len() - 3]).contains("checksum"));
        let mut v2 = bytes.clone();
        v2[8] = 2;
        assert!(msg(&v2).contains("version 2"));
        // A well-formed file whose content breaks a back-reference.
        // Patch the first point's first keypoint id to 0 and re-checksum.
        let mut raw = bytes[..bytes.len() - 8].to_vec();
        let points_bytes: usize = sample_scene().points.iter().map(|p| 31 + 8 * p.track.len()).sum();
        let at = raw.len() - points_bytes + 31 + 4;
        raw[at..at + 4].copy_from_slice(&0u32.to_le_bytes());
        let sum = markerless_container::fnv1a64(&raw);
        raw.extend_from_slice(&sum.to_le_bytes());
        assert!(msg(&raw).contains("does not point back"));
    }
}
