//! The rotation between the IMU's axes and the camera's: the `--imu-to-camera` option.

use std::str::FromStr;

use markerless_geom::align::hand_eye_rotation;
use markerless_geom::lie::{so3_exp, so3_log};
use nalgebra::{Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector3, Vector6};

use crate::{ImuLog, Preintegrated, TimedPose};

/// Where `R_cam_imu` (`x_cam = R_cam_imu·x_imu`) comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ImuToCamera {
    /// Android sensor axes (x right, y up, z out of the screen) and the rear camera:
    /// `diag(1, −1, −1)`.
    Android,
    /// The IMU's axes are the camera's.
    Identity,
    /// Estimated from the reconstruction's rotations and the gyroscope (hand–eye).
    Estimate,
    /// Given explicitly.
    Given(Rotation3<f64>),
}

/// An `--imu-to-camera` value that is none of the accepted forms.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("--imu-to-camera {value:?}: {reason}; use android, identity, estimate or nine numbers (row-major rotation)")]
pub struct ImuToCameraError {
    /// The value given.
    pub value: String,
    /// What is wrong with it.
    pub reason: String,
}

impl FromStr for ImuToCamera {
    type Err = ImuToCameraError;

    fn from_str(value: &str) -> Result<Self, Self::Err> {
        let err = |reason: String| ImuToCameraError { value: value.to_owned(), reason };
        match value.trim().to_ascii_lowercase().as_str() {
            "android" => return Ok(Self::Android),
            "identity" => return Ok(Self::Identity),
            "estimate" => return Ok(Self::Estimate),
            _ => {}
        }
        let numbers = value
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().map_err(|_| err(format!("{s:?} is not a number"))))
            .collect::<Result<Vec<_>, _>>()?;
        if numbers.len() != 9 || numbers.iter().any(|v| !v.is_finite()) {
            return Err(err(format!("expected 9 finite numbers, got {}", numbers.len())));
        }
        let m = Matrix3::from_row_slice(&numbers);
        let orthogonality = (m.transpose() * m - Matrix3::identity()).abs().max();
        if orthogonality > 1e-3 || m.determinant() < 0.0 {
            return Err(err(format!(
                "not a rotation (‖RᵀR − I‖max = {orthogonality:.2e}, det = {:.3})",
                m.determinant()
            )));
        }
        Ok(Self::Given(Rotation3::from_matrix(&m)))
    }
}

impl ImuToCamera {
    /// The rotation when it is known without estimation.
    pub fn fixed(&self) -> Option<Rotation3<f64>> {
        match self {
            Self::Android => {
                Some(Rotation3::from_matrix_unchecked(Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0))))
            }
            Self::Identity => Some(Rotation3::identity()),
            Self::Estimate => None,
            Self::Given(r) => Some(*r),
        }
    }
}

/// Why `R_cam_imu` could not be estimated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("cannot estimate the IMU-to-camera rotation: {0}; give it with --imu-to-camera")]
pub struct ExtrinsicsError(pub String);

/// Estimates `R_cam_imu` by hand–eye calibration between the reconstruction's relative rotations
/// and the gyroscope's, over pose pairs at least `min_interval_s` apart (`t_imu = t_video +
/// offset_s`; the gyroscope bias is taken as zero, which a turning walk tolerates).
pub fn estimate_cam_from_imu(
    poses: &[TimedPose],
    log: &ImuLog,
    offset_s: f64,
    min_interval_s: f64,
) -> Result<Rotation3<f64>, ExtrinsicsError> {
    // Pose pairs far enough apart, with their "from world" camera rotation A = R_c(j)·R_c(i)ᵀ.
    let mut pairs = Vec::new();
    let mut last = 0;
    for k in 1..poses.len() {
        if poses[k].t - poses[last].t >= min_interval_s {
            let (a, b) = (&poses[last], &poses[k]);
            pairs.push((
                a.t + offset_s,
                b.t + offset_s,
                b.cam_from_world.rotation * a.cam_from_world.rotation.inverse(),
            ));
            last = k;
        }
    }
    let (rel_cam, pre): (Vec<_>, Vec<_>) = pairs
        .iter()
        .filter_map(|&(t0, t1, a)| {
            Some((a, Preintegrated::between(log, t0, t1, Vector3::zeros(), Vector3::zeros())?))
        })
        .unzip();
    if rel_cam.len() < 3 {
        return Err(ExtrinsicsError(format!("only {} pose pairs lie inside the IMU log", rel_cam.len())));
    }
    // Closed form from the rotation axes (the IMU's "from world" relative rotation is ΔRᵀ) ...
    let rel_imu: Vec<_> =
        pre.iter().map(|p| UnitQuaternion::from_rotation_matrix(&p.delta_r.inverse())).collect();
    let mut x = hand_eye_rotation(&rel_cam, &rel_imu).map_err(|e| ExtrinsicsError(e.to_string()))?;
    // ... then Gauss–Newton on the rotation and the gyroscope bias jointly, minimising
    // Σ‖Log(ΔR(b)ᵀ·R_bi_bj(X))‖² with the visual body rotation R_bi_bj = Xᵀ·Aᵀ·X.
    let mut bias = Vector3::zeros();
    let residuals = |x: &UnitQuaternion<f64>, bias: &Vector3<f64>| -> Vec<Vector3<f64>> {
        pre.iter()
            .zip(&rel_cam)
            .map(|(p, a)| {
                let visual = x.inverse() * a.inverse() * x;
                so3_log(&(UnitQuaternion::from_rotation_matrix(&p.delta_r_at(bias)).inverse() * visual))
            })
            .collect()
    };
    for _ in 0..6 {
        let r0 = residuals(&x, &bias);
        let h = 1e-6;
        let columns: Vec<Vec<Vector3<f64>>> = (0..6)
            .map(|k| {
                let mut d = Vector3::zeros();
                d[k % 3] = h;
                let (xk, bk) = if k < 3 { (x * so3_exp(&d), bias) } else { (x, bias + d) };
                residuals(&xk, &bk).iter().zip(&r0).map(|(a, b)| (a - b) / h).collect()
            })
            .collect();
        let mut jtj = Matrix6::zeros();
        let mut jtr = Vector6::zeros();
        for (i, r) in r0.iter().enumerate() {
            let j = nalgebra::SMatrix::<f64, 3, 6>::from_fn(|row, col| columns[col][i][row]);
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        }
        let Some(step) = jtj.cholesky().map(|c| -c.solve(&jtr)) else { break };
        x *= so3_exp(&Vector3::new(step[0], step[1], step[2]));
        bias += Vector3::new(step[3], step[4], step[5]);
        if step.norm() < 1e-10 {
            break;
        }
    }
    let r_cam_imu = x;
    Ok(r_cam_imu.to_rotation_matrix())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_accepted_form() {
        assert_eq!("android".parse::<ImuToCamera>().unwrap(), ImuToCamera::Android);
        assert_eq!("Identity".parse::<ImuToCamera>().unwrap().fixed(), Some(Rotation3::identity()));
        assert_eq!("estimate".parse::<ImuToCamera>().unwrap().fixed(), None);
        let r = "0,1,0, -1,0,0, 0,0,1".parse::<ImuToCamera>().unwrap().fixed().unwrap();
        assert!((r * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert_eq!(ImuToCamera::Android.fixed().unwrap() * Vector3::y(), -Vector3::y());
    }

    #[test]
    fn rejects_what_is_not_a_rotation() {
        for bad in
            ["androi", "1,0,0,0,1,0,0,0", "1,0,0,0,1,0,0,0,-1", "2,0,0,0,1,0,0,0,1", "1,0,0,0,1,0,0,0,x"]
        {
            let err = bad.parse::<ImuToCamera>().unwrap_err().to_string();
            assert!(err.contains("--imu-to-camera"), "{bad}: {err}");
        }
    }
}
