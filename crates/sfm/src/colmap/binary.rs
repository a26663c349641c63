//! COLMAP binary files `cameras.bin`, `images.bin`, `points3D.bin` (little-endian; no checksum).

use std::path::Path;

use super::{param_count, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint};
use crate::io::{ByteReader, ModelFileError};

pub(super) fn write(m: &ColmapModel, dir: &Path) -> Result<(), ModelFileError> {
    let mut b = Vec::new();
    b.extend_from_slice(&(m.cameras.len() as u64).to_le_bytes());
    for c in &m.cameras {
        b.extend_from_slice(&c.id.to_le_bytes());
        b.extend_from_slice(&c.model.to_le_bytes());
        b.extend_from_slice(&c.width.to_le_bytes());
        b.extend_from_slice(&c.height.to_le_bytes());
        c.params.iter().for_each(|p| b.extend_from_slice(&p.to_le_bytes()));
    }
    crate::io::write(&dir.join("cameras.bin"), &b)?;

    let mut b = Vec::new();
    b.extend_from_slice(&(m.images.len() as u64).to_le_bytes());
    for im in &m.images {
        b.extend_from_slice(&im.id.to_le_bytes());
        im.q.iter().chain(&im.t).for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
        b.extend_from_slice(&im.camera.to_le_bytes());
        b.extend_from_slice(im.name.as_bytes());
        b.push(0);
        b.extend_from_slice(&(im.points2d.len() as u64).to_le_bytes());
        for &(x, y, p) in &im.points2d {
            b.extend_from_slice(&x.to_le_bytes());
            b.extend_from_slice(&y.to_le_bytes());
            b.extend_from_slice(&p.unwrap_or(u64::MAX).to_le_bytes());
        }
    }
    crate::io::write(&dir.join("images.bin"), &b)?;

    let mut b = Vec::new();
    b.extend_from_slice(&(m.points.len() as u64).to_le_bytes());
    for p in &m.points {
        b.extend_from_slice(&p.id.to_le_bytes());
        p.xyz.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
        b.extend_from_slice(&p.rgb);
        b.extend_from_slice(&p.error.to_le_bytes());
        b.extend_from_slice(&(p.track.len() as u64).to_le_bytes());
        for (i, k) in &p.track {
            b.extend_from_slice(&i.to_le_bytes());
            b.extend_from_slice(&k.to_le_bytes());
        }
    }
    crate::io::write(&dir.join("points3D.bin"), &b)
}

/// Reads one file with `parse`, turning its error text into [`ModelFileError::Corrupt`].
fn parse_file<T>(
    path: &Path,
    parse: impl FnOnce(&mut ByteReader) -> Result<T, String>,
) -> Result<T, ModelFileError> {
    let bytes = crate::io::read(path)?;
    let mut r = ByteReader::new(&bytes);
    let out = parse(&mut r).and_then(|v| match r.remaining() {
        0 => Ok(v),
        n => Err(format!("{n} unexpected bytes at the end")),
    });
    out.map_err(|reason| ModelFileError::Corrupt { path: path.to_owned(), reason })
}

/// A count field, checked against the bytes left (each item at least `min_size` bytes).
fn count(r: &mut ByteReader, what: &str, min_size: usize) -> Result<usize, String> {
    let n = r.u64(what)?;
    let n = usize::try_from(n).map_err(|_| format!("{what} {n} is too large"))?;
    r.ensure(n.saturating_mul(min_size), what)?;
    Ok(n)
}

pub(super) fn read(dir: &Path) -> Result<ColmapModel, ModelFileError> {
    let cameras = parse_file(&dir.join("cameras.bin"), |r| {
        let n = count(r, "camera count", 24)?;
        (0..n)
            .map(|_| {
                let id = r.u32("camera_id")?;
                let model = r.i32("model_id")?;
                let (width, height) = (r.u64("width")?, r.u64("height")?);
                let np = param_count(model)
                    .ok_or_else(|| format!("camera {id}: unsupported COLMAP model id {model}"))?;
                let params = (0..np).map(|_| r.f64("camera parameter")).collect::<Result<_, _>>()?;
                Ok(ColmapCamera { id, model, width, height, params })
            })
            .collect::<Result<Vec<_>, String>>()
    })?;
    let images = parse_file(&dir.join("images.bin"), |r| {
        let n = count(r, "image count", 69)?;
        (0..n)
            .map(|_| {
                let id = r.u32("image_id")?;
                let mut v = [0.0; 7];
                for x in &mut v {
                    *x = r.f64("image pose")?;
                }
                let camera = r.u32("camera_id")?;
                let name = r.cstr("image name")?;
                let np = count(r, "points2D count", 24)?;
                let points2d = (0..np)
                    .map(|_| {
                        let (x, y, id) = (r.f64("x")?, r.f64("y")?, r.u64("point3D_id")?);
                        Ok((x, y, (id != u64::MAX).then_some(id)))
                    })
                    .collect::<Result<_, String>>()?;
                Ok(ColmapImage {
                    id,
                    q: [v[0], v[1], v[2], v[3]],
                    t: [v[4], v[5], v[6]],
                    camera,
                    name,
                    points2d,
                })
            })
            .collect::<Result<Vec<_>, String>>()
    })?;
    let points = parse_file(&dir.join("points3D.bin"), |r| {
        let n = count(r, "point count", 51)?;
        (0..n)
            .map(|_| {
                let id = r.u64("point3D_id")?;
                let xyz = [r.f64("x")?, r.f64("y")?, r.f64("z")?];
                let c = r.take(3, "colour")?;
                let rgb = [c[0], c[1], c[2]];
                let error = r.f64("error")?;
                let nt = count(r, "track length", 8)?;
                let track = (0..nt)
                    .map(|_| Ok((r.u32("image_id")?, r.u32("point2D_idx")?)))
                    .collect::<Result<_, String>>()?;
                Ok(ColmapPoint { id, xyz, rgb, error, track })
            })
            .collect::<Result<Vec<_>, String>>()
    })?;
    Ok(ColmapModel { cameras, images, points })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncated_binary_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let m = ColmapModel::from_scene(&crate::scene::tests::sample_scene());
        write(&m, dir.path()).unwrap();
        assert_eq!(read(dir.path()).unwrap(), m);
        let p = dir.path().join("points3D.bin");
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
        let err = read(dir.path()).unwrap_err().to_string();
        assert!(err.contains("points3D.bin") && err.contains("truncated"), "{err}");
    }
}
