//! Rotations SO(3), rigid transforms SE(3) and similarities Sim(3) with exp/log maps,
//! composition, inverse and action on points; quaternion helpers and rotation distance.
//!
//! Tangent vectors put the rotation first: SE(3) `[ω; v]`, Sim(3) `[ω; v; σ]` with `σ = ln s`.

use crate::GeomError;
use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Point3, Quaternion, Rotation3, SVector, UnitQuaternion, Vector3,
    Vector6,
};
use std::ops::Mul;

/// Sim(3) tangent vector `[ω (rad); v; σ = ln scale]`.
pub type Vector7 = SVector<f64, 7>;

/// Skew-symmetric matrix `[w]×` with `[w]× x = w × x`.
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// SO(3) exponential: the rotation by angle `|w|` (radians) about `w`.
pub fn so3_exp(w: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta2 = w.norm_squared();
    let theta = theta2.sqrt();
    let (half_sin_over_theta, cos) = if theta < 1e-4 {
        (0.5 - theta2 / 48.0, 1.0 - theta2 / 8.0)
    } else {
        let (s, c) = (0.5 * theta).sin_cos();
        (s / theta, c)
    };
    let v = w * half_sin_over_theta;
    UnitQuaternion::new_normalize(Quaternion::new(cos, v.x, v.y, v.z))
}

/// SO(3) logarithm: rotation vector `w` (radians, |w| ≤ π), accurate for tiny angles.
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let (w, v) = (q.scalar(), q.vector());
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v.into_owned()) };
    let s = v.norm();
    if s < 1e-8 {
        // θ/sin(θ/2) ≈ 2/w (1 + s²/(6w²)) for small angles.
        return v * (2.0 / w) * (1.0 + s * s / (6.0 * w * w));
    }
    v * (2.0 * s.atan2(w) / s)
}

/// Left Jacobian of SO(3), `J(w) = Σ [w]×ⁿ/(n+1)!`; also the `V` matrix of the SE(3) exponential.
pub fn so3_left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = w.norm_squared();
    let k = hat(w);
    let (a, b) = if theta2 < 1e-8 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        let theta = theta2.sqrt();
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    };
    Matrix3::identity() + k * a + k * k * b
}

/// Angle (radians, in [0, π]) of the relative rotation `a⁻¹ b`.
pub fn rotation_distance(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.vector().norm().atan2(d.scalar().abs())
}

/// A unit quaternion from Hamilton `[w, x, y, z]`, normalized; fails on zero or non-finite input.
pub fn quat_from_wxyz(q: &[f64; 4]) -> Result<UnitQuaternion<f64>, GeomError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(GeomError::NonFinite { method: "quat_from_wxyz", index: 0 });
    }
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    if quat.norm() < 1e-12 {
        return Err(GeomError::Degenerate { method: "quat_from_wxyz", reason: "zero-length quaternion" });
    }
    Ok(UnitQuaternion::new_normalize(quat))
}

/// Hamilton `[w, x, y, z]` of a unit quaternion.
pub fn quat_to_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// The rotation nearest (Frobenius) to a 3×3 matrix, by SVD with a determinant fix; fails on
/// non-finite or rank-deficient (rank < 2) input.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Result<UnitQuaternion<f64>, GeomError> {
    if !m.iter().all(|v| v.is_finite()) {
        return Err(GeomError::NonFinite { method: "nearest_rotation", index: 0 });
    }
    let svd = m.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(GeomError::Degenerate { method: "nearest_rotation", reason: "SVD failed" });
    };
    let mut s = svd.singular_values;
    // Sort-independent rank check: the two largest singular values must be non-zero.
    let mut sorted = [s[0], s[1], s[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    if sorted[1] <= 1e-12 * sorted[0].max(f64::MIN_POSITIVE) {
        return Err(GeomError::Degenerate { method: "nearest_rotation", reason: "matrix has rank < 2" });
    }
    let d = (u * vt).determinant().signum();
    // Flip the axis of the smallest singular value when needed.
    let imin = s.imin();
    s.fill(1.0);
    s[imin] = d;
    let r = u * Matrix3::from_diagonal(&s) * vt;
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)))
}

/// A rigid transform `x ↦ R x + t` (e.g. `cam_from_world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation `R`.
    pub rotation: UnitQuaternion<f64>,
    /// Translation `t`.
    pub translation: Vector3<f64>,
}

impl Se3 {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rotation: UnitQuaternion::identity(), translation: Vector3::zeros() }
    }

    /// `x ↦ R x + t`.
    pub fn new(rotation: UnitQuaternion<f64>, translation: Vector3<f64>) -> Self {
        Self { rotation, translation }
    }

    /// Exponential of `[ω; v]`.
    pub fn exp(xi: &Vector6<f64>) -> Self {
        let w = xi.fixed_rows::<3>(0).into_owned();
        let v = xi.fixed_rows::<3>(3).into_owned();
        Self { rotation: so3_exp(&w), translation: so3_left_jacobian(&w) * v }
    }

    /// Logarithm `[ω; v]` (inverse of [`Se3::exp`]).
    pub fn log(&self) -> Vector6<f64> {
        let w = so3_log(&self.rotation);
        let v = so3_left_jacobian(&w).lu().solve(&self.translation).unwrap_or(self.translation);
        let mut xi = Vector6::zeros();
        xi.fixed_rows_mut::<3>(0).copy_from(&w);
        xi.fixed_rows_mut::<3>(3).copy_from(&v);
        xi
    }

    /// The inverse transform `x ↦ Rᵀ(x − t)`.
    pub fn inverse(&self) -> Self {
        let r = self.rotation.inverse();
        Self { rotation: r, translation: -(r * self.translation) }
    }

    /// Applies the transform to a point: `R x + t`.
    pub fn act(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }

    /// For a `cam_from_world` pose, the camera centre in the world, `C = −Rᵀ t`.
    pub fn centre(&self) -> Vector3<f64> {
        -(self.rotation.inverse() * self.translation)
    }

    /// Homogeneous 4×4 matrix.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = self.rotation.to_homogeneous();
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Adjoint (6×6) acting on `[ω; v]`: `exp(Ad·ξ) = T exp(ξ) T⁻¹`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let r = self.rotation.to_rotation_matrix().into_inner();
        let mut a = Matrix6::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&(hat(&self.translation) * r));
        a
    }
}

impl Mul for Se3 {
    type Output = Se3;
    /// Composition `(self ∘ rhs)(x) = self(rhs(x))`.
    fn mul(self, rhs: Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * rhs.rotation,
            translation: self.rotation * rhs.translation + self.translation,
        }
    }
}

impl From<Isometry3<f64>> for Se3 {
    /// The same rigid transform (nalgebra's type, used by the renderer).
    fn from(iso: Isometry3<f64>) -> Se3 {
        Se3 { rotation: iso.rotation, translation: iso.translation.vector }
    }
}

impl From<Se3> for Isometry3<f64> {
    /// The same rigid transform as nalgebra's type (for the renderer).
    fn from(t: Se3) -> Isometry3<f64> {
        Isometry3::from_parts(t.translation.into(), t.rotation)
    }
}

/// `pose * point` for owned and borrowed poses and points: `R x + t`.
macro_rules! se3_times_point {
    ($($pose:ty, $point:ty);*) => {$(
        impl Mul<$point> for $pose {
            type Output = Point3<f64>;
            fn mul(self, x: $point) -> Point3<f64> {
                Point3::from(self.act(&x.coords))
            }
        }
    )*};
}
se3_times_point!(Se3, Point3<f64>; Se3, &Point3<f64>; &Se3, Point3<f64>; &Se3, &Point3<f64>);

/// A similarity `x ↦ s R x + t` (scale `s > 0`), e.g. aligning a reconstruction to metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sim3 {
    /// Rotation `R`.
    pub rotation: UnitQuaternion<f64>,
    /// Translation `t`.
    pub translation: Vector3<f64>,
    /// Scale `s`.
    pub scale: f64,
}

/// `W = ∫₀¹ e^{στ} exp(τ[ω]×) dτ`, the top-right block of the exponential of
/// `[[ [ω]× + σI, I ], [0, 0]]` (exact and stable for every ω, σ).
fn sim3_w(w: &Vector3<f64>, sigma: f64) -> Matrix3<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(hat(w) + Matrix3::identity() * sigma));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&Matrix3::identity());
    m.exp().fixed_view::<3, 3>(0, 3).into_owned()
}

impl Sim3 {
    /// The identity similarity.
    pub fn identity() -> Self {
        Self { rotation: UnitQuaternion::identity(), translation: Vector3::zeros(), scale: 1.0 }
    }

    /// `x ↦ s R x + t`.
    pub fn new(rotation: UnitQuaternion<f64>, translation: Vector3<f64>, scale: f64) -> Self {
        Self { rotation, translation, scale }
    }

    /// Exponential of `[ω; v; σ]`, scale `e^σ`.
    pub fn exp(xi: &Vector7) -> Self {
        let w = xi.fixed_rows::<3>(0).into_owned();
        let v = xi.fixed_rows::<3>(3).into_owned();
        let sigma = xi[6];
        Self { rotation: so3_exp(&w), translation: sim3_w(&w, sigma) * v, scale: sigma.exp() }
    }

    /// Logarithm `[ω; v; σ]` (inverse of [`Sim3::exp`]).
    pub fn log(&self) -> Vector7 {
        let w = so3_log(&self.rotation);
        let sigma = self.scale.ln();
        let v = sim3_w(&w, sigma).lu().solve(&self.translation).unwrap_or(self.translation);
        let mut xi = Vector7::zeros();
        xi.fixed_rows_mut::<3>(0).copy_from(&w);
        xi.fixed_rows_mut::<3>(3).copy_from(&v);
        xi[6] = sigma;
        xi
    }

    /// The inverse similarity `x ↦ Rᵀ(x − t)/s`.
    pub fn inverse(&self) -> Self {
        let r = self.rotation.inverse();
        Self { rotation: r, translation: -(r * self.translation) / self.scale, scale: 1.0 / self.scale }
    }

    /// Applies the similarity to a point: `s R x + t`.
    pub fn act(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x * self.scale + self.translation
    }

    /// Homogeneous 4×4 matrix `[[sR, t], [0, 1]]`.
    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = self.rotation.to_homogeneous();
        m.fixed_view_mut::<3, 3>(0, 0).scale_mut(self.scale);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Maps a `cam_from_world` pose of the source frame to the target frame of this similarity
    /// (`world' = S(world)`): the rotation is composed and the translation scaled.
    pub fn transform_pose(&self, cam_from_world: &Se3) -> Se3 {
        let rotation = cam_from_world.rotation * self.rotation.inverse();
        let translation = cam_from_world.translation * self.scale - rotation * self.translation;
        Se3 { rotation, translation }
    }
}

impl From<Se3> for Sim3 {
    fn from(t: Se3) -> Sim3 {
        Sim3 { rotation: t.rotation, translation: t.translation, scale: 1.0 }
    }
}

impl Mul for Sim3 {
    type Output = Sim3;
    /// Composition `(self ∘ rhs)(x) = self(rhs(x))`.
    fn mul(self, rhs: Sim3) -> Sim3 {
        Sim3 {
            rotation: self.rotation * rhs.rotation,
            translation: self.rotation * rhs.translation * self.scale + self.translation,
            scale: self.scale * rhs.scale,
        }
    }
}
