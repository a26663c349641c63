//! Reader for the "Bundle Adjustment in the Large" text format (plain or bzip2-compressed).

use crate::problem::{BlockId, Problem};
use crate::residuals::BalReprojection;
use crate::{Loss, OptimError};
use std::io::Read;
use std::path::Path;

/// One BAL observation: camera index, point index and the measured position (pixels, relative
/// to the image centre, x right, y up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalObservation {
    /// Camera index.
    pub camera: usize,
    /// Point index.
    pub point: usize,
    /// Measured (x, y).
    pub xy: [f64; 2],
}

/// A BAL problem: cameras `[ω(3), t(3), f, k1, k2]`, world points and observations.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BalProblem {
    /// Camera parameters in BAL order.
    pub cameras: Vec<[f64; 9]>,
    /// World points.
    pub points: Vec<[f64; 3]>,
    /// Observations.
    pub observations: Vec<BalObservation>,
}

/// A BAL problem loaded into a [`Problem`], with the block of every camera and point.
pub struct BalSetup {
    /// The least-squares problem.
    pub problem: Problem,
    /// Block of camera i.
    pub cameras: Vec<BlockId>,
    /// Block of point j.
    pub points: Vec<BlockId>,
}

struct Tokens<'a> {
    path: &'a str,
    lines: std::iter::Enumerate<std::str::Lines<'a>>,
    current: Option<(usize, std::str::SplitWhitespace<'a>)>,
    /// 1-based number of the last line read.
    last_line: usize,
}

impl<'a> Tokens<'a> {
    fn new(path: &'a str, text: &'a str) -> Self {
        Self { path, lines: text.lines().enumerate(), current: None, last_line: 0 }
    }

    fn error(&self, line: usize, field: &str, message: String) -> OptimError {
        OptimError::BalParse { path: self.path.to_string(), line, field: field.to_string(), message }
    }

    fn next(&mut self, field: &dyn Fn() -> String) -> Result<(usize, &'a str), OptimError> {
        loop {
            if let Some((line, words)) = &mut self.current {
                if let Some(w) = words.next() {
                    return Ok((*line, w));
                }
            }
            match self.lines.next() {
                Some((i, l)) => {
                    self.last_line = i + 1;
                    self.current = Some((i + 1, l.split_whitespace()));
                }
                None => {
                    return Err(self.error(
                        self.last_line,
                        &field(),
                        "the file ended early: it is truncated or its header counts are too large".into(),
                    ))
                }
            }
        }
    }

    /// Fails when any value is left: the header counts are smaller than the data.
    fn finish(&mut self, counts: [usize; 3]) -> Result<(), OptimError> {
        let Ok((line, word)) = self.next(&String::new) else { return Ok(()) };
        let mut left = 1;
        while self.next(&String::new).is_ok() {
            left += 1;
        }
        let [nc, np, no] = counts;
        Err(self.error(
            line,
            "end of file",
            format!(
                "{left} values ({word:?} first) remain after the last point: the header's counts ({nc} cameras, {np} points, {no} observations) are smaller than the file's data, or data follows it; fix the header or remove the trailing data"
            ),
        ))
    }

    fn count(&mut self, field: &dyn Fn() -> String, limit: usize) -> Result<usize, OptimError> {
        let (line, w) = self.next(field)?;
        let v: usize = w.parse().map_err(|_| {
            self.error(line, &field(), format!("expected a non-negative integer, found {w:?}"))
        })?;
        if v >= limit {
            return Err(self.error(line, &field(), format!("{v} is out of range (must be below {limit})")));
        }
        Ok(v)
    }

    fn real(&mut self, field: &dyn Fn() -> String) -> Result<f64, OptimError> {
        let (line, w) = self.next(field)?;
        match w.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.error(line, &field(), format!("expected a finite number, found {w:?}"))),
        }
    }
}

impl BalProblem {
    /// Parses BAL text; `path` names the source in errors.
    pub fn parse(text: &str, path: &str) -> Result<Self, OptimError> {
        let mut t = Tokens::new(path, text);
        let big = usize::MAX;
        let nc = t.count(&|| "header: number of cameras".into(), big)?;
        let np = t.count(&|| "header: number of points".into(), big)?;
        let no = t.count(&|| "header: number of observations".into(), big)?;
        let mut observations = Vec::with_capacity(no.min(1 << 24));
        for i in 0..no {
            let camera = t.count(&|| format!("observation {i} camera index"), nc)?;
            let point = t.count(&|| format!("observation {i} point index"), np)?;
            let x = t.real(&|| format!("observation {i} x"))?;
            let y = t.real(&|| format!("observation {i} y"))?;
            observations.push(BalObservation { camera, point, xy: [x, y] });
        }
        let mut cameras = Vec::with_capacity(nc.min(1 << 20));
        for c in 0..nc {
            let mut cam = [0.0; 9];
            for (k, v) in cam.iter_mut().enumerate() {
                *v = t.real(&|| format!("camera {c} parameter {k}"))?;
            }
            cameras.push(cam);
        }
        let mut points = Vec::with_capacity(np.min(1 << 24));
        for p in 0..np {
            let mut x = [0.0; 3];
            for (k, v) in x.iter_mut().enumerate() {
                *v = t.real(&|| format!("point {p} coordinate {k}"))?;
            }
            points.push(x);
        }
        t.finish([nc, np, no])?;
        Ok(Self { cameras, points, observations })
    }

    /// Reads a BAL file; files ending in `.bz2` (or starting with the bzip2 magic) are
    /// decompressed.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, OptimError> {
        let path = path.as_ref();
        let label = path.display().to_string();
        let io = |source| OptimError::Io { path: label.clone(), source };
        let bytes = std::fs::read(path).map_err(io)?;
        let text = if bytes.starts_with(b"BZh") {
            let mut out = String::new();
            bzip2::read::BzDecoder::new(bytes.as_slice()).read_to_string(&mut out).map_err(io)?;
            out
        } else {
            String::from_utf8(bytes).map_err(|e| OptimError::BalParse {
                path: label.clone(),
                line: 1 + e.as_bytes()[..e.utf8_error().valid_up_to()]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count(),
                field: "file".into(),
                message: format!("not UTF-8 text ({e}); BAL files are plain ASCII or .bz2"),
            })?
        };
        Self::parse(&text, &label)
    }

    /// Builds the least-squares problem: one 9-value camera block per camera, one point block
    /// per point, one [`BalReprojection`] per observation under `loss`.
    pub fn to_problem(&self, loss: Loss) -> Result<BalSetup, OptimError> {
        let mut problem = Problem::new();
        let cameras =
            self.cameras.iter().map(|c| problem.add_camera_block(c)).collect::<Result<Vec<_>, _>>()?;
        let points = self.points.iter().map(|p| problem.add_point_block(p)).collect::<Result<Vec<_>, _>>()?;
        for o in &self.observations {
            problem.add_residual(BalReprojection::new(o.xy)?, &[cameras[o.camera], points[o.point]], loss)?;
        }
        Ok(BalSetup { problem, cameras, points })
    }

    /// Copies the solved camera and point values back from `setup`.
    pub fn update_from(&mut self, setup: &BalSetup) -> Result<(), OptimError> {
        for (cam, id) in self.cameras.iter_mut().zip(&setup.cameras) {
            cam.copy_from_slice(setup.problem.values(*id)?);
        }
        for (pt, id) in self.points.iter_mut().zip(&setup.points) {
            pt.copy_from_slice(setup.problem.values(*id)?);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = "2 1 2\n0 0 1.0 2.0\n1 0 -1.0 0.5\n\n0.1\n0\n0\n0\n0\n-5\n500\n0\n0\n0\n0.2\n0\n1\n0\n-5\n500\n0\n0\n0.5\n0.5\n1.0\n";

    #[test]
    fn parses_counts_and_values() {
        let b = BalProblem::parse(TINY, "tiny").unwrap();
        assert_eq!((b.cameras.len(), b.points.len(), b.observations.len()), (2, 1, 2));
        assert_eq!(b.observations[1], BalObservation { camera: 1, point: 0, xy: [-1.0, 0.5] });
        assert_eq!(b.cameras[1][1], 0.2);
        assert_eq!(b.points[0], [0.5, 0.5, 1.0]);
    }

    #[test]
    fn errors_name_line_and_field() {
        let bad = TINY.replace("1 0 -1.0 0.5", "1 3 -1.0 0.5");
        let e = BalProblem::parse(&bad, "f.txt").unwrap_err().to_string();
        assert!(
            e.contains("f.txt: line 3")
                && e.contains("observation 1 point index")
                && e.contains("out of range"),
            "{e}"
        );
        let bad = TINY.replace("500\n0\n0\n0\n0.2", "500\nnan\n0\n0\n0.2");
        let e = BalProblem::parse(&bad, "f.txt").unwrap_err().to_string();
        assert!(e.contains("camera 0 parameter 7") && e.contains("finite"), "{e}");
        let e = BalProblem::parse(&TINY[..TINY.len() - 5], "f.txt").unwrap_err().to_string();
        assert!(e.contains("f.txt: line 24, point 0 coordinate 2") && e.contains("ended early"), "{e}");
    }

    #[test]
    fn refuses_data_beyond_the_header_counts() {
        let fewer = TINY.replacen("2 1 2", "2 1 1", 1);
        let e = BalProblem::parse(&fewer, "f.txt").unwrap_err().to_string();
        assert!(e.contains("f.txt: line 22") && e.contains("4 values (\"0\" first) remain"), "{e}");
        let trailing = format!("{TINY}garbage\n");
        let e = BalProblem::parse(&trailing, "f.txt").unwrap_err().to_string();
        assert!(e.contains("line 26, end of file: 1 values (\"garbage\" first)"), "{e}");
    }

    /// A bzip2-compressed copy reads back identically.
    #[test]
    fn reads_bzip2() {
        use std::io::Write;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tiny.txt.bz2");
        let mut enc =
            bzip2::write::BzEncoder::new(std::fs::File::create(&path).unwrap(), bzip2::Compression::best());
        enc.write_all(TINY.as_bytes()).unwrap();
        enc.finish().unwrap();
        assert_eq!(BalProblem::read(&path).unwrap(), BalProblem::parse(TINY, "tiny").unwrap());
        assert!(matches!(BalProblem::read(dir.path().join("missing.txt")), Err(OptimError::Io { .. })));
    }
}
