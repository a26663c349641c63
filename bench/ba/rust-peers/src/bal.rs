//! BAL ("Bundle Adjustment in the Large") reader, the BAL reprojection residual shared by the
//! autodiff peers, and the reference cost ½Σρ(‖r‖²), evaluated the way Ceres's BAL example and
//! `markerless ba` do (no cheirality test), so every solver's result is scored by the same
//! function.

use nalgebra::{RealField, Vector3};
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

impl Camera {
    /// The Ceres BAL parameter block [ω (3, rad), t (3), f (px), k1, k2].
    pub fn block(&self) -> [f64; 9] {
        let (w, t) = (&self.angle_axis, &self.translation);
        [w.x, w.y, w.z, t.x, t.y, t.z, self.focal, self.k1, self.k2]
    }

    /// Sets the camera from a BAL parameter block laid out as [`Camera::block`].
    pub fn set_block(&mut self, b: &[f64]) {
        self.angle_axis = Vector3::new(b[0], b[1], b[2]);
        self.translation = Vector3::new(b[3], b[4], b[5]);
        (self.focal, self.k1, self.k2) = (b[6], b[7], b[8]);
    }
}

/// Reprojection residual (px) of world point `x` (3) seen at `pixel` by the camera block `c`
/// ([`Camera::block`] layout): P = R(ω)X + t, p = −P/P.z, prediction f (1 + k1‖p‖² + k2‖p‖⁴) p,
/// residual = prediction − pixel. Generic over the scalar so autodiff types can run it.
/// R(ω) = I + (sin θ/θ)[ω]× + ((1 − cos θ)/θ²)[ω]×², with the coefficients' Taylor series below
/// θ² = 1e-8 rad², in the same operation order as `markerless`, so f64 results agree bit for bit.
pub fn reprojection<T: RealField>(c: &[T], x: &[T], pixel: [f64; 2]) -> [T; 2] {
    let w = [c[0].clone(), c[1].clone(), c[2].clone()];
    let theta2 = w[0].clone() * w[0].clone() + w[1].clone() * w[1].clone() + w[2].clone() * w[2].clone();
    let (a, b) = if theta2 > T::from_subset(&1e-8) {
        let theta = theta2.clone().sqrt();
        let (s, co) = theta.clone().sin_cos();
        (s / theta, (T::one() - co) / theta2)
    } else {
        let f = |v: f64| T::from_subset(&v);
        (T::one() - theta2.clone() / f(6.0), f(0.5) - theta2 / f(24.0))
    };
    let z = T::zero();
    let wx = [
        [z.clone(), -w[2].clone(), w[1].clone()],
        [w[2].clone(), z.clone(), -w[0].clone()],
        [-w[1].clone(), w[0].clone(), z.clone()],
    ];
    let wx2: [[T; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            wx[i][0].clone() * wx[0][j].clone()
                + wx[i][1].clone() * wx[1][j].clone()
                + wx[i][2].clone() * wx[2][j].clone()
        })
    });
    let r: [[T; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let id = if i == j { T::one() } else { T::zero() };
            id + a.clone() * wx[i][j].clone() + b.clone() * wx2[i][j].clone()
        })
    });
    let rotated: [T; 3] = std::array::from_fn(|i| {
        r[i][0].clone() * x[0].clone() + r[i][1].clone() * x[1].clone() + r[i][2].clone() * x[2].clone()
    });
    let pc: [T; 3] = std::array::from_fn(|i| rotated[i].clone() + c[3 + i].clone());
    let iz = T::one() / pc[2].clone();
    let (u, v) = (-pc[0].clone() * iz.clone(), -pc[1].clone() * iz);
    let r2 = u.clone() * u.clone() + v.clone() * v.clone();
    let d = T::one() + r2.clone() * (c[7].clone() + c[8].clone() * r2);
    let fd = c[6].clone() * d;
    [fd.clone() * u - T::from_subset(&pixel[0]), fd * v - T::from_subset(&pixel[1])]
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

    /// ½Σρ(‖r‖²) over all observations, r = [`reprojection`] (px), summed in chunks of 512
    /// observations as `markerless` sums its residuals.
    pub fn cost(&self, loss: Loss) -> f64 {
        let blocks: Vec<[f64; 9]> = self.cameras.iter().map(Camera::block).collect();
        let one = |o: &Observation| {
            let [dx, dy] = reprojection(&blocks[o.camera], self.points[o.point].as_slice(), o.pixel);
            0.5 * loss.rho(dx * dx + dy * dy)
        };
        self.observations.chunks(512).map(|chunk| chunk.iter().map(one).sum::<f64>()).sum()
    }
}
