//! Reading IMU logs into one in-memory form, whatever app or dataset wrote them.
//!
//! Formats read (detected from the header line):
//! - **markerless** (the contract of `DESIGN.md`): header `t,gx,gy,gz,ax,ay,az`; seconds, rad/s,
//!   m/s², sensor axes.
//! - **EuRoC/ASL** `imu0/data.csv`: header `#timestamp [ns],w_RS_S_x [rad s^-1],…,a_RS_S_z
//!   [m s^-2]`; integer nanoseconds.
//! - **Sensor Logger** (the Android/iOS app's CSV export): a folder, or either of its files
//!   `Gyroscope.csv` and `Accelerometer.csv`, each with header `time,seconds_elapsed,z,y,x`
//!   (`time` in integer nanoseconds). The accelerometer is resampled linearly onto the gyroscope's
//!   timestamps. (That app's `Accelerometer.csv` excludes gravity on some phones; use its
//!   `AccelerometerUncalibrated`/`TotalAcceleration` export then — see the error it gives.)

use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

/// One IMU reading in the sensor's own axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// Time in seconds on the IMU clock.
    pub t: f64,
    /// Angular rate, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force (acceleration minus gravity, as an accelerometer measures it), m/s².
    pub accel: Vector3<f64>,
}

/// Which writer produced a log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// `t,gx,gy,gz,ax,ay,az` in seconds, rad/s, m/s².
    Markerless,
    /// EuRoC/ASL `imu0/data.csv` with nanosecond timestamps.
    Euroc,
    /// The Sensor Logger app's `Gyroscope.csv` + `Accelerometer.csv`.
    SensorLogger,
}

impl fmt::Display for LogFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            LogFormat::Markerless => "markerless CSV",
            LogFormat::Euroc => "EuRoC imu0/data.csv",
            LogFormat::SensorLogger => "Sensor Logger export",
        })
    }
}

/// An IMU log could not be read; every variant names the file and, where it applies, the line.
#[derive(Debug, thiserror::Error)]
pub enum ImuLogError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read IMU log: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The header matches no known format.
    #[error(
        "{path}: unrecognised IMU log header {header:?}; expected `t,gx,gy,gz,ax,ay,az` \
         (seconds, rad/s, m/s²), an EuRoC imu0/data.csv, or a Sensor Logger Gyroscope.csv/Accelerometer.csv"
    )]
    UnknownHeader {
        /// The file.
        path: PathBuf,
        /// Its first line.
        header: String,
    },
    /// A data line is malformed.
    #[error("{path}:{line}: {what}")]
    BadLine {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong and with which column.
        what: String,
    },
    /// Timestamps do not strictly increase.
    #[error("{path}:{line}: time {t} s is not after the previous sample's {previous} s; IMU samples must be in strictly increasing time order")]
    NotIncreasing {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// This sample's time, s.
        t: f64,
        /// The previous sample's time, s.
        previous: f64,
    },
    /// Too few samples to use.
    #[error("{path}: only {count} IMU samples; at least 2 are needed")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Samples read.
        count: usize,
    },
    /// A Sensor Logger folder lacks one of its two files.
    #[error(
        "{path}: Sensor Logger export needs both Gyroscope.csv and Accelerometer.csv; {missing} is missing"
    )]
    MissingCompanion {
        /// The folder.
        path: PathBuf,
        /// The missing file's name.
        missing: &'static str,
    },
    /// The log reads, but its numbers cannot be in the format's units, or it misses the video.
    #[error("{path}: {problem}")]
    Implausible {
        /// The file.
        path: PathBuf,
        /// What is implausible and the likely cause.
        #[source]
        problem: crate::check::Implausible,
    },
    /// The gyroscope and accelerometer files do not overlap in time.
    #[error("{path}: the gyroscope and accelerometer logs do not overlap in time")]
    NoOverlap {
        /// The folder.
        path: PathBuf,
    },
}

/// A time-ordered IMU log.
#[derive(Clone, Debug)]
pub struct ImuLog {
    /// Samples in strictly increasing time.
    pub samples: Vec<ImuSample>,
    /// The format it was read from.
    pub format: LogFormat,
}

const MARKERLESS_COLUMNS: [&str; 7] = ["t", "gx", "gy", "gz", "ax", "ay", "az"];
const SENSOR_LOGGER_COLUMNS: [&str; 5] = ["time", "seconds_elapsed", "z", "y", "x"];

impl ImuLog {
    /// Reads a log file (or a Sensor Logger folder), detecting its format from the header.
    pub fn read(path: &Path) -> Result<ImuLog, ImuLogError> {
        if path.is_dir() {
            return read_sensor_logger(path);
        }
        Self::parse(path, &read_text(path)?)
    }

    /// Parses the text of the log file `path` (named in errors), detecting its format.
    pub fn parse(path: &Path, text: &str) -> Result<ImuLog, ImuLogError> {
        let header = text.lines().next().unwrap_or("").trim();
        let columns: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
        // Markerless and EuRoC logs share the column order and differ in the time unit.
        let (format, seconds_per_tick) = if columns == MARKERLESS_COLUMNS {
            (LogFormat::Markerless, 1.0)
        } else if columns.len() == 7 && columns[0].starts_with("#timestamp") && columns[1].starts_with("w_") {
            (LogFormat::Euroc, 1e-9)
        } else if columns == SENSOR_LOGGER_COLUMNS {
            return read_sensor_logger(path.parent().unwrap_or(Path::new(".")));
        } else {
            return Err(ImuLogError::UnknownHeader { path: path.to_owned(), header: header.to_owned() });
        };
        let samples = parse_rows(path, text, 7, |v| ImuSample {
            t: v[0] * seconds_per_tick,
            gyro: Vector3::new(v[1], v[2], v[3]),
            accel: Vector3::new(v[4], v[5], v[6]),
        })?;
        finish(path, samples, format)
    }

    /// Writes the log in the markerless CSV format.
    pub fn to_csv(&self) -> String {
        let mut s = String::from("t,gx,gy,gz,ax,ay,az\n");
        for m in &self.samples {
            s.push_str(&format!(
                "{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}\n",
                m.t, m.gyro.x, m.gyro.y, m.gyro.z, m.accel.x, m.accel.y, m.accel.z
            ));
        }
        s
    }

    /// Time of the first and last sample, s.
    pub fn time_span(&self) -> (f64, f64) {
        (self.samples[0].t, self.samples[self.samples.len() - 1].t)
    }
}

fn read_text(path: &Path) -> Result<String, ImuLogError> {
    std::fs::read_to_string(path).map_err(|source| ImuLogError::Io { path: path.to_owned(), source })
}

/// Parses every non-empty line after the header into `width` finite numbers and maps them.
fn parse_rows(
    path: &Path,
    text: &str,
    width: usize,
    make: impl Fn(&[f64]) -> ImuSample,
) -> Result<Vec<ImuSample>, ImuLogError> {
    let mut samples = Vec::new();
    let mut values = Vec::with_capacity(width);
    for (i, line) in text.lines().enumerate().skip(1) {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let bad = |what: String| ImuLogError::BadLine { path: path.to_owned(), line: i + 1, what };
        values.clear();
        for (col, field) in line.split(',').enumerate() {
            let field = field.trim();
            let v: f64 =
                field.parse().map_err(|_| bad(format!("column {} is {field:?}, not a number", col + 1)))?;
            if !v.is_finite() {
                return Err(bad(format!("column {} is {field}; values must be finite", col + 1)));
            }
            values.push(v);
        }
        if values.len() != width {
            return Err(bad(format!("{} columns, expected {width}", values.len())));
        }
        samples.push(make(&values));
        let n = samples.len();
        if n > 1 && samples[n - 1].t <= samples[n - 2].t {
            return Err(ImuLogError::NotIncreasing {
                path: path.to_owned(),
                line: i + 1,
                t: samples[n - 1].t,
                previous: samples[n - 2].t,
            });
        }
    }
    Ok(samples)
}

fn finish(path: &Path, samples: Vec<ImuSample>, format: LogFormat) -> Result<ImuLog, ImuLogError> {
    if samples.len() < 2 {
        return Err(ImuLogError::TooShort { path: path.to_owned(), count: samples.len() });
    }
    Ok(ImuLog { samples, format })
}

/// One Sensor Logger vector stream: times (s) and `[x, y, z]` values.
type Stream = Vec<(f64, Vector3<f64>)>;

fn read_sensor_logger_stream(path: &Path) -> Result<Stream, ImuLogError> {
    let text = read_text(path)?;
    let header = text.lines().next().unwrap_or("").trim();
    let columns: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    if columns != SENSOR_LOGGER_COLUMNS {
        return Err(ImuLogError::UnknownHeader { path: path.to_owned(), header: header.to_owned() });
    }
    // Columns are time (ns), seconds_elapsed, z, y, x.
    let samples = parse_rows(path, &text, 5, |v| ImuSample {
        t: v[0] * 1e-9,
        gyro: Vector3::new(v[4], v[3], v[2]),
        accel: Vector3::zeros(),
    })?;
    Ok(samples.into_iter().map(|s| (s.t, s.gyro)).collect())
}

fn read_sensor_logger(dir: &Path) -> Result<ImuLog, ImuLogError> {
    let gyro_path = dir.join("Gyroscope.csv");
    let accel_path = dir.join("Accelerometer.csv");
    for (p, name) in [(&gyro_path, "Gyroscope.csv"), (&accel_path, "Accelerometer.csv")] {
        if !p.is_file() {
            return Err(ImuLogError::MissingCompanion { path: dir.to_owned(), missing: name });
        }
    }
    let gyro = read_sensor_logger_stream(&gyro_path)?;
    let accel = read_sensor_logger_stream(&accel_path)?;
    let mut samples = Vec::with_capacity(gyro.len());
    let mut j = 0;
    for &(t, w) in &gyro {
        while j + 1 < accel.len() && accel[j + 1].0 < t {
            j += 1;
        }
        if j + 1 >= accel.len() || accel[j].0 > t {
            continue; // outside the accelerometer's span
        }
        let (t0, a0) = accel[j];
        let (t1, a1) = accel[j + 1];
        let u = (t - t0) / (t1 - t0);
        samples.push(ImuSample { t, gyro: w, accel: a0 + (a1 - a0) * u });
    }
    if samples.is_empty() {
        return Err(ImuLogError::NoOverlap { path: dir.to_owned() });
    }
    finish(dir, samples, LogFormat::SensorLogger)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<ImuLog, ImuLogError> {
        ImuLog::parse(Path::new("imu.csv"), text)
    }

    #[test]
    fn reads_the_contract_format() {
        let log = parse("t,gx,gy,gz,ax,ay,az\n0.0,0.1,0.2,0.3,1,2,9.81\n0.01,0,0,0,0,0,9.8\n").unwrap();
        assert_eq!(log.samples.len(), 2);
        assert_eq!(log.samples[0].gyro, Vector3::new(0.1, 0.2, 0.3));
        assert_eq!(log.samples[0].accel.z, 9.81);
        assert_eq!(log.time_span(), (0.0, 0.01));
        let again = parse(&log.to_csv()).unwrap();
        assert_eq!(again.samples, log.samples);
    }

    #[test]
    fn bad_input_names_line_and_reason() {
        let cases = [
            ("t,gx,gy,gz,ax,ay\n", "unrecognised IMU log header"),
            ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0\n", "imu.csv:2: 6 columns"),
            ("t,gx,gy,gz,ax,ay,az\n0,0,0,x,0,0,0\n", "imu.csv:2: column 4 is \"x\""),
            ("t,gx,gy,gz,ax,ay,az\n0,0,0,NaN,0,0,0\n", "column 4 is NaN"),
            ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,0\n0,0,0,0,0,0,0\n", "imu.csv:3: time 0 s is not after"),
            ("t,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,0\n0.5,0,0,0,0,0,0\n", "not after"),
            ("t,gx,gy,gz,ax,ay,az\n1,0,0,0,0,0,0\n", "only 1 IMU samples"),
            ("", "unrecognised IMU log header"),
        ];
        for (text, expected) in cases {
            let err = parse(text).unwrap_err().to_string();
            assert!(err.contains(expected), "{text:?}: {err}");
        }
    }

    #[test]
    fn reads_the_euroc_log_in_shared_data() {
        let path = Path::new("../../../shared/data/euroc_v1_01_micro/mav0/imu0/data.csv");
        assert!(
            path.exists(),
            "{} missing: this test needs the project's shared data folder beside the repository (CI has it)",
            path.display()
        );
        let log = ImuLog::read(path).unwrap();
        assert_eq!(log.format, LogFormat::Euroc);
        assert_eq!(log.samples.len(), 29120);
        // README: 200 Hz over 145.6 s, starting at 1403715273.262 s; the MAV rests at the start,
        // so the accelerometer reads gravity's magnitude.
        let (t0, t1) = log.time_span();
        assert!((t0 - 1403715273.262).abs() < 1e-3);
        assert!((t1 - t0 - 145.6).abs() < 0.1);
        let g = log.samples[..200].iter().map(|s| s.accel.norm()).sum::<f64>() / 200.0;
        assert!((g - 9.81).abs() < 0.1, "mean |a| at rest = {g}");
    }

    #[test]
    fn reads_a_sensor_logger_folder() {
        let dir = tempfile::tempdir().unwrap();
        let header = "time,seconds_elapsed,z,y,x\n";
        let gyro = format!(
            "{header}1000000000,0,0.3,0.2,0.1\n1010000000,0.01,0.3,0.2,0.1\n1020000000,0.02,0.3,0.2,0.1\n"
        );
        let accel =
            format!("{header}995000000,0,9.0,0,0\n1015000000,0.02,11.0,0,0\n1025000000,0.03,11.0,0,0\n");
        std::fs::write(dir.path().join("Gyroscope.csv"), gyro).unwrap();
        std::fs::write(dir.path().join("Accelerometer.csv"), accel).unwrap();
        let log = ImuLog::read(&dir.path().join("Gyroscope.csv")).unwrap();
        assert_eq!(log.format, LogFormat::SensorLogger);
        assert_eq!(log.samples.len(), 3);
        assert_eq!(log.samples[0].gyro, Vector3::new(0.1, 0.2, 0.3));
        // accel z at t = 1.0 s interpolates 9.0 (0.995 s) → 11.0 (1.015 s): 9.5.
        assert!((log.samples[0].accel.z - 9.5).abs() < 1e-9);
        std::fs::remove_file(dir.path().join("Accelerometer.csv")).unwrap();
        let err = ImuLog::read(dir.path()).unwrap_err().to_string();
        assert!(err.contains("Accelerometer.csv is missing"), "{err}");
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_text_never_panics(body in "[-0-9a-zA-Z.,\n eE+]{0,300}") {
            let _ = parse(&format!("t,gx,gy,gz,ax,ay,az\n{body}"));
        }

        #[test]
        fn valid_rows_round_trip(rows in proptest::collection::vec(proptest::array::uniform6(-50.0f64..50.0), 2..20)) {
            let mut text = String::from("t,gx,gy,gz,ax,ay,az\n");
            for (i, r) in rows.iter().enumerate() {
                text.push_str(&format!("{},{},{},{},{},{},{}\n", i as f64 * 0.01, r[0], r[1], r[2], r[3], r[4], r[5]));
            }
            let log = parse(&text).unwrap();
            proptest::prop_assert_eq!(log.samples.len(), rows.len());
            proptest::prop_assert_eq!(log.samples[1].gyro.x, rows[1][0]);
        }
    }
}
