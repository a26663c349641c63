//! `frames.csv`: per-frame timestamps, header `frame,t`, frame index from 0, t in seconds.
//!
//! Rows must be strictly increasing in both `frame` and `t`; every value must be a finite
//! number (`frame` a non-negative integer). Columns may come in any order and extra columns are
//! ignored; blank lines and surrounding spaces are ignored.

use std::path::{Path, PathBuf};

use crate::error::{FramesCsvError, VideoError};

/// One row of `frames.csv`: frame `frame` (0-based, display order) was exposed at `t` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameTime {
    /// 0-based frame index in display order.
    pub frame: usize,
    /// Timestamp in seconds.
    pub t: f64,
}

/// Validated per-frame timestamps, strictly increasing in frame index and time.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTimes {
    rows: Vec<FrameTime>,
}

const MEMORY: &str = "<memory>";

impl FrameTimes {
    /// Validates rows (finite `t`, strictly increasing `frame` and `t`, at least one row).
    ///
    /// Errors name the offending row as the line it would have in a written file.
    pub fn new(rows: Vec<FrameTime>) -> Result<Self, FramesCsvError> {
        let path = PathBuf::from(MEMORY);
        if rows.is_empty() {
            return Err(csv_error(&path, 2, "frame", "no rows: at least one frame is needed"));
        }
        for (i, row) in rows.iter().enumerate() {
            check_row(&path, i + 2, row, i.checked_sub(1).map(|p| &rows[p]))?;
        }
        Ok(Self { rows })
    }

    /// Timestamps `times[i]` (seconds) for frames `0..times.len()`.
    pub fn from_times(times: &[f64]) -> Result<Self, FramesCsvError> {
        Self::new(times.iter().enumerate().map(|(frame, &t)| FrameTime { frame, t }).collect())
    }

    /// Parses the bytes of a `frames.csv` file; `path` is only used in error messages.
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Self, FramesCsvError> {
        let mut lines = bytes.split(|&b| b == b'\n').enumerate().map(|(i, l)| (i + 1, l));
        let mut header = None;
        for (line_no, raw) in lines.by_ref() {
            let line = utf8_line(path, line_no, raw)?;
            if !line.trim().is_empty() {
                header = Some((line_no, line));
                break;
            }
        }
        let Some((header_line, header)) = header else {
            return Err(csv_error(path, 1, "header", "empty file: expected the header `frame,t`"));
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let column = |name: &str| {
            names.iter().position(|n| *n == name).ok_or_else(|| {
                csv_error(
                    path,
                    header_line,
                    "header",
                    &format!("missing column `{name}` (header must be `frame,t`, got `{header}`)"),
                )
            })
        };
        let (frame_col, t_col) = (column("frame")?, column("t")?);

        let mut rows: Vec<FrameTime> = Vec::new();
        for (line_no, raw) in lines {
            let line = utf8_line(path, line_no, raw)?;
            if line.trim().is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != names.len() {
                return Err(csv_error(
                    path,
                    line_no,
                    "row",
                    &format!("{} fields, the header has {}", fields.len(), names.len()),
                ));
            }
            let frame = fields[frame_col].parse::<usize>().map_err(|_| {
                let got = fields[frame_col];
                let reason = format!("`{got}` is not a non-negative integer frame index");
                csv_error(path, line_no, "frame", &reason)
            })?;
            let t = fields[t_col].parse::<f64>().map_err(|_| {
                let got = fields[t_col];
                csv_error(path, line_no, "t", &format!("`{got}` is not a number of seconds"))
            })?;
            let row = FrameTime { frame, t };
            check_row(path, line_no, &row, rows.last())?;
            rows.push(row);
        }
        if rows.is_empty() {
            let reason = "no rows after the header: at least one frame is needed";
            return Err(csv_error(path, header_line + 1, "frame", reason));
        }
        Ok(Self { rows })
    }

    /// Reads and validates a `frames.csv` file.
    pub fn read(path: &Path) -> Result<Self, VideoError> {
        let bytes = std::fs::read(path).map_err(|e| VideoError::io(path, e))?;
        Ok(Self::parse(&bytes, path)?)
    }

    /// The file's text: header `frame,t`, then one row per frame with `t` printed so that it
    /// parses back to the same `f64`.
    pub fn to_csv_string(&self) -> String {
        let mut out = String::from("frame,t\n");
        for row in &self.rows {
            out.push_str(&format!("{},{}\n", row.frame, row.t));
        }
        out
    }

    /// Writes the file (see [`FrameTimes::to_csv_string`]).
    pub fn write(&self, path: &Path) -> Result<(), VideoError> {
        std::fs::write(path, self.to_csv_string()).map_err(|e| VideoError::io(path, e))
    }

    /// The timestamp (seconds) of frame `frame`, if listed.
    pub fn time_of(&self, frame: usize) -> Option<f64> {
        self.rows.binary_search_by_key(&frame, |r| r.frame).ok().map(|i| self.rows[i].t)
    }

    /// All rows in increasing order.
    pub fn rows(&self) -> &[FrameTime] {
        &self.rows
    }

    /// Number of rows (at least one).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Always `false`: a valid `frames.csv` has at least one row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

fn csv_error(path: &Path, line: usize, field: &str, reason: &str) -> FramesCsvError {
    FramesCsvError { path: path.to_owned(), line, field: field.to_owned(), reason: reason.to_owned() }
}

fn utf8_line<'a>(path: &Path, line: usize, raw: &'a [u8]) -> Result<&'a str, FramesCsvError> {
    let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
    std::str::from_utf8(raw).map_err(|_| csv_error(path, line, "line", "not valid UTF-8 text"))
}

fn check_row(
    path: &Path,
    line: usize,
    row: &FrameTime,
    prev: Option<&FrameTime>,
) -> Result<(), FramesCsvError> {
    if !row.t.is_finite() {
        return Err(csv_error(path, line, "t", &format!("{} is not a finite time", row.t)));
    }
    let Some(prev) = prev else { return Ok(()) };
    let order = |field: &str, what: &str, cur: String, before: String| {
        let reason = format!("{what} {field} {cur} (previous row has {before}); rows must increase");
        csv_error(path, line, field, &reason)
    };
    if row.frame <= prev.frame {
        let what = if row.frame == prev.frame { "duplicate" } else { "non-monotonic" };
        return Err(order("frame", what, row.frame.to_string(), prev.frame.to_string()));
    }
    if row.t <= prev.t {
        let what = if row.t == prev.t { "duplicate" } else { "non-monotonic" };
        return Err(order("t", what, row.t.to_string(), prev.t.to_string()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(text: &str) -> Result<FrameTimes, FramesCsvError> {
        FrameTimes::parse(text.as_bytes(), Path::new("frames.csv"))
    }

    fn err(text: &str) -> FramesCsvError {
        parse(text).expect_err(text)
    }

    #[test]
    fn parses_valid_file_with_crlf_spaces_and_reordered_columns() {
        let times = parse("t, frame ,note\r\n0.5, 0,a\r\n\r\n0.5333, 1,b\r\n").unwrap();
        assert_eq!(times.rows(), &[FrameTime { frame: 0, t: 0.5 }, FrameTime { frame: 1, t: 0.5333 }]);
        assert_eq!(times.time_of(1), Some(0.5333));
        assert_eq!(times.time_of(2), None);
    }

    #[test]
    fn rejects_bad_input_with_line_and_field() {
        let cases: [(&str, usize, &str, &str); 10] = [
            ("", 1, "header", "empty"),
            ("frame\n0\n", 1, "header", "missing column `t`"),
            ("frame,t\n", 2, "frame", "no rows"),
            ("frame,t\n0,0\n1\n", 3, "row", "1 fields"),
            ("frame,t\n0,0\nx,1\n", 3, "frame", "`x`"),
            ("frame,t\n-1,0\n", 2, "frame", "non-negative"),
            ("frame,t\n0,abc\n", 2, "t", "not a number"),
            ("frame,t\n0,NaN\n", 2, "t", "finite"),
            ("frame,t\n0,0\n1,0.1\n1,0.2\n", 4, "frame", "duplicate"),
            ("frame,t\n0,0\n1,0.2\n2,0.1\n", 4, "t", "non-monotonic"),
        ];
        for (text, line, field, reason) in cases {
            let e = err(text);
            assert_eq!((e.line, e.field.as_str()), (line, field), "{text:?}: {e}");
            assert!(e.reason.contains(reason), "{text:?}: {e}");
            assert!(e.to_string().starts_with("frames.csv: line"), "{e}");
        }
        assert_eq!(err("frame,t\n0,1\n1,1\n").reason.split(' ').next(), Some("duplicate"));
        assert_eq!(err("frame,t\n0,inf\n").field, "t");
        assert_eq!(err("frame,t\n\u{0}\u{ff}\n").field, "row");
        assert_eq!(FrameTimes::parse(b"frame,t\n\xff,1\n", Path::new("f")).unwrap_err().line, 2);
    }

    #[test]
    fn new_validates_like_the_parser() {
        assert!(FrameTimes::from_times(&[]).is_err());
        assert_eq!(FrameTimes::from_times(&[0.0, f64::NAN]).unwrap_err().field, "t");
        assert_eq!(FrameTimes::from_times(&[0.0, 0.1, 0.1]).unwrap_err().line, 4);
        assert_eq!(FrameTimes::from_times(&[0.0, 0.1]).unwrap().len(), 2);
    }

    #[test]
    fn file_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("frames.csv");
        let times = FrameTimes::from_times(&[0.731, 0.764_333_333_333_333_4, 1e-9 + 0.8]).unwrap();
        times.write(&path).unwrap();
        assert_eq!(FrameTimes::read(&path).unwrap(), times);
        let missing = FrameTimes::read(&dir.path().join("nope.csv")).unwrap_err();
        assert!(missing.to_string().contains("nope.csv"), "{missing}");
    }

    proptest! {
        #[test]
        fn parser_never_panics_on_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = FrameTimes::parse(&bytes, Path::new("fuzz.csv"));
        }

        #[test]
        fn parser_never_panics_on_csv_like_text(text in "[frame,t0-9.\\-eNaIif \r\n]{0,120}") {
            let _ = FrameTimes::parse(text.as_bytes(), Path::new("fuzz.csv"));
        }

        #[test]
        fn written_files_parse_back_exactly(
            steps in proptest::collection::vec((1usize..5, 1e-6f64..10.0), 1..40),
            t0 in -100.0f64..100.0,
        ) {
            let (mut frame, mut t) = (0usize, t0);
            let mut rows = Vec::new();
            for (df, dt) in steps {
                rows.push(FrameTime { frame, t });
                frame += df;
                t += dt;
            }
            let times = FrameTimes::new(rows).unwrap();
            let back = FrameTimes::parse(times.to_csv_string().as_bytes(), Path::new("x")).unwrap();
            prop_assert_eq!(back, times);
        }
    }
}
