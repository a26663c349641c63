//! Sanity checks of an IMU log before it is trusted: rate, gaps, units and saturation.

use serde::Serialize;

use crate::ImuLog;

/// What a log looks like and what may be wrong with it.
#[derive(Clone, Debug, Serialize)]
pub struct LogCheck {
    /// Number of samples.
    pub samples: usize,
    /// First and last sample time, s.
    pub span_s: [f64; 2],
    /// Median sampling rate, Hz.
    pub rate_hz: f64,
    /// Longest interval between consecutive samples, s.
    pub max_gap_s: f64,
    /// Intervals longer than three median intervals.
    pub gaps: usize,
    /// Median accelerometer magnitude, m/s² (≈ 9.81 for a phone in hand).
    pub accel_median_norm: f64,
    /// 99th-percentile gyroscope magnitude, rad/s.
    pub gyro_p99_norm: f64,
    /// Problems found, one sentence each.
    pub warnings: Vec<String>,
}

/// Median of a non-empty slice (sorted in place).
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Checks a log's rate, gaps, units and saturation.
pub fn check(log: &ImuLog) -> LogCheck {
    let s = &log.samples;
    let mut dts: Vec<f64> = s.windows(2).map(|w| w[1].t - w[0].t).collect();
    let max_gap_s = dts.iter().copied().fold(0.0, f64::max);
    let dt = median(&mut dts);
    let gaps = dts.iter().filter(|&&d| d > 3.0 * dt).count();
    let mut accel: Vec<f64> = s.iter().map(|m| m.accel.norm()).collect();
    let accel_median_norm = median(&mut accel);
    let mut gyro: Vec<f64> = s.iter().map(|m| m.gyro.norm()).collect();
    gyro.sort_by(f64::total_cmp);
    let gyro_p99_norm = gyro[(gyro.len() * 99) / 100];

    let mut warnings = Vec::new();
    if gaps > 0 {
        warnings.push(format!(
            "{gaps} gaps longer than 3 sample intervals (longest {:.3} s); motion there is interpolated",
            max_gap_s
        ));
    }
    if (accel_median_norm - 1.0).abs() < 0.2 {
        warnings.push(format!(
            "accelerometer magnitude is {accel_median_norm:.2}: the log looks like it is in g, not m/s²; multiply by 9.81"
        ));
    } else if !(7.0..=13.0).contains(&accel_median_norm) {
        warnings.push(format!(
            "accelerometer median magnitude is {accel_median_norm:.2} m/s², far from gravity's 9.81: \
             is gravity removed (a 'linear acceleration' export) or are the units wrong?"
        ));
    }
    if gyro_p99_norm > 20.0 {
        warnings.push(format!(
            "gyroscope reaches {gyro_p99_norm:.1} (99th percentile): the log looks like it is in deg/s, not rad/s; multiply by π/180"
        ));
    }
    // A saturated axis sits at its extreme value for many samples in a row.
    for (name, values) in [("gyroscope", gyro_axes(log)), ("accelerometer", accel_axes(log))] {
        let peak = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let at_peak =
            values.iter().filter(|v| peak > 0.0 && (v.abs() - peak).abs() < 1e-9 * peak.max(1.0)).count();
        if at_peak >= 5 && at_peak * 1000 >= values.len() {
            warnings.push(format!("{name} sits at ±{peak:.3} in {at_peak} samples: it saturates there"));
        }
    }
    LogCheck {
        samples: s.len(),
        span_s: [s[0].t, s[s.len() - 1].t],
        rate_hz: 1.0 / dt,
        max_gap_s,
        gaps,
        accel_median_norm,
        gyro_p99_norm,
        warnings,
    }
}

fn gyro_axes(log: &ImuLog) -> Vec<f64> {
    log.samples.iter().flat_map(|m| [m.gyro.x, m.gyro.y, m.gyro.z]).collect()
}

fn accel_axes(log: &ImuLog) -> Vec<f64> {
    log.samples.iter().flat_map(|m| [m.accel.x, m.accel.y, m.accel.z]).collect()
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::{ImuSample, LogFormat};

    /// A log whose readings wobble around `gyro` and `accel` like a hand-held phone's.
    fn log_of(n: usize, dt: f64, gyro: Vector3<f64>, accel: Vector3<f64>) -> ImuLog {
        let wobble = |i: usize| Vector3::new((i as f64 * 0.37).sin(), (i as f64 * 0.21).cos(), 0.5) * 0.01;
        let samples = (0..n)
            .map(|i| ImuSample { t: i as f64 * dt, gyro: gyro + wobble(i), accel: accel + wobble(i) })
            .collect();
        ImuLog { samples, format: LogFormat::Markerless }
    }

    #[test]
    fn a_clean_log_has_no_warnings() {
        let c = check(&log_of(1000, 0.01, Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 9.81, 0.0)));
        assert!((c.rate_hz - 100.0).abs() < 1e-6);
        assert_eq!(c.gaps, 0);
        assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    }

    #[test]
    fn names_wrong_units_gaps_and_saturation() {
        let c = check(&log_of(1000, 0.01, Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0)));
        assert!(c.warnings.iter().any(|w| w.contains("in g")), "{:?}", c.warnings);
        let mut log = log_of(1000, 0.01, Vector3::new(45.0, 0.0, 0.0), Vector3::new(0.0, 9.8, 0.0));
        assert!(check(&log).warnings.iter().any(|w| w.contains("deg/s")));
        for s in &mut log.samples[100..120] {
            s.accel.y = 78.4; // a ±8 g accelerometer clipping
        }
        assert!(
            check(&log).warnings.iter().any(|w| w.contains("accelerometer sits at ±78.400")),
            "{:?}",
            check(&log).warnings
        );
        let mut log = log_of(1000, 0.01, Vector3::zeros(), Vector3::new(0.0, 9.8, 0.1));
        for s in &mut log.samples[500..] {
            s.t += 0.5;
        }
        let c = check(&log);
        assert_eq!(c.gaps, 1);
        assert!((c.max_gap_s - 0.51).abs() < 1e-9);
    }
}
