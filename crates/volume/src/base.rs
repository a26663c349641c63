//! The base (ground) surface under the pile: a robust plane fit with gravity as the normal prior,
//! and the survey-style base choices.

use markerless_geom::robust::{ransac, PlaneEstimator, RansacOptions};
use markerless_geom::Plane;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::VolumeError;
use crate::frame::GravityFrame;

/// Which surface the volume is measured against (`--base`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BaseChoice {
    /// The robustly fitted ground plane (may be tilted within the gravity prior).
    #[default]
    Plane,
    /// A horizontal plane through the lowest point of the toe line.
    Lowest,
    /// A surface interpolated from the terrain heights along the toe line.
    Triangulated,
}

impl std::str::FromStr for BaseChoice {
    type Err = VolumeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "plane" => Ok(Self::Plane),
            "lowest" => Ok(Self::Lowest),
            "triangulated" => Ok(Self::Triangulated),
            other => Err(VolumeError::Setting {
                setting: "base",
                value: format!("'{other}'"),
                requirement: "plane, lowest or triangulated",
            }),
        }
    }
}

/// A ground plane in a [`GravityFrame`]: height `h = c0 + c1·a + c2·b` (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundPlane {
    /// Coefficients `[c0 (m), c1, c2 (slopes)]`.
    pub coeffs: [f64; 3],
    /// RMS vertical residual of the inliers (m).
    pub rms_m: f64,
    /// Number of inlier points.
    pub inliers: usize,
    /// Angle between the plane normal and gravity-up (rad).
    pub tilt_rad: f64,
}

impl GroundPlane {
    /// Plane height (m) at horizontal position `(a, b)`.
    pub fn height(&self, a: f64, b: f64) -> f64 {
        self.coeffs[0] + self.coeffs[1] * a + self.coeffs[2] * b
    }

    /// The height form of `plane` (local `[a, b, h]` coordinates), `None` when it is vertical.
    fn from_plane(plane: &Plane) -> Option<[f64; 3]> {
        let n = plane.normal;
        (n.z.abs() > 1e-9).then(|| [plane.d / n.z, -n.x / n.z, -n.y / n.z])
    }
}

/// Settings of [`fit_ground_plane`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFitParams {
    /// Largest accepted angle between the plane normal and gravity-up (rad).
    pub max_tilt_rad: f64,
    /// Inlier band half-width across the plane (m).
    pub inlier_m: f64,
    /// Most RANSAC hypotheses (fewer when the inlier share allows).
    pub iterations: usize,
    /// RNG seed.
    pub seed: u64,
}

impl Default for PlaneFitParams {
    fn default() -> Self {
        Self { max_tilt_rad: 10f64.to_radians(), inlier_m: 0.05, iterations: 400, seed: 7 }
    }
}

/// Fits the ground plane to world points: MSAC over planes whose normal is
/// within `max_tilt_rad` of `frame.up`, inliers within `inlier_m` of the plane, refitted on them.
pub fn fit_ground_plane(
    points: &[Vector3<f64>],
    frame: &GravityFrame,
    params: &PlaneFitParams,
) -> Result<GroundPlane, VolumeError> {
    let no_level_plane = || {
        VolumeError::NoGround(format!(
            "no plane within {:.0}° of level among {} points",
            params.max_tilt_rad.to_degrees(),
            points.len()
        ))
    };
    if points.len() < 3 {
        return Err(VolumeError::NoGround(format!("only {} points given", points.len())));
    }
    let local: Vec<Point3<f64>> = points.iter().map(|p| Point3::from(frame.to_local(p))).collect();
    let estimator = PlaneEstimator::new(&local)
        .and_then(|e| e.with_normal_within(&Vector3::z(), params.max_tilt_rad))
        .map_err(|e| VolumeError::NoGround(e.to_string()))?;
    let options = RansacOptions {
        threshold: params.inlier_m,
        max_iterations: params.iterations,
        seed: params.seed,
        ..RansacOptions::default()
    };
    let found = ransac(&estimator, &options).map_err(|_| no_level_plane())?;
    let coeffs = GroundPlane::from_plane(&found.model).ok_or_else(no_level_plane)?;
    let inliers = found.inliers.len();
    if inliers < 10.max(points.len() / 20) {
        return Err(VolumeError::NoGround(format!(
            "best level plane has only {inliers} of {} points within {} m",
            points.len(),
            params.inlier_m
        )));
    }
    let mut plane = GroundPlane { coeffs, rms_m: 0.0, inliers, tilt_rad: found.model.normal.z.abs().acos() };
    let above = |i: &usize| local[*i].z - plane.height(local[*i].x, local[*i].y);
    plane.rms_m = (found.inliers.iter().map(|i| above(i).powi(2)).sum::<f64>() / inliers as f64).sqrt();
    Ok(plane)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn finds_tilted_ground_under_a_pile_and_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let noise = Normal::new(0.0, 0.01).unwrap();
        let truth = [0.3, 0.02, -0.03];
        let mut pts = Vec::new();
        for _ in 0..600 {
            let (a, b) = (rng.gen_range(-8.0..8.0), rng.gen_range(-8.0..8.0));
            let r: f64 = a * a + b * b;
            let pile = (1.5 - 0.5 * r.sqrt()).max(0.0);
            pts.push(Vector3::new(
                a,
                b,
                truth[0] + truth[1] * a + truth[2] * b + pile + noise.sample(&mut rng),
            ));
        }
        for _ in 0..150 {
            pts.push(Vector3::new(
                rng.gen_range(-8.0..8.0),
                rng.gen_range(-8.0..8.0),
                rng.gen_range(-3.0..5.0),
            ));
        }
        let frame = GravityFrame::new(Vector3::z());
        let p = fit_ground_plane(&pts, &frame, &PlaneFitParams::default()).unwrap();
        for (e, t) in p.coeffs.iter().zip(truth) {
            assert!((e - t).abs() < 0.01, "{:?} vs {truth:?}", p.coeffs);
        }
        assert!(p.rms_m < 0.02, "{}", p.rms_m);
    }

    #[test]
    fn rejects_a_wall_only_scene() {
        let pts: Vec<_> = (0..100).map(|i| Vector3::new(1.0, (i % 10) as f64, (i / 10) as f64)).collect();
        let frame = GravityFrame::new(Vector3::z());
        assert!(matches!(
            fit_ground_plane(&pts, &frame, &PlaneFitParams::default()),
            Err(VolumeError::NoGround(_))
        ));
    }
}
