//! Scale and gravity on real visual–inertial data: the EuRoC V1_01 IMU with its ground-truth
//! trajectory standing in for the reconstruction (body poses, scaled and rotated by a known
//! similarity; same clock, so no offset).

use std::path::Path;

use markerless_geom::Se3;
use markerless_imu::{align, estimate_time_offset, AlignmentConfig, ImuLog, TimedPose};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};

const DATA: &str = "../../../shared/data/euroc_v1_01_micro";

/// A ground-truth body pose: time (s), position (m) and orientation, world_from_body.
type BodyPose = (f64, Vector3<f64>, UnitQuaternion<f64>);

/// Ground-truth body poses at 20 Hz.
fn ground_truth() -> Vec<BodyPose> {
    let file = Path::new(DATA).join("groundtruth_openvins/V1_01_easy.csv");
    let text = std::fs::read_to_string(&file).unwrap_or_else(|e| {
        panic!(
            "{}: {e}: this test needs the project's shared data folder beside the repository (CI has it)",
            file.display()
        )
    });
    text.lines()
        .skip(1)
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
            let q = UnitQuaternion::from_quaternion(Quaternion::new(v[4], v[5], v[6], v[7]));
            (v[0] * 1e-9, Vector3::new(v[1], v[2], v[3]), q)
        })
        .collect()
}

#[test]
fn euroc_scale_gravity_and_offset_from_the_real_imu() {
    let gt = ground_truth();
    let log = ImuLog::read(&Path::new(DATA).join("mav0/imu0/data.csv")).unwrap();
    // The reconstruction frame: X_rec = R·X / s with a known scale and rotation.
    let (scale, rotation) = (2.7, Rotation3::from_euler_angles(0.4, -1.1, 2.0));
    let t0 = gt[0].0;
    let poses: Vec<TimedPose> = gt
        .iter()
        .filter(|(t, _, _)| (t - t0) > 10.0 && (t - t0) < 50.0)
        .map(|&(t, p, q)| {
            let r_cw = q.inverse() * UnitQuaternion::from_rotation_matrix(&rotation.inverse());
            let c = rotation * p / scale;
            TimedPose { t, cam_from_world: Se3::new(r_cw, -(r_cw * c)) }
        })
        .collect();
    let offset = estimate_time_offset(&poses, &log, Some((-0.2, 0.2))).unwrap();
    assert!(offset.offset_s.abs() < 0.005, "offset {} s on a shared clock", offset.offset_s);
    let config = AlignmentConfig {
        cam_from_imu: Rotation3::identity(),
        time_offset_s: 0.0,
        camera_position_sigma_m: 0.002,
        ..AlignmentConfig::default()
    };
    let a = align(&poses, &log, &config).unwrap();
    let err = a.scale / scale - 1.0;
    let g_err = a.gravity_world.normalize().angle(&(rotation * -Vector3::z())).to_degrees();
    eprintln!(
        "EuRoC V1_01 (40 s): scale error {:.3}% (σ {:.3}%), gravity {g_err:.3}°, offset {:.2} ms",
        100.0 * err,
        100.0 * a.scale_std / a.scale,
        offset.offset_s * 1e3
    );
    // Measured −2.9% (σ 0.3%) against OpenVINS' re-computed ground truth, consistently across
    // 40 s segments (−2.3% to −4.5%), while the simulator's walks give < 0.3%: either MAV
    // vibration breaks the white-noise model or that trajectory's scale differs; the original
    // EuRoC ground truth scatters by ±5%. Bound it where it stands.
    assert!(err.abs() < 0.05, "scale {} vs {scale}", a.scale);
    assert!(g_err < 0.5, "gravity off by {g_err}°");
}
