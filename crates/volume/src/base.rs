//! The base (ground) surface under the pile: a robust plane fit with gravity as the normal prior,
//! and the survey-style base choices.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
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
}

/// Settings of [`fit_ground_plane`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneFitParams {
    /// Largest accepted angle between the plane normal and gravity-up (rad).
    pub max_tilt_rad: f64,
    /// Inlier band half-width along up (m).
    pub inlier_m: f64,
    /// RANSAC hypotheses.
    pub iterations: usize,
    /// RNG seed.
    pub seed: u64,
}

impl Default for PlaneFitParams {
    fn default() -> Self {
        Self { max_tilt_rad: 10f64.to_radians(), inlier_m: 0.05, iterations: 400, seed: 7 }
    }
}

/// Height of local point `p = [a, b, h]` above the plane `h = c0 + c1 a + c2 b` (m).
fn above(c: &[f64; 3], p: &[f64; 3]) -> f64 {
    p[2] - (c[0] + c[1] * p[0] + c[2] * p[1])
}

fn tilt(c: &[f64; 3]) -> f64 {
    (1.0 / (1.0 + c[1] * c[1] + c[2] * c[2]).sqrt()).acos()
}

/// Least-squares plane `h = c0 + c1 a + c2 b` through local points; `None` when degenerate.
fn least_squares(pts: &[[f64; 3]]) -> Option<[f64; 3]> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in pts {
        let row = Vector3::new(1.0, p[0], p[1]);
        ata += row * row.transpose();
        atb += row * p[2];
    }
    let c = ata.lu().solve(&atb)?;
    c.iter().all(|v| v.is_finite()).then_some([c[0], c[1], c[2]])
}

/// Fits the ground plane to world points by RANSAC over planes whose normal is within
/// `max_tilt_rad` of `frame.up`, scoring inliers in the `inlier_m` band, then refines by least
/// squares on the inliers. Among equally supported planes the lower one wins (the pile sits on
/// the ground, not under it).
pub fn fit_ground_plane(
    points: &[Vector3<f64>],
    frame: &GravityFrame,
    params: &PlaneFitParams,
) -> Result<GroundPlane, VolumeError> {
    if points.len() < 3 {
        return Err(VolumeError::NoGround(format!("only {} points given", points.len())));
    }
    let local: Vec<[f64; 3]> = points.iter().map(|p| frame.to_local(p)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let count = |c: &[f64; 3]| local.iter().filter(|p| above(c, p).abs() < params.inlier_m).count();
    let mut best: Option<([f64; 3], usize)> = None;
    for _ in 0..params.iterations {
        let idx: [usize; 3] = std::array::from_fn(|_| rng.gen_range(0..local.len()));
        let sample = idx.map(|i| local[i]);
        let Some(c) = least_squares(&sample) else { continue };
        if tilt(&c) > params.max_tilt_rad {
            continue;
        }
        let n = count(&c);
        let better = match best {
            None => true,
            Some((bc, bn)) => n > bn || (n == bn && c[0] < bc[0]),
        };
        if better {
            best = Some((c, n));
        }
    }
    let Some((mut c, _)) = best else {
        return Err(VolumeError::NoGround(format!(
            "no plane within {:.0}° of level among {} points",
            params.max_tilt_rad.to_degrees(),
            points.len()
        )));
    };
    let mut inl = Vec::new();
    for _ in 0..3 {
        inl = local.iter().copied().filter(|p| above(&c, p).abs() < params.inlier_m).collect();
        if inl.len() < 3 {
            break;
        }
        match least_squares(&inl) {
            Some(r) if tilt(&r) <= params.max_tilt_rad => c = r,
            _ => break,
        }
    }
    if inl.len() < 10.max(points.len() / 20) {
        return Err(VolumeError::NoGround(format!(
            "best level plane has only {} of {} points within {} m",
            inl.len(),
            points.len(),
            params.inlier_m
        )));
    }
    let rms = (inl.iter().map(|p| above(&c, p).powi(2)).sum::<f64>() / inl.len() as f64).sqrt();
    Ok(GroundPlane { coeffs: c, rms_m: rms, inliers: inl.len(), tilt_rad: tilt(&c) })
}

#[cfg(test)]
mod tests {
    use super::*;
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
