//! Camera intrinsics: pinhole with OpenCV distortion, equidistant fisheye and Kannala–Brandt,
//! with projection of camera-frame points to pixels, unprojection of pixels to unit bearings,
//! Jacobians, `camera.json` I/O and a virtual perspective view of a fisheye.

mod fisheye;
mod json;
mod radtan;
mod virtual_perspective;

pub use json::{CameraFileError, CameraFileErrorKind};
pub use virtual_perspective::{Bilinear, RemapTable, VirtualPerspective, MAX_VIRTUAL_FOV};

use nalgebra::{Matrix2, Matrix2x3, SMatrix, Vector2, Vector3};

/// Largest number of intrinsic parameters of any model (`fx, fy, cx, cy` + 5 distortion).
pub const MAX_INTRINSICS: usize = 9;

/// Jacobian of a pixel w.r.t. the intrinsics; only the first [`Camera::num_params`] columns
/// are used, in the order of [`Camera::params`].
pub type IntrinsicsJacobian = SMatrix<f64, 2, MAX_INTRINSICS>;

/// Lens model and its distortion coefficients (the focal lengths and principal point are shared
/// by all models and live in [`Camera`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraModel {
    /// Perspective projection with OpenCV radial-tangential distortion `[k1, k2, p1, p2, k3]`
    /// applied to normalized coordinates `(X/Z, Y/Z)`.
    Pinhole {
        /// `[k1, k2, p1, p2, k3]`, unitless.
        distortion: [f64; 5],
    },
    /// Equidistant fisheye: image radius `r = f·θ`, θ the angle to the optical axis.
    FisheyeEquidistant,
    /// Kannala–Brandt fisheye: `r = f·θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸)`.
    KannalaBrandt {
        /// `[k1, k2, k3, k4]`, unitless.
        distortion: [f64; 4],
    },
}

impl CameraModel {
    /// The `camera.json` name of the model.
    pub fn name(&self) -> &'static str {
        match self {
            CameraModel::Pinhole { .. } => "pinhole",
            CameraModel::FisheyeEquidistant => "fisheye_equidistant",
            CameraModel::KannalaBrandt { .. } => "kannala_brandt",
        }
    }

    /// Distortion coefficients as a slice (empty for the equidistant model).
    pub fn distortion(&self) -> &[f64] {
        match self {
            CameraModel::Pinhole { distortion } => distortion,
            CameraModel::FisheyeEquidistant => &[],
            CameraModel::KannalaBrandt { distortion } => distortion,
        }
    }
}

/// Invalid camera parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// Width or height is zero.
    #[error("camera size {width}x{height} is invalid: width and height must be at least 1 pixel")]
    Size {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// A named intrinsic is NaN/infinite or out of its range.
    #[error("camera intrinsic `{name}` = {value} is invalid: {requirement}")]
    Intrinsic {
        /// Parameter name (`fx`, `fy`, `cx`, `cy`, `distortion[i]`).
        name: String,
        /// The offending value.
        value: f64,
        /// What the value must satisfy.
        requirement: &'static str,
    },
    /// A parameter vector of the wrong length was given to [`Camera::with_params`].
    #[error("model {model} takes {expected} intrinsic parameters, got {got}")]
    ParamCount {
        /// Model name.
        model: &'static str,
        /// Required count.
        expected: usize,
        /// Supplied count.
        got: usize,
    },
}

/// A calibrated camera: image size, focal lengths and principal point (pixels) and a lens model.
///
/// Points are in the camera frame (x right, y down, z forward, metres or any unit); pixels use
/// the convention that `(0, 0)` is the centre of the top-left pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    model: CameraModel,
    /// Validity limit: squared undistorted normalized radius for pinhole, incidence angle θ
    /// (radians) for the fisheye models.
    limit: f64,
}

/// Pixel and its Jacobians w.r.t. the camera-frame point and the intrinsics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionJacobians {
    /// Projected pixel.
    pub pixel: Vector2<f64>,
    /// d pixel / d point (camera frame), pixels per unit.
    pub d_point: Matrix2x3<f64>,
    /// d pixel / d intrinsics in [`Camera::params`] order; unused columns are zero.
    pub d_intrinsics: IntrinsicsJacobian,
}

fn check(name: &str, value: f64, ok: bool, requirement: &'static str) -> Result<(), CameraError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(CameraError::Intrinsic { name: name.to_string(), value, requirement })
    }
}

impl Camera {
    /// A camera with the given size (pixels), focal lengths and principal point (pixels) and lens
    /// model; fails on a zero size, non-positive or non-finite focal length, a principal point
    /// outside the image or non-finite distortion.
    pub fn new(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        model: CameraModel,
    ) -> Result<Camera, CameraError> {
        if width == 0 || height == 0 {
            return Err(CameraError::Size { width, height });
        }
        check("fx", fx, fx > 0.0, "must be a positive finite focal length in pixels")?;
        check("fy", fy, fy > 0.0, "must be a positive finite focal length in pixels")?;
        let inside = "must be finite and inside the image, in [-0.5, size - 0.5] pixels";
        check("cx", cx, (-0.5..=width as f64 - 0.5).contains(&cx), inside)?;
        check("cy", cy, (-0.5..=height as f64 - 0.5).contains(&cy), inside)?;
        for (i, &k) in model.distortion().iter().enumerate() {
            check(&format!("distortion[{i}]"), k, true, "must be finite")?;
        }
        let limit = match &model {
            CameraModel::Pinhole { distortion } => radtan::max_radius_squared(distortion),
            CameraModel::FisheyeEquidistant => std::f64::consts::PI,
            CameraModel::KannalaBrandt { distortion } => fisheye::max_theta(distortion),
        };
        Ok(Camera { width, height, fx, fy, cx, cy, model, limit })
    }

    /// An undistorted pinhole camera.
    pub fn pinhole(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Camera, CameraError> {
        Camera::new(width, height, fx, fy, cx, cy, CameraModel::Pinhole { distortion: [0.0; 5] })
    }

    /// An equidistant fisheye camera (`r = f·θ`).
    pub fn fisheye_equidistant(
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Result<Camera, CameraError> {
        Camera::new(width, height, fx, fy, cx, cy, CameraModel::FisheyeEquidistant)
    }

    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Focal lengths `(fx, fy)` in pixels.
    pub fn focal(&self) -> (f64, f64) {
        (self.fx, self.fy)
    }

    /// Principal point `(cx, cy)` in pixels.
    pub fn principal_point(&self) -> (f64, f64) {
        (self.cx, self.cy)
    }

    /// The lens model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// True for the fisheye models.
    pub fn is_fisheye(&self) -> bool {
        !matches!(self.model, CameraModel::Pinhole { .. })
    }

    /// Largest angle (radians) between the optical axis and a ray the model can project
    /// (below π/2 for pinhole; up to π for fisheye).
    pub fn max_incidence_angle(&self) -> f64 {
        match self.model {
            CameraModel::Pinhole { .. } => self.limit.sqrt().atan(),
            _ => self.limit,
        }
    }

    /// Number of intrinsic parameters: 4 + number of distortion coefficients.
    pub fn num_params(&self) -> usize {
        4 + self.model.distortion().len()
    }

    /// Intrinsic parameters `[fx, fy, cx, cy, distortion...]`.
    pub fn params(&self) -> Vec<f64> {
        let mut p = vec![self.fx, self.fy, self.cx, self.cy];
        p.extend_from_slice(self.model.distortion());
        p
    }

    /// A copy with the intrinsics replaced by `params` (order of [`Camera::params`]).
    pub fn with_params(&self, params: &[f64]) -> Result<Camera, CameraError> {
        if params.len() != self.num_params() {
            return Err(CameraError::ParamCount {
                model: self.model.name(),
                expected: self.num_params(),
                got: params.len(),
            });
        }
        let model = match self.model {
            CameraModel::Pinhole { .. } => {
                CameraModel::Pinhole { distortion: [params[4], params[5], params[6], params[7], params[8]] }
            }
            CameraModel::FisheyeEquidistant => CameraModel::FisheyeEquidistant,
            CameraModel::KannalaBrandt { .. } => {
                CameraModel::KannalaBrandt { distortion: [params[4], params[5], params[6], params[7]] }
            }
        };
        Camera::new(self.width, self.height, params[0], params[1], params[2], params[3], model)
    }

    /// True when `pixel` lies on the image, i.e. in `[-0.5, width - 0.5] × [-0.5, height - 0.5]`.
    pub fn contains(&self, pixel: &Vector2<f64>) -> bool {
        (-0.5..=self.width as f64 - 0.5).contains(&pixel.x)
            && (-0.5..=self.height as f64 - 0.5).contains(&pixel.y)
    }

    fn to_pixel(&self, m: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.fx * m.x + self.cx, self.fy * m.y + self.cy)
    }

    /// Projects a camera-frame point to a pixel; `None` for points behind a pinhole camera, at the
    /// centre, non-finite, or outside the model's invertible range. Pixels outside the image are
    /// returned (see [`Camera::contains`]).
    pub fn project(&self, point: &Vector3<f64>) -> Option<Vector2<f64>> {
        match &self.model {
            CameraModel::Pinhole { distortion } => {
                let m = self.pinhole_normalized(point)?;
                Some(self.to_pixel(&radtan::distort(distortion, &m)))
            }
            CameraModel::FisheyeEquidistant => self.project_fisheye(&[0.0; 4], point),
            CameraModel::KannalaBrandt { distortion } => self.project_fisheye(distortion, point),
        }
    }

    fn pinhole_normalized(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let norm = p.norm();
        if !norm.is_finite() || p.z <= 1e-12 * norm {
            return None;
        }
        let m = Vector2::new(p.x / p.z, p.y / p.z);
        (m.norm_squared() <= self.limit).then_some(m)
    }

    /// Fisheye angles: `(a, θ)` with `a = √(X² + Y²)`, or `None` outside the valid cone.
    fn fisheye_angles(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        let norm = p.norm();
        if !norm.is_finite() || norm == 0.0 {
            return None;
        }
        let a = p.x.hypot(p.y);
        let theta = a.atan2(p.z);
        // Straight behind the camera the image direction is undefined.
        (theta <= self.limit && (a > 1e-15 * norm || p.z > 0.0)).then_some((a, theta))
    }

    fn project_fisheye(&self, k: &[f64; 4], p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let (a, theta) = self.fisheye_angles(p)?;
        let m = if a <= 1e-12 * p.z.abs() {
            Vector2::new(p.x / p.z, p.y / p.z)
        } else {
            let s = fisheye::theta_d(k, theta) / a;
            Vector2::new(s * p.x, s * p.y)
        };
        Some(self.to_pixel(&m))
    }

    /// Projects with Jacobians w.r.t. the point and the intrinsics; `None` where
    /// [`Camera::project`] is `None`.
    pub fn project_jacobians(&self, point: &Vector3<f64>) -> Option<ProjectionJacobians> {
        let mut d_intrinsics = IntrinsicsJacobian::zeros();
        let (m, dm_dp) = match &self.model {
            CameraModel::Pinhole { distortion } => {
                let n = self.pinhole_normalized(point)?;
                let iz = 1.0 / point.z;
                let dn_dp = Matrix2x3::new(iz, 0.0, -n.x * iz, 0.0, iz, -n.y * iz);
                let (m, dm_dn, dm_dk) = radtan::distort_with_jacobians(distortion, &n);
                for c in 0..5 {
                    d_intrinsics[(0, 4 + c)] = self.fx * dm_dk[(0, c)];
                    d_intrinsics[(1, 4 + c)] = self.fy * dm_dk[(1, c)];
                }
                (m, dm_dn * dn_dp)
            }
            CameraModel::FisheyeEquidistant => self.fisheye_jacobians(&[0.0; 4], point, None)?,
            CameraModel::KannalaBrandt { distortion } => {
                self.fisheye_jacobians(distortion, point, Some(&mut d_intrinsics))?
            }
        };
        d_intrinsics[(0, 0)] = m.x;
        d_intrinsics[(1, 1)] = m.y;
        d_intrinsics[(0, 2)] = 1.0;
        d_intrinsics[(1, 3)] = 1.0;
        let d_point = Matrix2::new(self.fx, 0.0, 0.0, self.fy) * dm_dp;
        Some(ProjectionJacobians { pixel: self.to_pixel(&m), d_point, d_intrinsics })
    }

    /// Normalized fisheye coordinates and their Jacobian w.r.t. the point; fills the distortion
    /// columns of `d_intrinsics` when given.
    fn fisheye_jacobians(
        &self,
        k: &[f64; 4],
        p: &Vector3<f64>,
        d_intrinsics: Option<&mut IntrinsicsJacobian>,
    ) -> Option<(Vector2<f64>, Matrix2x3<f64>)> {
        let (a, theta) = self.fisheye_angles(p)?;
        if a <= 1e-12 * p.z.abs() {
            // On the axis θd ≈ θ ≈ a/Z: the model is locally the pinhole x/Z.
            let iz = 1.0 / p.z;
            return Some((Vector2::new(p.x * iz, p.y * iz), Matrix2x3::new(iz, 0.0, 0.0, 0.0, iz, 0.0)));
        }
        let td = fisheye::theta_d(k, theta);
        let slope = fisheye::theta_d_slope(k, theta);
        let s = td / a;
        let rho2 = a * a + p.z * p.z;
        // s(a, Z) = θd(θ)/a with θ = atan2(a, Z).
        let ds_da = (slope * p.z / rho2 * a - td) / (a * a);
        let ds_dz = -slope / rho2;
        let ds = [ds_da * p.x / a, ds_da * p.y / a, ds_dz];
        let m = Vector2::new(s * p.x, s * p.y);
        let dm_dp = Matrix2x3::new(
            s + p.x * ds[0],
            p.x * ds[1],
            p.x * ds[2],
            p.y * ds[0],
            s + p.y * ds[1],
            p.y * ds[2],
        );
        if let Some(j) = d_intrinsics {
            let mut power = theta * theta * theta;
            for c in 0..4 {
                j[(0, 4 + c)] = self.fx * power * p.x / a;
                j[(1, 4 + c)] = self.fy * power * p.y / a;
                power *= theta * theta;
            }
        }
        Some((m, dm_dp))
    }

    /// Unprojects a pixel to the unit bearing (camera frame) of the ray through it; `None` when
    /// the pixel is non-finite or outside the model's invertible range.
    pub fn unproject(&self, pixel: &Vector2<f64>) -> Option<Vector3<f64>> {
        let m = Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        if !m.x.is_finite() || !m.y.is_finite() {
            return None;
        }
        match &self.model {
            CameraModel::Pinhole { distortion } => {
                let n = if distortion.iter().all(|&k| k == 0.0) {
                    m
                } else {
                    radtan::undistort(distortion, &m, self.limit)?
                };
                Some(Vector3::new(n.x, n.y, 1.0).normalize())
            }
            CameraModel::FisheyeEquidistant => self.unproject_fisheye(&[0.0; 4], &m),
            CameraModel::KannalaBrandt { distortion } => self.unproject_fisheye(distortion, &m),
        }
    }

    fn unproject_fisheye(&self, k: &[f64; 4], m: &Vector2<f64>) -> Option<Vector3<f64>> {
        let td = m.norm();
        if td == 0.0 {
            return Some(Vector3::z());
        }
        let theta = fisheye::solve_theta(k, td, self.limit)?;
        let (sin, cos) = theta.sin_cos();
        Some(Vector3::new(sin * m.x / td, sin * m.y / td, cos))
    }
}

#[cfg(test)]
mod tests;
