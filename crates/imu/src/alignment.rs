//! Metric scale, gravity, keyframe velocities and IMU biases from an up-to-scale reconstruction
//! and the IMU log — the visual–inertial initialisation of VINS-Mono (Qin et al., TRO 2018)
//! followed by a joint Gauss–Newton refinement over the whole walk.
//!
//! Frames: `w` is the reconstruction's world (arbitrary orientation and scale), `c` the camera,
//! `b` the IMU body. `R_wb = R_wc·R_cb` with `R_cb` = [`AlignmentConfig::cam_from_imu`]; the IMU
//! sits at the camera centre (no lever arm). Metric positions are `s·C` with `C` the camera centre
//! in reconstruction units and `s` the scale in metres per unit.
//!
//! Stages: (1) gyroscope bias from the visual relative rotations; (2) a linear least-squares
//! solve for velocities, gravity and scale; (3) the same with gravity's magnitude fixed, on its
//! tangent plane; (4) Gauss–Newton over velocities, gravity direction, log-scale and both biases
//! with residuals weighted by the IMU noise and the visual pose noise, whose inverse Hessian gives
//! the scale's standard deviation.

use nalgebra::{Matrix3, Matrix3xX, Rotation3, SMatrix, Vector3};

use markerless_geom::lie::hat;

use crate::normal::NormalEquations;
use crate::preintegration::gyro_bias_from_rotations;
use crate::time_offset::rotation_angle;
use crate::{ImuLog, Preintegrated, TimedPose};

/// White-noise densities and bias priors of the IMU (phone-grade defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuNoise {
    /// Gyroscope noise density, rad/s/√Hz.
    pub gyro_density: f64,
    /// Accelerometer noise density, m/s²/√Hz.
    pub accel_density: f64,
    /// Prior standard deviation of the gyroscope bias, rad/s.
    pub gyro_bias_prior: f64,
    /// Prior standard deviation of the accelerometer bias, m/s².
    pub accel_bias_prior: f64,
}

impl Default for ImuNoise {
    fn default() -> Self {
        Self { gyro_density: 4e-4, accel_density: 4e-3, gyro_bias_prior: 0.05, accel_bias_prior: 0.3 }
    }
}

/// What the alignment needs besides the poses and the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignmentConfig {
    /// Rotation from IMU axes to camera axes: `x_cam = R_cb·x_imu`.
    pub cam_from_imu: Rotation3<f64>,
    /// `t_imu = t_video + offset`, s.
    pub time_offset_s: f64,
    /// Gravity's magnitude, m/s².
    pub gravity: f64,
    /// IMU noise model.
    pub noise: ImuNoise,
    /// Shortest time between the keyframes that are paired, s. Longer intervals carry more
    /// acceleration signal relative to the noise of the reconstructed positions, which over short
    /// intervals biases the scale low (errors in the regressor: −0.55 % mean over the five
    /// simulated walks of bench/pipeline at 0.1 s, −0.18 % at 0.6 s).
    pub min_interval_s: f64,
    /// Standard deviation of a reconstructed camera centre, m.
    pub camera_position_sigma_m: f64,
    /// Standard deviation of a reconstructed camera orientation, rad: loose, since a video
    /// reconstruction's orientation drifts by tenths of a degree around a walk while the IMU
    /// pins it down better.
    pub camera_rotation_sigma_rad: f64,
}

impl Default for AlignmentConfig {
    fn default() -> Self {
        Self {
            cam_from_imu: Rotation3::from_matrix_unchecked(Matrix3::from_diagonal(&Vector3::new(
                1.0, -1.0, -1.0,
            ))),
            time_offset_s: 0.0,
            gravity: 9.81,
            noise: ImuNoise::default(),
            min_interval_s: 0.6,
            camera_position_sigma_m: 0.005,
            camera_rotation_sigma_rad: 1e-2,
        }
    }
}

/// The metric alignment of a reconstruction.
#[derive(Clone, Debug)]
pub struct Alignment {
    /// Metres per reconstruction unit.
    pub scale: f64,
    /// Standard deviation of [`Self::scale`], metres per unit.
    pub scale_std: f64,
    /// Gravity in the reconstruction's world axes, m/s² (its norm is the configured magnitude).
    pub gravity_world: Vector3<f64>,
    /// Gyroscope bias, rad/s, IMU axes.
    pub bias_gyro: Vector3<f64>,
    /// Accelerometer bias, m/s², IMU axes.
    pub bias_accel: Vector3<f64>,
    /// Indices (into the given poses) of the keyframes used.
    pub keyframes: Vec<usize>,
    /// Metric velocity of each used keyframe in the reconstruction's world axes, m/s.
    pub velocities: Vec<Vector3<f64>>,
    /// RMS of the unweighted position residuals, m.
    pub position_rms_m: f64,
}

impl Alignment {
    /// Rotation taking the reconstruction's world axes to a gravity-aligned frame with +z up.
    pub fn up_from_world(&self) -> Rotation3<f64> {
        let down = self.gravity_world.normalize();
        Rotation3::rotation_between(&down, &-Vector3::z()).unwrap_or_else(|| {
            // Gravity exactly along +z: turn half a revolution about x.
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        })
    }
}

/// Why the alignment failed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AlignError {
    /// Fewer usable keyframe pairs than needed.
    #[error("only {pairs} keyframe intervals of at least {min_interval_s} s lie inside the IMU log; at least {needed} are needed (is the time offset right, does the log cover the video?)")]
    TooFewPairs {
        /// Pairs found.
        pairs: usize,
        /// Pairs needed.
        needed: usize,
        /// Minimum interval, s.
        min_interval_s: f64,
    },
    /// The motion does not make the scale observable.
    #[error("metric scale is not observable from this walk: {reason}")]
    Unobservable {
        /// Why, in words.
        reason: String,
    },
}

/// One pair of consecutive used keyframes and its preintegrated IMU motion.
struct Pair {
    i: usize,
    j: usize,
    pre: Preintegrated,
    /// `R_bw` of keyframe i.
    r_bw_i: Matrix3<f64>,
    /// Visual relative body rotation `R_bi_bj`.
    r_ij: Rotation3<f64>,
    /// Camera centre displacement, reconstruction units.
    dc: Vector3<f64>,
    sigma_v: f64,
    /// Of the preintegrated position alone (the joint refinement's positions are unknowns).
    sigma_p: f64,
    /// Of the position equation with the visual positions taken as given (linear stages).
    sigma_p_visual: f64,
}

const MIN_PAIRS: usize = 5;

/// Aligns the reconstruction `poses` (video time, sorted) to metric, gravity-aligned units.
pub fn align(poses: &[TimedPose], log: &ImuLog, config: &AlignmentConfig) -> Result<Alignment, AlignError> {
    let keyframes = select_keyframes(poses, config.min_interval_s);
    let r_wb: Vec<Rotation3<f64>> = keyframes
        .iter()
        .map(|&k| poses[k].cam_from_world.rotation.to_rotation_matrix().inverse() * config.cam_from_imu)
        .collect();
    let centres: Vec<Vector3<f64>> = keyframes.iter().map(|&k| poses[k].cam_from_world.centre()).collect();
    let make_pairs = |bg: Vector3<f64>, ba: Vector3<f64>| -> Vec<Pair> {
        (0..keyframes.len().saturating_sub(1))
            .filter_map(|a| {
                let (t0, t1) = (poses[keyframes[a]].t, poses[keyframes[a + 1]].t);
                let pre = Preintegrated::between(
                    log,
                    t0 + config.time_offset_s,
                    t1 + config.time_offset_s,
                    bg,
                    ba,
                )?;
                let n = &config.noise;
                let dt = pre.dt;
                Some(Pair {
                    i: a,
                    j: a + 1,
                    r_bw_i: r_wb[a].inverse().into_inner(),
                    r_ij: r_wb[a].inverse() * r_wb[a + 1],
                    dc: centres[a + 1] - centres[a],
                    sigma_v: n.accel_density * dt.sqrt(),
                    sigma_p: n.accel_density * (dt.powi(3) / 3.0).sqrt(),
                    sigma_p_visual: (n.accel_density.powi(2) * dt.powi(3) / 3.0
                        + 2.0 * config.camera_position_sigma_m.powi(2))
                    .sqrt(),
                    pre,
                })
            })
            .collect()
    };
    let mut pairs = make_pairs(Vector3::zeros(), Vector3::zeros());
    if pairs.len() < MIN_PAIRS {
        return Err(AlignError::TooFewPairs {
            pairs: pairs.len(),
            needed: MIN_PAIRS,
            min_interval_s: config.min_interval_s,
        });
    }
    check_excitation(&pairs)?;

    let mut bias_gyro = Vector3::zeros();
    for _ in 0..2 {
        bias_gyro = gyro_bias(&pairs);
        pairs = make_pairs(bias_gyro, Vector3::zeros());
    }
    let n = keyframes.len();
    let LinearSolution { mut velocities, gravity, scale } = linear_alignment(&pairs, n)?;
    let mut gravity_dir = gravity.normalize();
    let mut log_scale = scale.ln();
    refine_gravity(&pairs, n, config.gravity, &mut gravity_dir, &mut velocities, &mut log_scale);

    let positions = centres.iter().map(|c| c * log_scale.exp()).collect();
    let mut state = State {
        rotations: r_wb.clone(),
        velocities,
        positions,
        gravity_dir,
        log_scale,
        bias_gyro,
        bias_accel: Vector3::zeros(),
    };
    let mut covariance_scale = 0.0;
    for _ in 0..2 {
        covariance_scale = refine_jointly(&pairs, &centres, &r_wb, config, &mut state);
        // Integrate again at the refined biases so the first-order corrections stay small.
        pairs = make_pairs(state.bias_gyro, state.bias_accel);
    }
    let scale = state.log_scale.exp();
    let g = state.gravity_dir * config.gravity;
    let position_rms_m = (pairs
        .iter()
        .map(|p| {
            let r = state.rotations[p.i].inverse()
                * (scale * p.dc - state.velocities[p.i] * p.pre.dt - 0.5 * g * p.pre.dt * p.pre.dt)
                - p.pre.delta_p;
            r.norm_squared()
        })
        .sum::<f64>()
        / pairs.len() as f64)
        .sqrt();
    let scale_std = scale * covariance_scale.sqrt();
    if !(scale.is_finite() && scale_std.is_finite()) || scale_std > 0.2 * scale {
        return Err(AlignError::Unobservable {
            reason: format!(
                "the scale's standard deviation is {:.0}% of its value",
                100.0 * scale_std / scale
            ),
        });
    }
    Ok(Alignment {
        scale,
        scale_std,
        gravity_world: g,
        bias_gyro: state.bias_gyro,
        bias_accel: state.bias_accel,
        keyframes,
        velocities: state.velocities,
        position_rms_m,
    })
}

/// Keyframes at least `min_interval` apart, always including the first.
fn select_keyframes(poses: &[TimedPose], min_interval: f64) -> Vec<usize> {
    let mut chosen: Vec<usize> = Vec::new();
    for (k, p) in poses.iter().enumerate() {
        if chosen.last().is_none_or(|&last| p.t - poses[last].t >= min_interval) {
            chosen.push(k);
        }
    }
    chosen
}

/// Refuses walks whose IMU shows neither turning nor acceleration beyond gravity.
fn check_excitation(pairs: &[Pair]) -> Result<(), AlignError> {
    let turn: f64 = pairs.iter().map(|p| rotation_angle(&p.r_ij)).sum();
    // Mean specific force per interval; a still or uniformly moving phone keeps it constant.
    let f: Vec<Vector3<f64>> =
        pairs.iter().map(|p| p.r_bw_i.transpose() * p.pre.delta_v / p.pre.dt).collect();
    let mean = f.iter().sum::<Vector3<f64>>() / f.len() as f64;
    let spread = (f.iter().map(|x| (x - mean).norm_squared()).sum::<f64>() / f.len() as f64).sqrt();
    if spread < 0.05 && turn < 5f64.to_radians() {
        return Err(AlignError::Unobservable {
            reason: format!(
                "the phone hardly moves (specific force varies by {spread:.3} m/s², it turns {:.1}°); walk around the pile while filming",
                turn.to_degrees()
            ),
        });
    }
    Ok(())
}

/// Gyroscope bias minimising the difference between preintegrated and visual rotations.
fn gyro_bias(pairs: &[Pair]) -> Vector3<f64> {
    gyro_bias_from_rotations(pairs.iter().map(|p| (&p.pre, p.r_ij)))
}

/// Columns `A` of one 3-row block of the Jacobian, starting at a parameter index.
type Term = (usize, Matrix3xX<f64>);

/// A 3×3 block as a [`Term`].
fn block(col: usize, m: Matrix3<f64>) -> Term {
    (col, Matrix3xX::from_iterator(3, m.iter().copied()))
}

/// Single columns as a [`Term`].
fn columns(col: usize, c: &[Vector3<f64>]) -> Term {
    (col, Matrix3xX::from_columns(c))
}

/// Adds one weighted 3-row block `w·(A·x − b)` to the normal equations `H·x = g`.
fn accumulate(h: &mut NormalEquations, terms: &[Term], b: &Vector3<f64>, weight: f64) {
    let w2 = weight * weight;
    for (ca, ma) in terms {
        let gt = ma.transpose() * b * w2;
        for k in 0..ma.ncols() {
            h.add_rhs(ca + k, gt[k]);
        }
        for (cb, mb) in terms {
            let hb = ma.transpose() * mb * w2;
            for r in 0..ma.ncols() {
                for k in 0..mb.ncols() {
                    h.add(ca + r, cb + k, hb[(r, k)]);
                }
            }
        }
    }
}

/// Velocities (m/s), gravity (m/s²) and scale (m per unit) from the linear stage.
struct LinearSolution {
    velocities: Vec<Vector3<f64>>,
    gravity: Vector3<f64>,
    scale: f64,
}

/// Linear solve for velocities (3n), gravity (3) and scale (1), gravity's magnitude free.
fn linear_alignment(pairs: &[Pair], n: usize) -> Result<LinearSolution, AlignError> {
    let (cg, cs) = (3 * n, 3 * n + 3);
    let mut h = NormalEquations::new(3 * n, 5, 4);
    for p in pairs {
        let (r, dt) = (p.r_bw_i, p.pre.dt);
        let pos = [block(3 * p.i, -r * dt), block(cg, -0.5 * r * dt * dt), columns(cs, &[r * p.dc])];
        accumulate(&mut h, &pos, &p.pre.delta_p, 1.0 / p.sigma_p_visual);
        let vel = [block(3 * p.i, -r), block(3 * p.j, r), block(cg, -r * dt)];
        accumulate(&mut h, &vel, &p.pre.delta_v, 1.0 / p.sigma_v);
    }
    let x = h.solve().map(|s| s.x).ok_or_else(|| AlignError::Unobservable {
        reason: "the linear scale/gravity/velocity system is singular".to_owned(),
    })?;
    let gravity = Vector3::new(x[cg], x[cg + 1], x[cg + 2]);
    let scale = x[cs];
    if scale.is_nan() || scale <= 0.0 || !(5.0..15.0).contains(&gravity.norm()) {
        return Err(AlignError::Unobservable {
            reason: format!(
                "the linear solve gives scale {scale:.4} and |g| = {:.2} m/s² (expected about 9.81); the accelerations are too weak or the IMU-to-camera rotation or time offset is wrong",
                gravity.norm()
            ),
        });
    }
    let velocities = (0..n).map(|k| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2])).collect();
    Ok(LinearSolution { velocities, gravity, scale })
}

/// Two unit vectors orthogonal to `d` and each other.
fn tangent_basis(d: &Vector3<f64>) -> SMatrix<f64, 3, 2> {
    let helper = if d.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let b1 = d.cross(&helper).normalize();
    let b2 = d.cross(&b1);
    SMatrix::<f64, 3, 2>::from_columns(&[b1, b2])
}

/// Re-solves velocities, scale and gravity's direction with its magnitude fixed (4 passes).
fn refine_gravity(
    pairs: &[Pair],
    n: usize,
    magnitude: f64,
    gravity_dir: &mut Vector3<f64>,
    velocities: &mut [Vector3<f64>],
    log_scale: &mut f64,
) {
    let (cw, cs) = (3 * n, 3 * n + 2);
    for _ in 0..4 {
        let basis = tangent_basis(gravity_dir) * magnitude;
        let g0 = *gravity_dir * magnitude;
        let mut h = NormalEquations::new(3 * n, 5, 3);
        for p in pairs {
            let (r, dt) = (p.r_bw_i, p.pre.dt);
            let pos_w = -0.5 * r * basis * dt * dt;
            let vel_w = -r * basis * dt;
            let pos = [
                block(3 * p.i, -r * dt),
                columns(cw, &[pos_w.column(0).into(), pos_w.column(1).into()]),
                columns(cs, &[r * p.dc]),
            ];
            accumulate(&mut h, &pos, &(p.pre.delta_p + 0.5 * r * g0 * dt * dt), 1.0 / p.sigma_p_visual);
            let vel = [
                block(3 * p.i, -r),
                block(3 * p.j, r),
                columns(cw, &[vel_w.column(0).into(), vel_w.column(1).into()]),
            ];
            accumulate(&mut h, &vel, &(p.pre.delta_v + r * g0 * dt), 1.0 / p.sigma_v);
        }
        let Some(x) = h.solve().map(|s| s.x) else { return };
        let w = nalgebra::Vector2::new(x[cw], x[cw + 1]);
        *gravity_dir = (g0 + basis * w).normalize();
        if x[cs] > 0.0 {
            *log_scale = x[cs].ln();
        }
        for (k, v) in velocities.iter_mut().enumerate() {
            *v = Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
        }
    }
}

/// The unknowns of the joint refinement.
struct State {
    /// `R_wb` of each keyframe: the visual orientation corrected by the gyroscope and accelerometer.
    rotations: Vec<Rotation3<f64>>,
    velocities: Vec<Vector3<f64>>,
    /// Metric keyframe positions, reconstruction axes, m.
    positions: Vec<Vector3<f64>>,
    gravity_dir: Vector3<f64>,
    log_scale: f64,
    bias_gyro: Vector3<f64>,
    bias_accel: Vector3<f64>,
}

/// Gauss–Newton over all unknowns; returns the variance of the log-scale.
///
/// The metric keyframe positions are unknowns tied to the reconstruction by a prior of
/// [`AlignmentConfig::camera_position_sigma_m`], rather than fixed at `s·C`: treating the noisy
/// visual positions as exact would bias the scale low (errors in the regressor). The keyframe
/// orientations are unknowns too, tied to the visual ones by
/// [`AlignmentConfig::camera_rotation_sigma_rad`]: a reconstruction's slowly drifting tilt of a
/// tenth of a degree leaks gravity into the horizontal acceleration and biases the scale by
/// percents, while the gyroscope's relative rotations and the accelerometer's gravity direction
/// pin it down.
fn refine_jointly(
    pairs: &[Pair],
    centres: &[Vector3<f64>],
    visual_rotations: &[Rotation3<f64>],
    config: &AlignmentConfig,
    state: &mut State,
) -> f64 {
    let n = state.velocities.len();
    // Keyframe k's velocity at 9k, its position at 9k + 3, its rotation correction at 9k + 6;
    // then the globals.
    let (vel_of, pos_of, rot_of) = (|k: usize| 9 * k, |k: usize| 9 * k + 3, |k: usize| 9 * k + 6);
    let (cw, cs, cbg, cba) = (9 * n, 9 * n + 2, 9 * n + 3, 9 * n + 6);
    let dim = 9 * n + 9;
    let magnitude = config.gravity;
    let sigma_c_units = config.camera_position_sigma_m / state.log_scale.exp();
    let mut variance = f64::INFINITY;
    for _ in 0..8 {
        let basis = tangent_basis(&state.gravity_dir) * magnitude;
        let gvec = state.gravity_dir * magnitude;
        let s = state.log_scale.exp();
        let (bg, ba) = (state.bias_gyro, state.bias_accel);
        let mut h = NormalEquations::new(9 * n, 17, 9);
        let mut chi2 = 0.0;
        let mut rows = 0usize;
        for p in pairs {
            let (r_wi, r_wj) = (&state.rotations[p.i], &state.rotations[p.j]);
            let (r, dt) = (r_wi.inverse().into_inner(), p.pre.dt);
            let r_ij = r_wi.inverse() * r_wj;
            // Rotation: Log(ΔR(bg)ᵀ·R_iᵀ·R_j) ≈ r0 − dr_dbg·δbg + φ_j − R_ijᵀ·φ_i.
            let res_r = (p.pre.delta_r_at(&bg).inverse() * r_ij).scaled_axis();
            let sigma_r = config.noise.gyro_density * dt.sqrt();
            let rot = [
                block(cbg, -p.pre.dr_dbg),
                block(rot_of(p.j), Matrix3::identity()),
                block(rot_of(p.i), -r_ij.inverse().into_inner()),
            ];
            accumulate(&mut h, &rot, &-res_r, 1.0 / sigma_r);
            // Velocity and position residuals R_iᵀ·x − Δ, with R_i = R̂_i·Exp(φ_i): ∂/∂φ_i = [R̂_iᵀ·x]×.
            let x_v = state.velocities[p.j] - state.velocities[p.i] - gvec * dt;
            let res_v = r * x_v - p.pre.delta_v_at(&bg, &ba);
            let gw_v = -r * basis * dt;
            let vel = [
                block(vel_of(p.i), -r),
                block(vel_of(p.j), r),
                block(rot_of(p.i), hat(&(r * x_v))),
                block(cbg, -p.pre.dv_dbg),
                block(cba, -p.pre.dv_dba),
                columns(cw, &[gw_v.column(0).into(), gw_v.column(1).into()]),
            ];
            accumulate(&mut h, &vel, &-res_v, 1.0 / p.sigma_v);
            let x_p = state.positions[p.j]
                - state.positions[p.i]
                - state.velocities[p.i] * dt
                - 0.5 * gvec * dt * dt;
            let res_p = r * x_p - p.pre.delta_p_at(&bg, &ba);
            let gw_p = -0.5 * r * basis * dt * dt;
            let pos = [
                block(pos_of(p.i), -r),
                block(pos_of(p.j), r),
                block(vel_of(p.i), -r * dt),
                block(rot_of(p.i), hat(&(r * x_p))),
                block(cbg, -p.pre.dp_dbg),
                block(cba, -p.pre.dp_dba),
                columns(cw, &[gw_p.column(0).into(), gw_p.column(1).into()]),
            ];
            accumulate(&mut h, &pos, &-res_p, 1.0 / p.sigma_p);
            chi2 += (res_r / sigma_r).norm_squared()
                + (res_v / p.sigma_v).norm_squared()
                + (res_p / p.sigma_p).norm_squared();
            rows += 9;
        }
        // The visual noise lives in reconstruction units: compare p/s with C, weighted by the
        // position σ in those units at the entry scale (a weight that moved with s would pull
        // the scale towards zero, where scaled noise costs least).
        for (k, c) in centres.iter().enumerate() {
            let res = state.positions[k] / s - c;
            let terms = [block(pos_of(k), Matrix3::identity() / s), columns(cs, &[-state.positions[k] / s])];
            accumulate(&mut h, &terms, &-res, 1.0 / sigma_c_units);
            chi2 += (res / sigma_c_units).norm_squared();
            rows += 3;
        }
        for (k, visual) in visual_rotations.iter().enumerate() {
            let res = (visual.inverse() * state.rotations[k]).scaled_axis();
            accumulate(
                &mut h,
                &[block(rot_of(k), Matrix3::identity())],
                &-res,
                1.0 / config.camera_rotation_sigma_rad,
            );
            chi2 += (res / config.camera_rotation_sigma_rad).norm_squared();
            rows += 3;
        }
        // Bias priors around zero.
        let nz = &config.noise;
        accumulate(&mut h, &[block(cbg, Matrix3::identity())], &-bg, 1.0 / nz.gyro_bias_prior);
        accumulate(&mut h, &[block(cba, Matrix3::identity())], &-ba, 1.0 / nz.accel_bias_prior);
        let Some(solution) = h.solve() else { break };
        let dx = solution.x;
        let dof = rows.saturating_sub(dim).max(1) as f64;
        variance = solution.global_covariance[(cs - 9 * n, cs - 9 * n)] * (chi2 / dof).max(1.0);
        for k in 0..n {
            state.velocities[k] += dx.fixed_rows::<3>(vel_of(k)).into_owned();
            state.positions[k] += dx.fixed_rows::<3>(pos_of(k)).into_owned();
            state.rotations[k] *= Rotation3::from_scaled_axis(dx.fixed_rows::<3>(rot_of(k)).into_owned());
        }
        let w = nalgebra::Vector2::new(dx[cw], dx[cw + 1]);
        state.gravity_dir = (gvec + basis * w).normalize();
        state.log_scale += dx[cs];
        state.bias_gyro += Vector3::new(dx[cbg], dx[cbg + 1], dx[cbg + 2]);
        state.bias_accel += Vector3::new(dx[cba], dx[cba + 1], dx[cba + 2]);
        if dx.norm() < 1e-10 {
            break;
        }
    }
    variance
}
