//! COLMAP sparse models (`cameras`, `images`, `points3D`, text `.txt` or binary `.bin`):
//! export of a [`Scene`] and import of a model made by COLMAP or by us.
//!
//! Only registered frames become COLMAP images; ids start at 1 (`camera_id = camera + 1`,
//! `image_id` in frame order, `point3D_id = point + 1`). COLMAP puts the centre of the top-left
//! pixel at `(0.5, 0.5)`, so principal points and keypoints are shifted by 0.5 px on export and
//! back on import. On import a frame's index is the number in its image name (`000042.png` → 42),
//! else its position.

mod binary;
mod text;

use std::collections::HashMap;
use std::path::Path;

use markerless_geom::{quat_to_wxyz, Camera, CameraModel, Se3};
use nalgebra::{Vector2, Vector3};

use crate::io::ModelFileError;
use crate::scene::{Frame, Keypoint, Point3D, Scene, TrackElement};

/// COLMAP camera model ids and names this crate reads (and the subset it writes).
const MODELS: [(i32, &str, usize); 7] = [
    (0, "SIMPLE_PINHOLE", 3),
    (1, "PINHOLE", 4),
    (2, "SIMPLE_RADIAL", 4),
    (3, "RADIAL", 5),
    (4, "OPENCV", 8),
    (5, "OPENCV_FISHEYE", 8),
    (6, "FULL_OPENCV", 12),
];

/// Text or binary COLMAP files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `cameras.txt`, `images.txt`, `points3D.txt`.
    Text,
    /// `cameras.bin`, `images.bin`, `points3D.bin`.
    Binary,
}

/// A COLMAP camera: id, model id, size (pixels) and parameters in COLMAP's pixel convention.
#[derive(Clone, Debug, PartialEq)]
struct ColmapCamera {
    id: u32,
    model: i32,
    width: u64,
    height: u64,
    params: Vec<f64>,
}

/// A COLMAP image: pose `cam_from_world`, camera id, name and keypoints `(x, y, point3D_id)`.
#[derive(Clone, Debug, PartialEq)]
struct ColmapImage {
    id: u32,
    q: [f64; 4],
    t: [f64; 3],
    camera: u32,
    name: String,
    points2d: Vec<(f64, f64, Option<u64>)>,
}

/// A COLMAP point: id, position, colour, mean reprojection error (px) and `(image_id, point2D_idx)`.
#[derive(Clone, Debug, PartialEq)]
struct ColmapPoint {
    id: u64,
    xyz: [f64; 3],
    rgb: [u8; 3],
    error: f64,
    track: Vec<(u32, u32)>,
}

/// The three COLMAP tables.
#[derive(Clone, Debug, PartialEq, Default)]
struct ColmapModel {
    cameras: Vec<ColmapCamera>,
    images: Vec<ColmapImage>,
    points: Vec<ColmapPoint>,
}

fn model_name(id: i32) -> Option<&'static str> {
    MODELS.iter().find(|m| m.0 == id).map(|m| m.1)
}

fn model_by_name(name: &str) -> Option<i32> {
    MODELS.iter().find(|m| m.1 == name).map(|m| m.0)
}

fn param_count(id: i32) -> Option<usize> {
    MODELS.iter().find(|m| m.0 == id).map(|m| m.2)
}

/// COLMAP model id and parameters (COLMAP pixel convention) of a camera.
fn to_colmap_camera(id: u32, c: &Camera) -> ColmapCamera {
    let (fx, fy) = c.focal();
    let (cx, cy) = c.principal_point();
    let base = [fx, fy, cx + 0.5, cy + 0.5];
    let (model, extra): (i32, Vec<f64>) = match c.model() {
        CameraModel::Pinhole { distortion: d } if d.iter().all(|&k| k == 0.0) => (1, vec![]),
        CameraModel::Pinhole { distortion: d } if d[4] == 0.0 => (4, d[..4].to_vec()),
        CameraModel::Pinhole { distortion: d } => (6, [&d[..], &[0.0; 3]].concat()),
        CameraModel::FisheyeEquidistant => (5, vec![0.0; 4]),
        CameraModel::KannalaBrandt { distortion: d } => (5, d.to_vec()),
    };
    ColmapCamera {
        id,
        model,
        width: c.width() as u64,
        height: c.height() as u64,
        params: [&base[..], &extra].concat(),
    }
}

/// A COLMAP camera this build cannot turn into a [`Camera`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ColmapCameraError {
    /// The model id is not one this build reads.
    #[error("camera {id}: unsupported COLMAP model id {model}")]
    Model {
        /// COLMAP camera id.
        id: u32,
        /// COLMAP model id.
        model: i32,
    },
    /// The parameter count does not fit the model.
    #[error("camera {id} ({name}): {found} parameters, expected {expected}")]
    Params {
        /// COLMAP camera id.
        id: u32,
        /// COLMAP model name.
        name: &'static str,
        /// Parameters given.
        found: usize,
        /// Parameters of the model.
        expected: usize,
    },
    /// FULL_OPENCV with rational coefficients, which our models lack.
    #[error("camera {id}: FULL_OPENCV with rational coefficients k4..k6 is not supported")]
    Rational {
        /// COLMAP camera id.
        id: u32,
    },
    /// The image size does not fit in u32.
    #[error("camera {id}: size {width}x{height} is too large")]
    Size {
        /// COLMAP camera id.
        id: u32,
        /// Width, pixels.
        width: u64,
        /// Height, pixels.
        height: u64,
    },
    /// The camera model rejected the values.
    #[error("camera {id}: {source}")]
    Values {
        /// COLMAP camera id.
        id: u32,
        /// What was rejected.
        source: markerless_geom::CameraError,
    },
}

/// Our camera from a COLMAP camera; fails on models we do not have (e.g. FULL_OPENCV with
/// rational coefficients).
fn from_colmap_camera(c: &ColmapCamera) -> Result<Camera, ColmapCameraError> {
    let id = c.id;
    let name = model_name(c.model).ok_or(ColmapCameraError::Model { id, model: c.model })?;
    let expected = param_count(c.model).unwrap_or(0);
    if c.params.len() != expected {
        return Err(ColmapCameraError::Params { id, name, found: c.params.len(), expected });
    }
    let p = &c.params;
    let (fx, fy, cx, cy, rest) = match c.model {
        0 | 2 | 3 => (p[0], p[0], p[1], p[2], &p[3..]),
        _ => (p[0], p[1], p[2], p[3], &p[4..]),
    };
    let model = match c.model {
        0 | 1 => CameraModel::Pinhole { distortion: [0.0; 5] },
        2 => CameraModel::Pinhole { distortion: [rest[0], 0.0, 0.0, 0.0, 0.0] },
        3 => CameraModel::Pinhole { distortion: [rest[0], rest[1], 0.0, 0.0, 0.0] },
        4 => CameraModel::Pinhole { distortion: [rest[0], rest[1], rest[2], rest[3], 0.0] },
        5 if rest.iter().all(|&k| k == 0.0) => CameraModel::FisheyeEquidistant,
        5 => CameraModel::KannalaBrandt { distortion: [rest[0], rest[1], rest[2], rest[3]] },
        _ => {
            if rest[5..].iter().any(|&k| k != 0.0) {
                return Err(ColmapCameraError::Rational { id });
            }
            CameraModel::Pinhole { distortion: [rest[0], rest[1], rest[2], rest[3], rest[4]] }
        }
    };
    let (w, h) = (u32::try_from(c.width), u32::try_from(c.height));
    let (Ok(w), Ok(h)) = (w, h) else {
        return Err(ColmapCameraError::Size { id, width: c.width, height: c.height });
    };
    Camera::new(w, h, fx, fy, cx - 0.5, cy - 0.5, model)
        .map_err(|source| ColmapCameraError::Values { id, source })
}

/// The number in a file stem (`frame_000042.png` → 42).
fn index_from_name(name: &str) -> Option<u32> {
    let stem = Path::new(name).file_stem()?.to_str()?;
    let digits: String = stem.chars().filter(|c| c.is_ascii_digit()).collect();
    digits.parse().ok()
}

impl ColmapModel {
    fn from_scene(scene: &Scene) -> ColmapModel {
        let cameras =
            scene.cameras.iter().enumerate().map(|(i, c)| to_colmap_camera(i as u32 + 1, c)).collect();
        let mut image_id = vec![0u32; scene.frames.len()];
        let mut images = Vec::new();
        for (f, frame) in scene.frames.iter().enumerate().filter(|(_, f)| f.registered) {
            image_id[f] = images.len() as u32 + 1;
            images.push(ColmapImage {
                id: image_id[f],
                q: quat_to_wxyz(&frame.cam_from_world.rotation),
                t: frame.cam_from_world.translation.into(),
                camera: frame.camera + 1,
                name: frame.name.clone(),
                points2d: frame
                    .keypoints
                    .iter()
                    .map(|k| (k.xy.x + 0.5, k.xy.y + 0.5, k.point.map(|p| p as u64 + 1)))
                    .collect(),
            });
        }
        let errors = scene.reprojection_errors();
        let mut offset = 0;
        let points = scene
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let e = &errors[offset..offset + p.track.len()];
                offset += p.track.len();
                let valid: Vec<f64> = e.iter().flatten().copied().collect();
                ColmapPoint {
                    id: i as u64 + 1,
                    xyz: p.xyz.into(),
                    rgb: p.colour,
                    error: valid.iter().sum::<f64>() / valid.len().max(1) as f64,
                    track: p.track.iter().map(|t| (image_id[t.frame as usize], t.keypoint)).collect(),
                }
            })
            .collect();
        ColmapModel { cameras, images, points }
    }

    fn to_scene(&self, dir: &Path) -> Result<Scene, ModelFileError> {
        let bad = |s: String| ModelFileError::invalid(dir, s);
        let mut camera_index = HashMap::new();
        let mut cameras = Vec::with_capacity(self.cameras.len());
        for c in &self.cameras {
            if camera_index.insert(c.id, cameras.len() as u32).is_some() {
                return Err(bad(format!("camera id {} appears twice", c.id)));
            }
            cameras.push(from_colmap_camera(c).map_err(|e| bad(e.to_string()))?);
        }
        let mut point_index = HashMap::new();
        for (i, p) in self.points.iter().enumerate() {
            if point_index.insert(p.id, i as u32).is_some() {
                return Err(bad(format!("point3D id {} appears twice", p.id)));
            }
        }
        let mut images: Vec<&ColmapImage> = self.images.iter().collect();
        images.sort_by_key(|im| im.id);
        let mut frame_of_image = HashMap::new();
        let mut frames = Vec::with_capacity(images.len());
        for (pos, im) in images.iter().enumerate() {
            if frame_of_image.insert(im.id, frames.len() as u32).is_some() {
                return Err(bad(format!("image id {} appears twice", im.id)));
            }
            let camera = *camera_index.get(&im.camera).ok_or_else(|| {
                bad(format!("image {} ({}) uses unknown camera {}", im.id, im.name, im.camera))
            })?;
            let rotation =
                crate::io::unit_quaternion(&im.q).map_err(|e| bad(format!("image {}: {e}", im.id)))?;
            let keypoints =
                im.points2d
                    .iter()
                    .map(|&(x, y, id)| {
                        let point = match id {
                            None => None,
                            Some(id) => Some(*point_index.get(&id).ok_or_else(|| {
                                bad(format!("image {} observes unknown point3D {id}", im.id))
                            })?),
                        };
                        Ok(Keypoint { xy: Vector2::new(x - 0.5, y - 0.5), point })
                    })
                    .collect::<Result<Vec<_>, ModelFileError>>()?;
            frames.push(Frame {
                name: im.name.clone(),
                index: index_from_name(&im.name).unwrap_or(pos as u32),
                camera,
                cam_from_world: Se3::new(rotation, Vector3::from(im.t)),
                registered: true,
                keypoints,
            });
        }
        let points = self
            .points
            .iter()
            .map(|p| {
                let track = p
                    .track
                    .iter()
                    .map(|&(image, kp)| {
                        let frame = *frame_of_image.get(&image).ok_or_else(|| {
                            bad(format!("point3D {} is seen in unknown image {image}", p.id))
                        })?;
                        Ok(TrackElement { frame, keypoint: kp })
                    })
                    .collect::<Result<Vec<_>, ModelFileError>>()?;
                Ok(Point3D { xyz: Vector3::from(p.xyz), colour: p.rgb, track })
            })
            .collect::<Result<Vec<_>, ModelFileError>>()?;
        let scene = Scene { cameras, frames, points };
        scene.validate().map_err(|source| ModelFileError::Invalid { path: dir.to_owned(), source })?;
        Ok(scene)
    }
}

/// Writes the registered part of `scene` as a COLMAP model into folder `dir` (created if
/// missing).
pub fn export(scene: &Scene, dir: &Path, format: Format) -> Result<(), ModelFileError> {
    scene.validate().map_err(|source| ModelFileError::Invalid { path: dir.to_owned(), source })?;
    std::fs::create_dir_all(dir).map_err(|e| ModelFileError::io(dir, e))?;
    let model = ColmapModel::from_scene(scene);
    match format {
        Format::Text => text::write(&model, dir),
        Format::Binary => binary::write(&model, dir),
    }
}

/// Reads a COLMAP model from folder `dir`: the binary files when `cameras.bin` exists, else the
/// text files.
pub fn import(dir: &Path) -> Result<Scene, ModelFileError> {
    let model = if dir.join("cameras.bin").exists() { binary::read(dir)? } else { text::read(dir)? };
    model.to_scene(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::sample_scene;

    /// The sample scene without its unregistered frame (COLMAP keeps registered images only).
    fn registered_only() -> Scene {
        let mut s = sample_scene();
        s.frames.retain(|f| f.registered);
        s
    }

    fn assert_close(a: &Scene, b: &Scene) {
        assert_eq!(a.points.len(), b.points.len());
        assert_eq!(a.frames.len(), b.frames.len());
        for (fa, fb) in a.frames.iter().zip(&b.frames) {
            assert_eq!((fa.index, fa.camera, &fa.name), (fb.index, fb.camera, &fb.name));
            assert!((fa.cam_from_world.translation - fb.cam_from_world.translation).norm() < 1e-12);
            assert!(fa.cam_from_world.rotation.angle_to(&fb.cam_from_world.rotation) < 1e-12);
            for (ka, kb) in fa.keypoints.iter().zip(&fb.keypoints) {
                assert!((ka.xy - kb.xy).norm() < 1e-12 && ka.point == kb.point);
            }
        }
        for (ca, cb) in a.cameras.iter().zip(&b.cameras) {
            assert_eq!(ca.model(), cb.model());
            for (x, y) in ca.params().iter().zip(cb.params()) {
                assert!((x - y).abs() < 1e-12);
            }
        }
        for (pa, pb) in a.points.iter().zip(&b.points) {
            assert!((pa.xyz - pb.xyz).norm() < 1e-12);
            assert_eq!((pa.colour, &pa.track), (pb.colour, &pb.track));
        }
    }

    #[test]
    fn text_and_binary_round_trip() {
        for format in [Format::Text, Format::Binary] {
            let dir = tempfile::tempdir().unwrap();
            export(&sample_scene(), dir.path(), format).unwrap();
            let back = import(dir.path()).unwrap();
            assert_close(&back, &registered_only());
            assert!(back.reprojection_stats().rmse_px < 1e-9);
        }
    }

    #[test]
    fn pixel_convention_is_shifted_by_half_a_pixel() {
        let dir = tempfile::tempdir().unwrap();
        export(&sample_scene(), dir.path(), Format::Text).unwrap();
        let cams = std::fs::read_to_string(dir.path().join("cameras.txt")).unwrap();
        assert!(cams.lines().any(|l| l == "1 PINHOLE 640 480 500 510 320 240"), "{cams}");
        assert!(cams.lines().any(|l| l.starts_with("2 OPENCV_FISHEYE 320 240 200 200 160.5 120.5 0.01")));
    }

    #[test]
    fn colmap_camera_models_map_to_ours() {
        let c = |model: i32, params: Vec<f64>| ColmapCamera { id: 1, model, width: 100, height: 80, params };
        let simple = from_colmap_camera(&c(2, vec![90.0, 50.5, 40.5, 0.1])).unwrap();
        assert_eq!(simple.focal(), (90.0, 90.0));
        assert_eq!(simple.principal_point(), (50.0, 40.0));
        assert_eq!(simple.model(), &CameraModel::Pinhole { distortion: [0.1, 0.0, 0.0, 0.0, 0.0] });
        let rational = c(6, vec![90.0, 90.0, 50.0, 40.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2, 0.0, 0.0]);
        assert_eq!(
            from_colmap_camera(&rational).unwrap_err(),
            ColmapCameraError::Rational { id: rational.id }
        );
        assert!(matches!(
            from_colmap_camera(&c(9, vec![1.0])),
            Err(ColmapCameraError::Model { model: 9, .. })
        ));
    }

    #[test]
    fn dangling_ids_are_reported() {
        let mut m = ColmapModel::from_scene(&sample_scene());
        m.images[0].points2d[1].2 = Some(999);
        let err = m.to_scene(Path::new("sparse")).unwrap_err().to_string();
        assert!(err.contains("unknown point3D 999"), "{err}");
    }
}
