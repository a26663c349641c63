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

use markerless_geom::{quat_to_wxyz, Camera, CameraModel, Se3};
use nalgebra::{Vector2, Vector3};

use crate::io::{fnv1a64, unit_quaternion, ByteReader, ModelFileError};
use crate::scene::{Frame, Keypoint, Point3D, Scene, TrackElement};

const MAGIC: &[u8; 8] = b"MLSCENE\0";
const VERSION: u32 = 1;
const NO_POINT: u32 = u32::MAX;

fn model_code(model: &CameraModel) -> u8 {
    match model {
        CameraModel::Pinhole { .. } => 0,
        CameraModel::FisheyeEquidistant => 1,
        CameraModel::KannalaBrandt { .. } => 2,
    }
}

/// A camera from the binary model code and `[fx, fy, cx, cy, distortion…]`.
fn camera_from_code(code: u8, width: u32, height: u32, p: &[f64]) -> Result<Camera, String> {
    let (model, n) = match code {
        0 => (CameraModel::Pinhole { distortion: [0.0; 5] }, 9),
        1 => (CameraModel::FisheyeEquidistant, 4),
        2 => (CameraModel::KannalaBrandt { distortion: [0.0; 4] }, 8),
        other => return Err(format!("unknown camera model code {other}")),
    };
    if p.len() != n {
        return Err(format!("camera model {code} needs {n} parameters, file has {}", p.len()));
    }
    Camera::new(width, height, p[0], p[1], p[2], p[3], model)
        .and_then(|c| c.with_params(p))
        .map_err(|e| e.to_string())
}

impl Scene {
    /// Encodes the scene as `scene.bin` bytes (format in [`crate::binary`]); fails on an
    /// inconsistent scene.
    pub fn to_bytes(&self) -> Result<Vec<u8>, crate::SceneError> {
        self.validate()?;
        let mut b = Vec::new();
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(self.cameras.len() as u32).to_le_bytes());
        for c in &self.cameras {
            b.push(model_code(c.model()));
            b.extend_from_slice(&c.width().to_le_bytes());
            b.extend_from_slice(&c.height().to_le_bytes());
            let params = c.params();
            b.push(params.len() as u8);
            params.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
        }
        b.extend_from_slice(&(self.frames.len() as u32).to_le_bytes());
        for f in &self.frames {
            b.extend_from_slice(&f.index.to_le_bytes());
            b.extend_from_slice(&f.camera.to_le_bytes());
            b.push(f.registered as u8);
            let pose = [
                quat_to_wxyz(&f.cam_from_world.rotation).as_slice(),
                f.cam_from_world.translation.as_slice(),
            ]
            .concat();
            pose.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
            b.extend_from_slice(&(f.name.len() as u32).to_le_bytes());
            b.extend_from_slice(f.name.as_bytes());
            b.extend_from_slice(&(f.keypoints.len() as u32).to_le_bytes());
            for k in &f.keypoints {
                b.extend_from_slice(&k.xy.x.to_le_bytes());
                b.extend_from_slice(&k.xy.y.to_le_bytes());
                b.extend_from_slice(&k.point.unwrap_or(NO_POINT).to_le_bytes());
            }
        }
        b.extend_from_slice(&(self.points.len() as u32).to_le_bytes());
        for p in &self.points {
            p.xyz.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
            b.extend_from_slice(&p.colour);
            b.extend_from_slice(&(p.track.len() as u32).to_le_bytes());
            for e in &p.track {
                b.extend_from_slice(&e.frame.to_le_bytes());
                b.extend_from_slice(&e.keypoint.to_le_bytes());
            }
        }
        let sum = fnv1a64(&b);
        b.extend_from_slice(&sum.to_le_bytes());
        Ok(b)
    }

    /// Decodes `scene.bin` bytes; `path` only names the source in errors.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Scene, ModelFileError> {
        let corrupt = |reason: String| ModelFileError::Corrupt { path: path.to_owned(), reason };
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(corrupt("missing the MLSCENE magic at the start (not a scene.bin file)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != VERSION {
            return Err(corrupt(format!("unsupported version {version} (this build reads {VERSION})")));
        }
        if bytes.len() < 12 + 12 + 8 {
            return Err(corrupt(format!("truncated: {} bytes is shorter than the header", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        if fnv1a64(body) != u64::from_le_bytes(tail.try_into().expect("8 bytes")) {
            return Err(corrupt("checksum mismatch (file truncated or damaged)".into()));
        }
        let scene = decode(&body[12..]).map_err(corrupt)?;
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

fn decode(body: &[u8]) -> Result<Scene, String> {
    let mut r = ByteReader::new(body);
    let n_cameras = r.u32("camera count")? as usize;
    r.ensure(n_cameras * 10, "the cameras")?;
    let mut cameras = Vec::with_capacity(n_cameras);
    for i in 0..n_cameras {
        let code = r.u8("camera model")?;
        let (width, height) = (r.u32("camera width")?, r.u32("camera height")?);
        let n = r.u8("camera parameter count")? as usize;
        let params = (0..n).map(|_| r.f64("camera parameter")).collect::<Result<Vec<_>, _>>()?;
        cameras.push(camera_from_code(code, width, height, &params).map_err(|e| format!("camera {i}: {e}"))?);
    }
    let n_frames = r.u32("frame count")? as usize;
    r.ensure(n_frames * 69, "the frames")?;
    let mut frames = Vec::with_capacity(n_frames);
    for i in 0..n_frames {
        let index = r.u32("frame index")?;
        let camera = r.u32("frame camera")?;
        let registered = match r.u8("registered flag")? {
            0 => false,
            1 => true,
            other => return Err(format!("frame {i}: registered flag {other} is not 0 or 1")),
        };
        let mut v = [0.0; 7];
        for x in &mut v {
            *x = r.f64("frame pose")?;
        }
        let rotation = unit_quaternion(&[v[0], v[1], v[2], v[3]]).map_err(|e| format!("frame {i}: {e}"))?;
        let cam_from_world = Se3::new(rotation, Vector3::new(v[4], v[5], v[6]));
        let len = r.u32("frame name length")? as usize;
        let name = std::str::from_utf8(r.take(len, "frame name")?)
            .map_err(|_| format!("frame {i}: name is not UTF-8"))?
            .to_owned();
        let n_kp = r.u32("keypoint count")? as usize;
        r.ensure(n_kp * 20, "the keypoints")?;
        let keypoints = (0..n_kp)
            .map(|_| {
                let xy = Vector2::new(r.f64("keypoint x")?, r.f64("keypoint y")?);
                let p = r.u32("keypoint point")?;
                Ok(Keypoint { xy, point: (p != NO_POINT).then_some(p) })
            })
            .collect::<Result<Vec<_>, String>>()?;
        frames.push(Frame { name, index, camera, cam_from_world, registered, keypoints });
    }
    let n_points = r.u32("point count")? as usize;
    r.ensure(n_points * 31, "the points")?;
    let mut points = Vec::with_capacity(n_points);
    for _ in 0..n_points {
        let xyz = Vector3::new(r.f64("point x")?, r.f64("point y")?, r.f64("point z")?);
        let rgb = r.take(3, "point colour")?;
        let n = r.u32("track length")? as usize;
        r.ensure(n * 8, "the track")?;
        let track = (0..n)
            .map(|_| Ok(TrackElement { frame: r.u32("track frame")?, keypoint: r.u32("track keypoint")? }))
            .collect::<Result<Vec<_>, String>>()?;
        points.push(Point3D { xyz, colour: [rgb[0], rgb[1], rgb[2]], track });
    }
    if r.remaining() != 0 {
        return Err(format!("{} unexpected bytes after the last point", r.remaining()));
    }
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
        let sum = fnv1a64(&raw);
        raw.extend_from_slice(&sum.to_le_bytes());
        assert!(msg(&raw).contains("does not point back"));
    }
}
