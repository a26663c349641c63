//! Time offset, scale and gravity recovered from simulated walks with known answers.

use markerless_geom::Se3;
use markerless_imu::{
    align, estimate_cam_from_imu, estimate_time_offset, refine_time_offset, AlignmentConfig, ImuLog,
    ImuSample, LogFormat, TimedPose,
};
use markerless_sim::imu::{self as sim_imu, ImuModel};
use markerless_sim::walk::Walk;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// An up-to-scale "reconstruction" of a simulated walk: the true poses seen in a world frame
/// rotated, shifted and scaled by a known similarity, with pose noise like a good SfM's.
struct Case {
    poses: Vec<TimedPose>,
    log: ImuLog,
    /// Metres per reconstruction unit.
    scale: f64,
    /// Reconstruction world from metric world.
    rotation: Rotation3<f64>,
    offset: f64,
}

fn simulate(seed: u64, seconds: f64, position_noise_m: f64, rotation_noise_rad: f64) -> Case {
    simulate_drifting(seed, seconds, position_noise_m, rotation_noise_rad, 0.0)
}

/// [`simulate`], with the reconstruction's orientations also drifting smoothly by up to
/// `drift_rad` about each camera axis (periods 5–11 s), as a video reconstruction's do.
fn simulate_drifting(
    seed: u64,
    seconds: f64,
    position_noise_m: f64,
    rotation_noise_rad: f64,
    drift_rad: f64,
) -> Case {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (pile_radius, pile_height) = (rng.gen_range(1.5..3.0), rng.gen_range(1.0..2.0));
    let walk = Walk::random(&mut rng, [0.3, -0.2], pile_radius, pile_height, seconds);
    let offset = sim_imu::random_lead(&mut rng);
    let sim = sim_imu::simulate(&walk, &ImuModel::default(), offset, seconds + offset + 0.5, &mut rng);
    let log = ImuLog {
        samples: sim.samples.iter().map(|s| ImuSample { t: s.t, gyro: s.gyro, accel: s.accel }).collect(),
        format: LogFormat::Markerless,
    };
    let scale = rng.gen_range(0.2..5.0);
    let rotation = Rotation3::from_scaled_axis(Vector3::new(rng.gen(), rng.gen(), rng.gen()) * 2.0);
    let shift = Vector3::new(1.0, -2.0, 0.5);
    let pos = Normal::new(0.0, position_noise_m.max(1e-300)).unwrap();
    let rot = Normal::new(0.0, rotation_noise_rad.max(1e-300)).unwrap();
    let mut noise3 =
        |n: &Normal<f64>| Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng));
    let poses = (0..(seconds * 30.0) as usize)
        .step_by(3)
        .map(|frame| {
            let t = frame as f64 / 30.0;
            let truth = walk.state(t).cam_from_world;
            let centre = -(truth.rotation.inverse() * truth.translation.vector) + noise3(&pos);
            let tau = std::f64::consts::TAU * t;
            let drift = drift_rad
                * Vector3::new((tau / 7.0 + 1.0).sin(), (tau / 5.0 + 2.0).sin(), (tau / 11.0).sin());
            let r_cw = UnitQuaternion::from_scaled_axis(noise3(&rot) + drift) * truth.rotation;
            // Reconstruction frame: X_rec = rotation·X / scale + shift.
            let r_rec = r_cw * UnitQuaternion::from_rotation_matrix(&rotation.inverse());
            let c_rec = rotation * centre / scale + shift;
            TimedPose { t, cam_from_world: Se3::new(r_rec, -(r_rec * c_rec)) }
        })
        .collect();
    Case { poses, log, scale, rotation, offset }
}

#[test]
fn time_offset_is_found_to_two_milliseconds() {
    for seed in 1..=3 {
        let case = simulate(seed, 12.0, 0.002, 2e-4);
        let found = estimate_time_offset(&case.poses, &case.log, None).unwrap();
        let err = (found.offset_s - case.offset).abs();
        assert!(err < 0.002, "seed {seed}: offset {} vs {} ({} ms)", found.offset_s, case.offset, err * 1e3);
    }
}

#[test]
fn the_offset_refined_with_the_camera_imu_rotation_is_found_to_half_a_millisecond() {
    for seed in 1..=3 {
        let case = simulate(seed, 12.0, 0.002, 2e-4);
        let coarse = estimate_time_offset(&case.poses, &case.log, None).unwrap();
        let cam_from_imu = estimate_cam_from_imu(&case.poses, &case.log, coarse.offset_s, 0.2).unwrap();
        let fine = refine_time_offset(&case.poses, &case.log, &cam_from_imu, coarse.offset_s, 0.02).unwrap();
        let (e_coarse, e_fine) = ((coarse.offset_s - case.offset) * 1e3, (fine.offset_s - case.offset) * 1e3);
        eprintln!("seed {seed}: turn-angle offset error {e_coarse:+.3} ms, refined {e_fine:+.3} ms");
        assert!(e_fine.abs() < 0.5, "seed {seed}: refined offset error {e_fine} ms");
    }
}

#[test]
fn scale_and_gravity_are_recovered_on_five_walks() {
    for seed in 1..=5 {
        let case = simulate(seed, 20.0, 0.001, 1e-4);
        let config = AlignmentConfig { time_offset_s: case.offset, ..AlignmentConfig::default() };
        let a = align(&case.poses, &case.log, &config).unwrap();
        let scale_err = (a.scale / case.scale - 1.0).abs();
        // True gravity in reconstruction axes: the similarity's rotation applied to −z.
        let g_true = case.rotation * Vector3::new(0.0, 0.0, -1.0);
        let g_err = a.gravity_world.normalize().angle(&g_true).to_degrees();
        eprintln!(
            "seed {seed}: scale error {:.3}% (σ {:.3}%), gravity {g_err:.3}°",
            100.0 * scale_err,
            100.0 * a.scale_std / a.scale
        );
        assert!(scale_err < 0.01, "seed {seed}: scale {} vs {}", a.scale, case.scale);
        assert!(g_err < 0.2, "seed {seed}: gravity off by {g_err}°");
        assert!(scale_err < 4.0 * a.scale_std / a.scale + 1e-4, "seed {seed}: σ understates the error");
    }
}

#[test]
fn a_drifting_reconstruction_orientation_does_not_bias_the_scale() {
    for seed in 1..=3 {
        let case = simulate_drifting(seed, 20.0, 0.001, 1e-4, 0.25f64.to_radians());
        let scale_err = |config: AlignmentConfig| {
            let a = align(&case.poses, &case.log, &config).unwrap();
            (a.scale / case.scale - 1.0).abs()
        };
        let free = scale_err(AlignmentConfig { time_offset_s: case.offset, ..AlignmentConfig::default() });
        // Orientations held at the visual ones: the drift's gravity leak biases the scale.
        let held = scale_err(AlignmentConfig {
            time_offset_s: case.offset,
            camera_rotation_sigma_rad: 1e-5,
            ..AlignmentConfig::default()
        });
        eprintln!("seed {seed}: scale error {:.3}% (orientations held: {:.3}%)", 100.0 * free, 100.0 * held);
        assert!(free < 0.01, "seed {seed}: scale error {}%", 100.0 * free);
        assert!(held > free, "seed {seed}: holding the drifting orientations should hurt");
    }
}

#[test]
fn a_still_phone_is_refused() {
    let mut case = simulate(7, 8.0, 0.0, 0.0);
    // Freeze every pose at the first one and make the IMU read gravity only.
    let first = case.poses[0].cam_from_world;
    for p in &mut case.poses {
        p.cam_from_world = first;
    }
    let up_in_imu = sim_imu::r_cam_imu().transpose() * (first.rotation * Vector3::new(0.0, 0.0, 9.81));
    for s in &mut case.log.samples {
        s.gyro = Vector3::zeros();
        s.accel = up_in_imu;
    }
    let config = AlignmentConfig { time_offset_s: case.offset, ..AlignmentConfig::default() };
    let err = align(&case.poses, &case.log, &config).unwrap_err().to_string();
    assert!(err.contains("not observable"), "{err}");
}

#[test]
fn the_published_baseline_is_much_worse_than_the_default() {
    use markerless_imu::{integrate_scale, RatioEstimate};
    let mut worst = 0.0f64;
    for seed in 1..=3 {
        let case = simulate(seed, 20.0, 0.001, 1e-4);
        // Published: still first second, the first 100 keyframes (here every 3rd frame at 30 fps).
        let s =
            integrate_scale(&case.poses, &case.log, case.offset, 0.8, 100, RatioEstimate::MeanRatio).unwrap();
        let ls = integrate_scale(&case.poses, &case.log, case.offset, 0.8, 100, RatioEstimate::LeastSquares)
            .unwrap();
        eprintln!(
            "seed {seed}: baseline scale error {:.1}% (least squares {:.1}%)",
            100.0 * (s / case.scale - 1.0),
            100.0 * (ls / case.scale - 1.0)
        );
        assert!(s.is_finite() && s > 0.0 && ls.is_finite());
        worst = worst.max((s / case.scale - 1.0).abs());
    }
    // The method drifts with the unmodelled accelerometer bias: errors of several percent at least.
    assert!(worst > 0.03, "baseline worst error {worst}");
}

#[test]
fn the_imu_to_camera_rotation_is_estimated_to_a_fifth_of_a_degree() {
    use markerless_geom::lie::rotation_distance;
    let case = simulate(11, 12.0, 0.001, 1e-4);
    let r = markerless_imu::estimate_cam_from_imu(&case.poses, &case.log, case.offset, 0.2).unwrap();
    let truth = Rotation3::from_matrix_unchecked(sim_imu::r_cam_imu());
    let err = rotation_distance(
        &UnitQuaternion::from_rotation_matrix(&r),
        &UnitQuaternion::from_rotation_matrix(&truth),
    );
    assert!(err.to_degrees() < 0.2, "off by {}°", err.to_degrees());
}

#[test]
fn the_scale_stage_estimates_offset_rotation_and_scale_together() {
    use markerless_imu::{estimate_scale, ImuToCamera, ScaleOptions};
    let case = simulate(21, 15.0, 0.001, 1e-4);
    let options = ScaleOptions { imu_to_camera: ImuToCamera::Estimate, ..ScaleOptions::default() };
    let m = estimate_scale(&case.poses, &case.log, &options).unwrap();
    assert!((m.time_offset_s - case.offset).abs() < 0.002);
    assert!((m.metres_per_unit / case.scale - 1.0).abs() < 0.01, "{} vs {}", m.metres_per_unit, case.scale);
    assert!(m.std.unwrap() > 0.0);
}
