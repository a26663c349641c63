//! Sanity checks of an IMU log before it is trusted: rate, gaps, units, spikes, saturation and
//! overlap with the video. [`check`] describes a log; [`validate`] and [`check_overlap`] refuse
//! one whose numbers cannot be in the units the format promises, naming the likely cause.

use std::path::Path;

use nalgebra::Vector3;
use serde::Serialize;

use crate::{ImuLog, ImuLogError};

/// Fewest samples a usable log has (half a second at 100 Hz).
pub const MIN_SAMPLES: usize = 50;
/// Sampling rates of real IMUs, Hz.
pub const RATE_RANGE_HZ: (f64, f64) = (20.0, 5000.0);
/// A 99th-percentile gyroscope magnitude above this (rad/s, ≈ 570°/s) is not a hand-held walk.
pub const MAX_GYRO_P99: f64 = 10.0;
/// Readings beyond these on any axis are beyond any phone sensor: rad/s and m/s² (≈ 100 g).
pub const SPIKE_LIMITS: (f64, f64) = (100.0, 1000.0);
/// The accelerometer's median magnitude must lie here, m/s² (gravity ± hand motion).
pub const ACCEL_MEDIAN_RANGE: (f64, f64) = (7.0, 13.0);
/// Logs whose clock starts after this many seconds are on an absolute (Unix) clock.
pub const ABSOLUTE_CLOCK_S: f64 = 1e8;

/// Why a log's numbers cannot be in seconds, rad/s and m/s², or cannot belong to the video.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Implausible {
    /// Too few samples for any estimate.
    #[error("only {samples} samples over {span_s:.3} s; a usable log has at least {MIN_SAMPLES} samples and covers the whole video")]
    TooFewSamples {
        /// Samples in the log.
        samples: usize,
        /// Its time span, s.
        span_s: f64,
    },
    /// The median rate is outside real IMUs' range; `cause` names the likely time unit.
    #[error("median sampling rate {rate_hz:.3e} Hz is outside the {}–{} Hz of IMUs: {cause}", RATE_RANGE_HZ.0, RATE_RANGE_HZ.1)]
    Rate {
        /// The median rate, Hz.
        rate_hz: f64,
        /// The likely cause and what to do.
        cause: &'static str,
    },
    /// A reading far beyond any sensor's range, or not finite.
    #[error(
        "{sensor} axis reads {value:.3e} at t = {t:.6} s, beyond any phone sensor; remove or fix that row"
    )]
    Spike {
        /// `gyroscope` or `accelerometer`.
        sensor: &'static str,
        /// The largest absolute axis value (rad/s or m/s²).
        value: f64,
        /// Its time, s.
        t: f64,
    },
    /// The gyroscope is too fast for a hand-held phone: degrees per second.
    #[error("gyroscope 99th-percentile magnitude is {p99:.1}, above {MAX_GYRO_P99} rad/s: the gyroscope looks like it is in deg/s, not rad/s; multiply gx, gy, gz by π/180")]
    GyroInDegrees {
        /// 99th-percentile gyroscope magnitude.
        p99: f64,
    },
    /// The accelerometer reads about 1: g instead of m/s².
    #[error("accelerometer median magnitude is {median:.2}: the log looks like it is in g, not m/s²; multiply ax, ay, az by 9.81")]
    AccelInG {
        /// Median accelerometer magnitude.
        median: f64,
    },
    /// The accelerometer's median is far from gravity.
    #[error("accelerometer median magnitude is {median:.2} m/s², far from gravity's 9.81: is gravity removed (a 'linear acceleration' export) or are the units wrong? export the raw accelerometer in m/s²")]
    AccelNotGravity {
        /// Median accelerometer magnitude, m/s².
        median: f64,
    },
    /// The log's time range misses the video's.
    #[error("the log covers {:.3}–{:.3} s but the video's frames are at {:.3}–{:.3} s{}; pass the log of this recording, or frames.csv (--frames) with the frames' times on the IMU clock", log.0, log.1, video.0, video.1, if *frames_on_imu_clock { " on the IMU clock (frames.csv)" } else { "" })]
    NoOverlap {
        /// The log's first and last time, s.
        log: (f64, f64),
        /// The first and last frame time, s.
        video: (f64, f64),
        /// Whether the frame times are on the IMU clock (from `frames.csv`).
        frames_on_imu_clock: bool,
    },
}

/// The likely cause of a median rate outside [`RATE_RANGE_HZ`].
fn rate_cause(rate_hz: f64) -> &'static str {
    const CAUSES: [(f64, &str); 4] = [
        (1e3, "the times look like milliseconds, not seconds; divide t by 1000"),
        (1e6, "the times look like microseconds, not seconds; divide t by 1e6"),
        (1e9, "the times look like nanoseconds, not seconds; divide t by 1e9 (or use the EuRoC header `#timestamp [ns],…`)"),
        (1e-9, "the times look like seconds where the header promises nanoseconds; write integer nanoseconds or use the header `t,gx,gy,gz,ax,ay,az` (seconds)"),
    ];
    let in_range = |r: f64| (RATE_RANGE_HZ.0..=RATE_RANGE_HZ.1).contains(&r);
    CAUSES
        .iter()
        .find(|(factor, _)| in_range(rate_hz * factor))
        .map_or("check that the time column is in seconds and the rows are samples of one sensor", |c| c.1)
}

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
    /// Problems that leave the log usable, one sentence each.
    pub warnings: Vec<String>,
}

/// Median of a slice (sorted in place); NaN when empty.
fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

/// Describes a log: rate, gaps, magnitudes, and warnings about gaps and saturation.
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
    let gyro_p99_norm = gyro.get((gyro.len() * 99) / 100).copied().unwrap_or(f64::NAN);

    let mut warnings = Vec::new();
    if gaps > 0 {
        warnings.push(format!(
            "{gaps} gaps longer than 3 sample intervals (longest {:.3} s); motion there is interpolated",
            max_gap_s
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
    let span = |i: Option<&crate::ImuSample>| i.map_or(f64::NAN, |m| m.t);
    LogCheck {
        samples: s.len(),
        span_s: [span(s.first()), span(s.last())],
        rate_hz: 1.0 / dt,
        max_gap_s,
        gaps,
        accel_median_norm,
        gyro_p99_norm,
        warnings,
    }
}

/// Checks a log and refuses it when its numbers cannot be seconds, rad/s and m/s²: too few
/// samples, an implausible rate (times in ms, µs or ns), a reading beyond any sensor (or not
/// finite), a gyroscope in deg/s, an accelerometer in g or without gravity.
pub fn validate(log: &ImuLog) -> Result<LogCheck, Implausible> {
    let c = check(log);
    let span_s = c.span_s[1] - c.span_s[0];
    if c.samples < MIN_SAMPLES {
        return Err(Implausible::TooFewSamples { samples: c.samples, span_s });
    }
    if !(RATE_RANGE_HZ.0..=RATE_RANGE_HZ.1).contains(&c.rate_hz) {
        return Err(Implausible::Rate { rate_hz: c.rate_hz, cause: rate_cause(c.rate_hz) });
    }
    for m in &log.samples {
        for (sensor, value, limit) in [
            ("gyroscope", largest_axis(&m.gyro), SPIKE_LIMITS.0),
            ("accelerometer", largest_axis(&m.accel), SPIKE_LIMITS.1),
        ] {
            if value.is_nan() || value > limit {
                return Err(Implausible::Spike { sensor, value, t: m.t });
            }
        }
    }
    if c.gyro_p99_norm > MAX_GYRO_P99 {
        return Err(Implausible::GyroInDegrees { p99: c.gyro_p99_norm });
    }
    if (c.accel_median_norm - 1.0).abs() < 0.2 {
        return Err(Implausible::AccelInG { median: c.accel_median_norm });
    }
    if !(ACCEL_MEDIAN_RANGE.0..=ACCEL_MEDIAN_RANGE.1).contains(&c.accel_median_norm) {
        return Err(Implausible::AccelNotGravity { median: c.accel_median_norm });
    }
    Ok(c)
}

/// Refuses a log whose time range misses the video's frames `video` (first, last time, s).
/// With the frames on the IMU clock (`frames.csv`) the log must cover at least half the video;
/// otherwise, on a clock that starts near zero like the video container's, the two ranges must
/// overlap (a log on an absolute clock, after [`ABSOLUTE_CLOCK_S`], may be anywhere: the offset is
/// estimated).
pub fn check_overlap(log: &ImuLog, video: (f64, f64), frames_on_imu_clock: bool) -> Result<(), Implausible> {
    let (l0, l1) = log.time_span();
    let overlap = l1.min(video.1) - l0.max(video.0);
    let fine = if frames_on_imu_clock {
        overlap >= 0.5 * (video.1 - video.0)
    } else {
        l0 > ABSOLUTE_CLOCK_S || overlap >= 0.0
    };
    if fine {
        Ok(())
    } else {
        Err(Implausible::NoOverlap { log: (l0, l1), video, frames_on_imu_clock })
    }
}

/// Reads a log and refuses it when [`validate`] finds it implausible; returns it with its check.
pub fn read_checked(path: &Path) -> Result<(ImuLog, LogCheck), ImuLogError> {
    let log = ImuLog::read(path)?;
    let check =
        validate(&log).map_err(|problem| ImuLogError::Implausible { path: path.to_owned(), problem })?;
    Ok((log, check))
}

/// The largest absolute axis value; NaN when any axis is NaN.
fn largest_axis(v: &Vector3<f64>) -> f64 {
    v.iter().map(|x| x.abs()).fold(0.0, |m, x| if x.is_nan() || x > m { x } else { m })
}

fn gyro_axes(log: &ImuLog) -> Vec<f64> {
    log.samples.iter().flat_map(|m| [m.gyro.x, m.gyro.y, m.gyro.z]).collect()
}

fn accel_axes(log: &ImuLog) -> Vec<f64> {
    log.samples.iter().flat_map(|m| [m.accel.x, m.accel.y, m.accel.z]).collect()
}

#[cfg(test)]
mod tests {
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

    fn clean() -> ImuLog {
        log_of(1000, 0.01, Vector3::new(0.1, 0.0, 0.0), Vector3::new(0.0, 9.81, 0.0))
    }

    #[test]
    fn a_clean_log_has_no_warnings_and_passes() {
        let c = validate(&clean()).unwrap();
        assert!((c.rate_hz - 100.0).abs() < 1e-6);
        assert_eq!(c.gaps, 0);
        assert!(c.warnings.is_empty(), "{:?}", c.warnings);
        assert_eq!(check_overlap(&clean(), (0.5, 9.0), true), Ok(()));
    }

    #[test]
    fn names_gaps_and_saturation() {
        let mut log = clean();
        for s in &mut log.samples[100..120] {
            s.accel.y = 78.4; // a ±8 g accelerometer clipping
        }
        let w = validate(&log).unwrap().warnings;
        assert!(w.iter().any(|w| w.contains("accelerometer sits at ±78.400")), "{w:?}");
        let mut log = clean();
        for s in &mut log.samples[500..] {
            s.t += 0.5;
        }
        let c = validate(&log).unwrap();
        assert_eq!(c.gaps, 1);
        assert!((c.max_gap_s - 0.51).abs() < 1e-9);
    }

    /// The clean log with every sample changed by `f`.
    fn altered(f: impl Fn(&mut ImuSample)) -> ImuLog {
        let mut log = clean();
        log.samples.iter_mut().for_each(f);
        log
    }

    #[test]
    fn refuses_wrong_units_with_the_likely_cause() {
        let cases: [(ImuLog, &str); 8] = [
            (altered(|s| s.t *= 1000.0), "milliseconds"),
            (altered(|s| s.t *= 1e9), "nanoseconds, not seconds"),
            (altered(|s| s.t *= 1e-9), "header promises nanoseconds"),
            (altered(|s| s.gyro = (s.gyro + Vector3::new(0.2, 0.0, 0.0)).map(f64::to_degrees)), "deg/s"),
            (altered(|s| s.accel /= 9.81), "in g"),
            (altered(|s| s.accel -= Vector3::new(0.0, 9.81, 0.0)), "gravity removed"),
            (
                ImuLog { samples: clean().samples[..2].to_vec(), format: LogFormat::Markerless },
                "only 2 samples",
            ),
            (
                {
                    let mut log = clean();
                    log.samples[400].accel.x = 1e300;
                    log
                },
                "accelerometer axis reads 1.000e300 at t = 4.000000 s",
            ),
        ];
        for (log, expected) in cases {
            let err = validate(&log).unwrap_err().to_string();
            assert!(err.contains(expected), "{expected}: {err}");
        }
        let mut nan = clean();
        nan.samples[3].gyro.y = f64::NAN;
        assert!(matches!(validate(&nan), Err(Implausible::Spike { sensor: "gyroscope", .. })));
    }

    #[test]
    fn refuses_a_log_beside_the_video() {
        let log = clean(); // 0–9.99 s
        let shifted = altered(|s| s.t += 10000.0);
        assert_eq!(check_overlap(&log, (0.7, 9.0), false), Ok(()));
        let err = check_overlap(&shifted, (0.0, 9.0), false).unwrap_err().to_string();
        assert!(
            err.contains("the log covers 10000.000–10009.990 s but the video's frames are at 0.000–9.000 s"),
            "{err}"
        );
        // On a Unix clock the offset is for the estimator to find; on the IMU clock it is zero.
        let unix = altered(|s| s.t += 1.7e9);
        assert_eq!(check_overlap(&unix, (0.0, 9.0), false), Ok(()));
        assert!(check_overlap(&log, (8.0, 20.0), true).is_err());
    }
}
