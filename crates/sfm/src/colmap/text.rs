//! COLMAP text files `cameras.txt`, `images.txt`, `points3D.txt`.

use std::fmt::Write as _;
use std::path::Path;

use super::{model_by_name, model_name, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint};
use crate::io::ModelFileError;

pub(super) fn write(m: &ColmapModel, dir: &Path) -> Result<(), ModelFileError> {
    let mut s = String::from("# Camera list: CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n");
    let _ = writeln!(s, "# Number of cameras: {}", m.cameras.len());
    for c in &m.cameras {
        let _ = write!(s, "{} {} {} {}", c.id, model_name(c.model).unwrap_or("UNKNOWN"), c.width, c.height);
        c.params.iter().for_each(|p| {
            let _ = write!(s, " {p}");
        });
        s.push('\n');
    }
    crate::io::write(&dir.join("cameras.txt"), s.as_bytes())?;

    let mut s = String::from(
        "# Image list with two lines of data per image:\n\
         #   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n\
         #   POINTS2D[] as (X, Y, POINT3D_ID)\n",
    );
    let _ = writeln!(s, "# Number of images: {}", m.images.len());
    for im in &m.images {
        let [qw, qx, qy, qz] = im.q;
        let [tx, ty, tz] = im.t;
        let _ = writeln!(s, "{} {qw} {qx} {qy} {qz} {tx} {ty} {tz} {} {}", im.id, im.camera, im.name);
        let line: Vec<String> =
            im.points2d.iter().map(|&(x, y, p)| format!("{x} {y} {}", p.map_or(-1, |p| p as i64))).collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    crate::io::write(&dir.join("images.txt"), s.as_bytes())?;

    let mut s = String::from(
        "# 3D point list: POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n",
    );
    let _ = writeln!(s, "# Number of points: {}", m.points.len());
    for p in &m.points {
        let [x, y, z] = p.xyz;
        let [r, g, b] = p.rgb;
        let _ = write!(s, "{} {x} {y} {z} {r} {g} {b} {}", p.id, p.error);
        p.track.iter().for_each(|(i, k)| {
            let _ = write!(s, " {i} {k}");
        });
        s.push('\n');
    }
    crate::io::write(&dir.join("points3D.txt"), s.as_bytes())
}

/// Data lines of a text file with their 1-based numbers; comments dropped, blanks kept.
fn data_lines(path: &Path) -> Result<Vec<(usize, String)>, ModelFileError> {
    let bytes = crate::io::read(path)?;
    let text = String::from_utf8(bytes).map_err(|_| ModelFileError::Parse {
        path: path.to_owned(),
        line: 0,
        reason: "not UTF-8 text".into(),
    })?;
    Ok(text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim_start().starts_with('#'))
        .map(|(i, l)| (i + 1, l.trim().to_owned()))
        .collect())
}

/// Whitespace-separated fields parsed one at a time, with errors naming the field.
struct Fields<'a> {
    it: std::str::SplitWhitespace<'a>,
    path: &'a Path,
    line: usize,
}

impl<'a> Fields<'a> {
    fn new(text: &'a str, path: &'a Path, line: usize) -> Self {
        Self { it: text.split_whitespace(), path, line }
    }

    fn err(&self, reason: String) -> ModelFileError {
        ModelFileError::Parse { path: self.path.to_owned(), line: self.line, reason }
    }

    fn next<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, ModelFileError> {
        let tok = self.it.next().ok_or_else(|| self.err(format!("missing {what}")))?;
        tok.parse().map_err(|_| self.err(format!("{what} `{tok}` is not a valid number")))
    }

    fn word(&mut self, what: &str) -> Result<&'a str, ModelFileError> {
        self.it.next().ok_or_else(|| self.err(format!("missing {what}")))
    }

    fn rest(&mut self) -> Vec<&'a str> {
        self.it.by_ref().collect()
    }
}

pub(super) fn read(dir: &Path) -> Result<ColmapModel, ModelFileError> {
    let mut model = ColmapModel::default();
    let path = dir.join("cameras.txt");
    for (line, text) in data_lines(&path)?.iter().filter(|(_, t)| !t.is_empty()) {
        let mut f = Fields::new(text, &path, *line);
        let id = f.next("CAMERA_ID")?;
        let name = f.word("MODEL")?;
        let model_id =
            model_by_name(name).ok_or_else(|| f.err(format!("unsupported camera model {name}")))?;
        let (width, height) = (f.next("WIDTH")?, f.next("HEIGHT")?);
        let params = f
            .rest()
            .iter()
            .map(|t| t.parse::<f64>().map_err(|_| f.err(format!("parameter `{t}` is not a number"))))
            .collect::<Result<Vec<_>, _>>()?;
        model.cameras.push(ColmapCamera { id, model: model_id, width, height, params });
    }

    let path = dir.join("images.txt");
    let lines = data_lines(&path)?;
    let mut i = 0;
    while i < lines.len() {
        let (line, header) = &lines[i];
        if header.is_empty() {
            i += 1;
            continue;
        }
        let mut f = Fields::new(header, &path, *line);
        let id = f.next("IMAGE_ID")?;
        let mut q = [0.0; 4];
        for (v, w) in q.iter_mut().zip(["QW", "QX", "QY", "QZ"]) {
            *v = f.next(w)?;
        }
        let mut t = [0.0; 3];
        for (v, w) in t.iter_mut().zip(["TX", "TY", "TZ"]) {
            *v = f.next(w)?;
        }
        let camera = f.next("CAMERA_ID")?;
        let name = f.rest().join(" ");
        if name.is_empty() {
            return Err(f.err("missing NAME".into()));
        }
        let (pline, points) = lines.get(i + 1).map_or((line + 1, ""), |(l, t)| (*l, t.as_str()));
        let mut f = Fields::new(points, &path, pline);
        let toks = f.rest();
        if !toks.len().is_multiple_of(3) {
            return Err(f.err(format!("POINTS2D has {} fields, not a multiple of 3", toks.len())));
        }
        let points2d = toks
            .chunks(3)
            .map(|c| {
                let num = |s: &str| s.parse::<f64>().map_err(|_| f.err(format!("`{s}` is not a number")));
                let id: i64 =
                    c[2].parse().map_err(|_| f.err(format!("POINT3D_ID `{}` is not an integer", c[2])))?;
                Ok((num(c[0])?, num(c[1])?, u64::try_from(id).ok()))
            })
            .collect::<Result<Vec<_>, ModelFileError>>()?;
        model.images.push(ColmapImage { id, q, t, camera, name, points2d });
        i += 2;
    }

    let path = dir.join("points3D.txt");
    for (line, text) in data_lines(&path)?.iter().filter(|(_, t)| !t.is_empty()) {
        let mut f = Fields::new(text, &path, *line);
        let id = f.next("POINT3D_ID")?;
        let xyz = [f.next("X")?, f.next("Y")?, f.next("Z")?];
        let rgb = [f.next("R")?, f.next("G")?, f.next("B")?];
        let error = f.next("ERROR")?;
        let toks = f.rest();
        if !toks.len().is_multiple_of(2) {
            return Err(f.err("TRACK has an odd number of fields".into()));
        }
        let track = toks
            .chunks(2)
            .map(|c| match (c[0].parse(), c[1].parse()) {
                (Ok(a), Ok(b)) => Ok((a, b)),
                _ => Err(f.err(format!("track element `{} {}` is not two integers", c[0], c[1]))),
            })
            .collect::<Result<Vec<_>, _>>()?;
        model.points.push(ColmapPoint { id, xyz, rgb, error, track });
    }
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_lines_are_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("cameras.txt"), "# c\n1 PINHOLE 640 480 500 500 x 240\n").unwrap();
        let err = read(dir.path()).unwrap_err().to_string();
        assert!(err.contains("cameras.txt:2") && err.contains("`x`"), "{err}");
        std::fs::write(dir.path().join("cameras.txt"), "1 PINHOLE 640 480 500 500 320 240\n").unwrap();
        std::fs::write(dir.path().join("images.txt"), "1 1 0 0 0 0 0 0 1 a.png\n1.0 2.0\n").unwrap();
        let err = read(dir.path()).unwrap_err().to_string();
        assert!(err.contains("images.txt:2") && err.contains("multiple of 3"), "{err}");
    }
}
