//! The rig between the TV camera and the fisheye from their two reconstructions once their
//! clocks agree: the rotation from paired relative rotations (hand–eye `A X = X B`, RANSAC over
//! motion pairs), cross-checked by the epipoles (`e_tv = X e_fish`); then, linearly, the scale
//! between the reconstructions, the lever arm and the similarity that maps the fisheye
//! reconstruction into the TV map.

use markerless_geom::lie::nearest_rotation;
use markerless_geom::robust::{ransac, Estimator, RansacOptions};
use markerless_geom::{hand_eye_rotation, kabsch, rotation_distance, so3_exp, so3_log, Se3, Sim3};
use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};
use serde::Serialize;

use crate::error::StudioError;
use crate::trajectory::Trajectory;

/// The rig and how well it is determined.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Rig {
    /// `tv_from_fisheye`: maps fisheye-camera vectors to TV-camera vectors; its translation is
    /// the fisheye centre in TV camera coordinates (TV map units).
    #[serde(skip)]
    pub tv_from_fisheye: Se3,
    /// TV map units per fisheye-reconstruction unit.
    pub fisheye_scale: f64,
    /// Maps fisheye-reconstruction world points into the TV map.
    #[serde(skip)]
    pub map_from_fisheye_world: Sim3,
    /// Standard deviation of each lever-arm component, TV map units.
    pub lever_arm_std: [f64; 3],
    /// Motion pairs the rotation was fitted to, and how many of them agree with it.
    pub rotation_pairs: usize,
    /// Motion pairs within the RANSAC threshold of the rotation.
    pub rotation_inliers: usize,
    /// RMS disagreement of the inlier motion pairs with the rotation, degrees.
    pub rotation_rms_deg: f64,
    /// Angle between the hand–eye rotation and the one the epipoles give, degrees (`None`
    /// when the cameras moved too little).
    pub epipole_check_deg: Option<f64>,
    /// RMS residual of the camera-centre fit, TV map units.
    pub centre_rms: f64,
    /// Fisheye frames with a TV pose at their time.
    pub frames: usize,
}

/// Settings of the rig fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigOptions {
    /// Seed of the RANSAC.
    pub seed: u64,
    /// A motion pair agrees with a rotation within this angle, degrees.
    pub threshold_deg: f64,
    /// Smallest rotation of a motion pair used, degrees.
    pub min_motion_deg: f64,
}

impl Default for RigOptions {
    fn default() -> Self {
        Self { seed: 0, threshold_deg: 0.2, min_motion_deg: 1.0 }
    }
}

/// Paired fisheye and TV poses at one fisheye frame's time `t` (fisheye clock; each
/// `cam_from_world` in its own reconstruction).
#[derive(Clone, Copy, Debug)]
struct Sample {
    t: f64,
    tv: Se3,
    fisheye: Se3,
}

/// The rotations of both cameras between two fisheye frames at times `t` (fisheye clock):
/// `a` of the TV camera, `b` of the fisheye, with `a X = X b` for the rig rotation `X`.
#[derive(Clone, Copy, Debug)]
struct MotionPair {
    t: [f64; 2],
    a: UnitQuaternion<f64>,
    b: UnitQuaternion<f64>,
}

impl MotionPair {
    /// `log(A⁻¹ X B X⁻¹)` with `A` from the TV poses interpolated at the frame times shifted
    /// by `offset` (radians); `None` where the TV has no pose.
    fn residual(
        &self,
        tv: &Trajectory,
        gap: f64,
        offset: f64,
        x: &UnitQuaternion<f64>,
    ) -> Option<Vector3<f64>> {
        let (i, j) = (tv.at(self.t[0] + offset, gap)?, tv.at(self.t[1] + offset, gap)?);
        let a = j.rotation * i.rotation.inverse();
        Some(so3_log(&(a.inverse() * x * self.b * x.inverse())))
    }
}

/// Gauss–Newton on the clock offset and the rig rotation together: the rotation residuals of
/// the motion `pairs` (numeric Jacobian; 4 unknowns), from `offset` (s) and `x`; the offset
/// moves by at most `reach` seconds, over which every pair used has TV poses.
fn refine_offset_and_rotation(
    tv: &Trajectory,
    gap: f64,
    reach: f64,
    pairs: &[MotionPair],
    mut offset: f64,
    mut x: UnitQuaternion<f64>,
) -> (f64, UnitQuaternion<f64>) {
    let start = offset;
    let pairs: Vec<MotionPair> = pairs
        .iter()
        .copied()
        .filter(|p| [-1.0, 1.0].iter().all(|s| p.residual(tv, gap, start + s * 1.01 * reach, &x).is_some()))
        .collect();
    // Parameters: a rotation increment on the left of X (radians) and the offset (seconds).
    let stack = |offset: f64, x: &UnitQuaternion<f64>| -> Option<DVector<f64>> {
        let mut r = Vec::with_capacity(3 * pairs.len());
        for p in &pairs {
            r.extend(p.residual(tv, gap, offset, x)?.iter());
        }
        Some(DVector::from_vec(r))
    };
    let apply = |offset: f64, x: &UnitQuaternion<f64>, d: &[f64]| {
        (offset + d[3], so3_exp(&Vector3::new(d[0], d[1], d[2])) * x)
    };
    for _ in 0..10 {
        let Some(r0) = stack(offset, &x) else { break };
        let mut jac = DMatrix::<f64>::zeros(r0.len(), 4);
        let steps = [1e-6, 1e-6, 1e-6, 1e-5];
        for (k, h) in steps.iter().enumerate() {
            let mut d = [0.0; 4];
            d[k] = *h;
            let (o, q) = apply(offset, &x, &d);
            let Some(r) = stack(o, &q) else { return (offset, x) };
            jac.set_column(k, &((r - &r0) / *h));
        }
        let Some(delta) = (jac.transpose() * &jac).try_inverse().map(|m| -(m * (jac.transpose() * &r0)))
        else {
            break;
        };
        let (o, q) = apply(offset, &x, delta.as_slice());
        if (o - start).abs() > reach {
            break;
        }
        match stack(o, &q) {
            Some(r) if r.norm_squared() < r0.norm_squared() => (offset, x) = (o, q),
            _ => break,
        }
        if delta.norm() < 1e-9 {
            break;
        }
    }
    (offset, x)
}

/// Hand–eye rotation from motion pairs `(A, B)` with `A X = X B`; residual: the angle between
/// `A X` and `X B`, radians.
struct HandEyeEstimator {
    pairs: Vec<(UnitQuaternion<f64>, UnitQuaternion<f64>)>,
}

impl Estimator for HandEyeEstimator {
    type Model = UnitQuaternion<f64>;

    fn sample_size(&self) -> usize {
        2
    }

    fn num_data(&self) -> usize {
        self.pairs.len()
    }

    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Self::Model>) {
        models.extend(self.refine(&UnitQuaternion::identity(), sample));
    }

    fn residual(&self, x: &Self::Model, i: usize) -> f64 {
        let (a, b) = &self.pairs[i];
        rotation_distance(&(a * x), &(x * b)).powi(2)
    }

    fn refine(&self, _: &Self::Model, inliers: &[usize]) -> Option<Self::Model> {
        let (a, b): (Vec<_>, Vec<_>) = inliers.iter().map(|&i| self.pairs[i]).unzip();
        hand_eye_rotation(&a, &b).ok()
    }
}

/// Fits the rig to the TV and fisheye trajectories starting from `t_tv = t_fisheye +
/// offset_s`; returns it with the offset refined together with the rig rotation (seconds).
pub fn calibrate_rig(
    tv: &Trajectory,
    fisheye: &Trajectory,
    offset_s: f64,
    options: &RigOptions,
) -> Result<(Rig, f64), StudioError> {
    let fail = |s: String| Err(StudioError::Rig(s));
    let Some(tv_dt) = tv.median_period() else {
        return fail("the TV stream has fewer than two posed frames".into());
    };
    let tv_gap = 2.5 * tv_dt;
    let samples_at = |offset: f64| -> Vec<Sample> {
        fisheye
            .frames()
            .iter()
            .filter_map(|f| {
                Some(Sample { t: f.t, tv: tv.at(f.t + offset, tv_gap)?, fisheye: f.cam_from_world })
            })
            .collect()
    };
    let samples = samples_at(offset_s);
    if samples.len() < 10 {
        return fail(format!("only {} fisheye frames have a TV pose at their time (need 10)", samples.len()));
    }
    // Motion pairs over several spans, so that slow turns count too.
    let min_motion = options.min_motion_deg.to_radians();
    let mut spans = Vec::new();
    for span in [1, 2] {
        for w in samples.windows(span + 1) {
            let (i, j) = (&w[0], &w[span]);
            let a = j.tv.rotation * i.tv.rotation.inverse();
            if a.angle() >= min_motion {
                spans.push(MotionPair {
                    t: [i.t, j.t],
                    a,
                    b: j.fisheye.rotation * i.fisheye.rotation.inverse(),
                });
            }
        }
    }
    let estimator = HandEyeEstimator { pairs: spans.iter().map(|p| (p.a, p.b)).collect() };
    let ransac_options = RansacOptions {
        threshold: options.threshold_deg.to_radians(),
        seed: options.seed,
        ..RansacOptions::default()
    };
    let found = ransac(&estimator, &ransac_options).map_err(|e| {
        StudioError::Rig(format!(
            "{e} ({} motion pairs turned by {}° or more): turn the rig about more than one axis while learning",
            estimator.pairs.len(),
            options.min_motion_deg
        ))
    })?;
    let inliers: Vec<MotionPair> = found.inliers.iter().map(|&i| spans[i]).collect();
    let (offset_s, x) = refine_offset_and_rotation(tv, tv_gap, tv_dt, &inliers, offset_s, found.model);
    let rotation_rms = (inliers
        .iter()
        .filter_map(|p| p.residual(tv, tv_gap, offset_s, &x))
        .map(|r| r.norm_squared())
        .sum::<f64>()
        / inliers.len() as f64)
        .sqrt();
    let samples = samples_at(offset_s);

    // world_tv_from_world_fisheye rotation: R_tvᵀ X R_fish for every sample, averaged.
    let sum: Matrix3<f64> = samples
        .iter()
        .map(|s| (s.tv.rotation.inverse() * x * s.fisheye.rotation).to_rotation_matrix().into_inner())
        .sum();
    let r_w = nearest_rotation(&sum).map_err(|e| StudioError::Rig(e.to_string()))?;
    let (scale, t_w, lever, lever_std, centre_rms) = centres_fit(&samples, &r_w)?;
    if !(scale.is_finite() && scale > 0.0) {
        return fail(format!("the scale between the reconstructions came out {scale}"));
    }
    let rig = Rig {
        tv_from_fisheye: Se3::new(x, lever),
        fisheye_scale: scale,
        map_from_fisheye_world: Sim3::new(r_w, t_w, scale),
        lever_arm_std: lever_std,
        rotation_pairs: estimator.pairs.len(),
        rotation_inliers: found.inliers.len(),
        rotation_rms_deg: rotation_rms.to_degrees(),
        epipole_check_deg: epipole_rotation(&samples).map(|r| rotation_distance(&r, &x).to_degrees()),
        centre_rms,
        frames: samples.len(),
    };
    tracing::info!(
        inliers = rig.rotation_inliers,
        pairs = rig.rotation_pairs,
        rms_deg = rig.rotation_rms_deg,
        scale = rig.fisheye_scale,
        epipole_check_deg = rig.epipole_check_deg,
        "rig"
    );
    Ok((rig, offset_s))
}

/// Scale `s`, translation `t_w` and lever arm `l` from the camera centres: the fisheye centre in
/// the TV map is `C_tv + R_tvᵀ l` and also `s R_w C_fish + t_w`. Linear least squares with one
/// pass of outlier rejection; returns `(s, t_w, l, σ(l), rms)`.
#[allow(clippy::type_complexity)]
fn centres_fit(
    samples: &[Sample],
    r_w: &UnitQuaternion<f64>,
) -> Result<(f64, Vector3<f64>, Vector3<f64>, [f64; 3], f64), StudioError> {
    let mut keep: Vec<bool> = vec![true; samples.len()];
    let mut solution = None;
    for _ in 0..2 {
        let used: Vec<&Sample> = samples.iter().zip(&keep).filter(|(_, &k)| k).map(|(s, _)| s).collect();
        let n = used.len();
        let mut a = DMatrix::<f64>::zeros(3 * n, 7);
        let mut b = DVector::<f64>::zeros(3 * n);
        for (k, s) in used.iter().enumerate() {
            let fish = r_w * s.fisheye.centre();
            let r_tv_t = s.tv.rotation.inverse().to_rotation_matrix().into_inner();
            let c_tv = s.tv.centre();
            for row in 0..3 {
                let r = 3 * k + row;
                a[(r, 0)] = fish[row];
                a[(r, 1 + row)] = 1.0;
                for col in 0..3 {
                    a[(r, 4 + col)] = -r_tv_t[(row, col)];
                }
                b[r] = c_tv[row];
            }
        }
        let ata = a.transpose() * &a;
        let inverse = ata.clone().try_inverse().ok_or_else(|| {
            StudioError::Rig(
                "the camera centres do not determine scale and lever arm (the rig hardly moved)".into(),
            )
        })?;
        let x = &inverse * (a.transpose() * &b);
        let residual = &a * &x - &b;
        let per_sample: Vec<f64> = (0..n).map(|k| residual.rows(3 * k, 3).norm()).collect();
        let dof = (3 * n).saturating_sub(7).max(1) as f64;
        let sigma2 = residual.norm_squared() / dof;
        let std = [4, 5, 6].map(|i| (sigma2 * inverse[(i, i)]).sqrt());
        let rms = (residual.norm_squared() / n as f64).sqrt();
        let mut sorted = per_sample.clone();
        sorted.sort_by(f64::total_cmp);
        let limit = 3.0 * sorted[sorted.len() / 2].max(1e-12);
        let mut it = per_sample.iter();
        for k in keep.iter_mut().filter(|k| **k) {
            *k = *it.next().expect("one residual per used sample") <= limit;
        }
        solution = Some((x[0], Vector3::new(x[1], x[2], x[3]), Vector3::new(x[4], x[5], x[6]), std, rms));
        if keep.iter().filter(|&&k| k).count() < 10 {
            break;
        }
    }
    Ok(solution.expect("the loop runs at least once"))
}

/// The rotation that maps fisheye epipoles (directions of later camera centres in an earlier
/// frame) onto the TV camera's, over pairs whose cameras moved well beyond the lever arm's
/// effect; `None` when too few did.
fn epipole_rotation(samples: &[Sample]) -> Option<UnitQuaternion<f64>> {
    let path: f64 = samples.windows(2).map(|w| (w[1].tv.centre() - w[0].tv.centre()).norm()).sum();
    let step = path / samples.len().max(1) as f64;
    let (mut e_fish, mut e_tv) = (Vec::new(), Vec::new());
    for span in [5, 10, 20] {
        for w in samples.windows(span + 1) {
            let (i, j) = (&w[0], &w[span]);
            let d_tv = i.tv.rotation * (j.tv.centre() - i.tv.centre());
            let d_fish = i.fisheye.rotation * (j.fisheye.centre() - i.fisheye.centre());
            // Only clear translations, turning little, where the lever arm hardly matters.
            let turn = rotation_distance(&i.tv.rotation, &j.tv.rotation);
            if d_tv.norm() > 3.0 * step && turn < 10f64.to_radians() {
                e_tv.push(d_tv.normalize());
                e_fish.push(d_fish.normalize());
            }
        }
    }
    (e_tv.len() >= 10).then(|| kabsch(&e_fish, &e_tv, &[]).ok()).flatten()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::PosedFrame;

    /// A handheld-like path: the TV camera's `cam_from_world` at time `t`.
    fn tv_pose(t: f64) -> Se3 {
        let r = UnitQuaternion::from_euler_angles(
            0.3 * (1.3 * t).sin(),
            0.5 * (0.7 * t).sin() + 0.1 * t,
            0.2 * (2.1 * t).cos(),
        );
        let c = Vector3::new(2.0 * (0.3 * t).cos(), 1.5 * (0.3 * t).sin(), 0.2 * (0.9 * t).sin());
        Se3::new(r, -(r * c))
    }

    #[test]
    fn recovers_rotation_lever_arm_and_scale_of_a_simulated_rig() {
        let x = UnitQuaternion::from_euler_angles(1.55, 0.03, -0.02);
        let lever = Vector3::new(0.02, -0.06, -0.03);
        let tv_from_fish = Se3::new(x, lever);
        // The fisheye reconstruction: another world frame, at a scale of 1 / 2.5.
        let world =
            Sim3::new(UnitQuaternion::from_euler_angles(0.4, -0.2, 1.0), Vector3::new(1.0, 2.0, 3.0), 2.5);
        let (tv, fish): (Vec<_>, Vec<_>) = (0..150)
            .map(|i| {
                let t = i as f64 / 10.0;
                let tv = tv_pose(t);
                let fish_in_map = tv_from_fish.inverse() * tv;
                let fish = world.inverse().transform_pose(&fish_in_map);
                (
                    PosedFrame { frame: i, t, cam_from_world: tv },
                    PosedFrame { frame: i, t, cam_from_world: fish },
                )
            })
            .unzip();
        let (rig, offset) =
            calibrate_rig(&Trajectory::new(tv), &Trajectory::new(fish), 0.002, &RigOptions::default())
                .unwrap();
        assert!(offset.abs() < 1e-6, "the offset moves from 2 ms to {offset} s, not to 0");
        assert!(rotation_distance(&rig.tv_from_fisheye.rotation, &x) < 1e-9, "{rig:?}");
        assert!((rig.tv_from_fisheye.translation - lever).norm() < 1e-9, "{rig:?}");
        assert!((rig.fisheye_scale - 2.5).abs() < 1e-9, "{rig:?}");
        assert!(rig.epipole_check_deg.is_some_and(|d| d < 2.0), "{rig:?}");
    }
}
