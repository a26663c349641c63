//! BAL ("Bundle Adjustment in the Large") reader and the reference cost ½Σρ(‖r‖²), evaluated
//! the way Ceres's BAL example and `markerless ba` do (no cheirality test), so every solver's
//! result is scored by the same function.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use std::io::Read;
use std::path::Path;

/// One camera: `cam_from_world` angle-axis rotation (rad) and translation, focal length (px)
/// and radial coefficients k1, k2 (BAL convention: camera looks down -Z).
#[derive(Clone, Debug)]
pub struct Camera {
    /// Angle-axis of the rotation world -> camera, radians.
    pub angle_axis: Vector3<f64>,
    /// Translation world -> camera, scene units.
    pub translation: Vector3<f64>,
    /// Focal length, pixels.
    pub focal: f64,
    /// Radial distortion k1.
    pub k1: f64,
    /// Radial distortion k2.
    pub k2: f64,
}

/// One observation of point `point` in camera `camera` at pixel (x, y), centred coordinates.
#[derive(Clone, Copy, Debug)]
pub struct Observation {
    /// Camera index.
    pub camera: usize,
    /// Point index.
    pub point: usize,
    /// Measured pixel, origin at the image centre.
    pub pixel: [f64; 2],
}

/// A whole BAL problem.
#[derive(Clone, Debug)]
pub struct Bal {
    /// Cameras in file order.
    pub cameras: Vec<Camera>,
    /// World points in file order.
    pub points: Vec<Vector3<f64>>,
    /// Observations in file order.
    pub observations: Vec<Observation>,
}

/// Robust loss applied to the squared residual norm s = ‖r‖² (px²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Loss {
    /// ρ(s) = s.
    None,
    /// Huber with scale δ px: ρ(s) = s for s ≤ δ², else 2δ√s − δ².
    Huber(f64),
}

impl Loss {
    /// ρ(s) for a squared residual norm `s` (px²).
    pub fn rho(self, s: f64) -> f64 {
        match self {
            Loss::None => s,
            Loss::Huber(d) if s <= d * d => s,
            Loss::Huber(d) => 2.0 * d * s.sqrt() - d * d,
        }
    }
}

impl Bal {
    /// Reads a plain or `.bz2` BAL file; errors name the file and the failing token.
    pub fn read(path: &Path) -> Result<Bal, String> {
        let mut text = String::new();
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let read = if path.extension().is_some_and(|e| e == "bz2") {
            bzip2::read::BzDecoder::new(file).read_to_string(&mut text)
        } else {
            std::io::BufReader::new(file).read_to_string(&mut text)
        };
        read.map_err(|e| format!("{}: {e}", path.display()))?;
        let mut tokens = text.split_ascii_whitespace().enumerate();
        let mut next = |what: &str| -> Result<f64, String> {
            let (i, t) =
                tokens.next().ok_or_else(|| format!("{}: file ends before {what}", path.display()))?;
            t.parse::<f64>()
                .map_err(|_| format!("{}: token {i} ({t:?}) is not a number ({what})", path.display()))
        };
        let count = |v: f64, what: &str| -> Result<usize, String> {
            if v >= 0.0 && v.fract() == 0.0 {
                Ok(v as usize)
            } else {
                Err(format!("{}: {what} {v} is not a count", path.display()))
            }
        };
        let n_cameras = count(next("camera count")?, "camera count")?;
        let n_points = count(next("point count")?, "point count")?;
        let n_obs = count(next("observation count")?, "observation count")?;
        let mut observations = Vec::with_capacity(n_obs);
        for k in 0..n_obs {
            let camera = count(next("observation camera")?, "camera index")?;
            let point = count(next("observation point")?, "point index")?;
            if camera >= n_cameras || point >= n_points {
                return Err(format!(
                    "{}: observation {k} refers to camera {camera} / point {point}, beyond {n_cameras} cameras / {n_points} points",
                    path.display()
                ));
            }
            let pixel = [next("observation x")?, next("observation y")?];
            observations.push(Observation { camera, point, pixel });
        }
        let mut cameras = Vec::with_capacity(n_cameras);
        for _ in 0..n_cameras {
            let mut c = [0.0; 9];
            for v in &mut c {
                *v = next("camera parameter")?;
            }
            cameras.push(Camera {
                angle_axis: Vector3::new(c[0], c[1], c[2]),
                translation: Vector3::new(c[3], c[4], c[5]),
                focal: c[6],
                k1: c[7],
                k2: c[8],
            });
        }
        let mut points = Vec::with_capacity(n_points);
        for _ in 0..n_points {
            points.push(Vector3::new(next("point x")?, next("point y")?, next("point z")?));
        }
        Ok(Bal { cameras, points, observations })
    }

    /// ½Σρ(‖r‖²) over all observations, r = projection − measurement (px), BAL model
    /// p = −(R X + t)/z, pixel = f (1 + k1‖p‖² + k2‖p‖⁴) p.
    pub fn cost(&self, loss: Loss) -> f64 {
        let rotations: Vec<Rotation3<f64>> =
            self.cameras.iter().map(|c| Rotation3::new(c.angle_axis)).collect();
        self.observations
            .iter()
            .map(|o| {
                let c = &self.cameras[o.camera];
                let pc = rotations[o.camera] * self.points[o.point] + c.translation;
                let (u, v) = (-pc.x / pc.z, -pc.y / pc.z);
                let r2 = u * u + v * v;
                let scale = c.focal * (1.0 + c.k1 * r2 + c.k2 * r2 * r2);
                let (dx, dy) = (scale * u - o.pixel[0], scale * v - o.pixel[1]);
                0.5 * loss.rho(dx * dx + dy * dy)
            })
            .sum()
    }

    /// Sets camera `i`'s rotation from a unit quaternion (w, x, y, z) and translation.
    pub fn set_pose(&mut self, i: usize, translation: Vector3<f64>, q: UnitQuaternion<f64>) {
        self.cameras[i].angle_axis = q.scaled_axis();
        self.cameras[i].translation = translation;
    }
}
