//! COLMAP binary files `cameras.bin`, `images.bin`, `points3D.bin` (little-endian; no checksum).

use std::path::Path;

use markerless_container::{Reader, Writer};

use super::{param_count, ColmapCamera, ColmapImage, ColmapModel, ColmapPoint};
use crate::io::{CorruptReason, ModelFileError};

pub(super) fn write(m: &ColmapModel, dir: &Path) -> Result<(), ModelFileError> {
    let mut w = Writer::default();
    w.u64(m.cameras.len() as u64);
    for c in &m.cameras {
        w.u32(c.id);
        w.i32(c.model);
        w.u64(c.width);
        w.u64(c.height);
        c.params.iter().for_each(|&p| w.f64(p));
    }
    crate::io::write(&dir.join("cameras.bin"), &w.into_bytes())?;

    let mut w = Writer::default();
    w.u64(m.images.len() as u64);
    for im in &m.images {
        w.u32(im.id);
        im.q.iter().chain(&im.t).for_each(|&v| w.f64(v));
        w.u32(im.camera);
        w.bytes(im.name.as_bytes());
        w.u8(0);
        w.u64(im.points2d.len() as u64);
        for &(x, y, p) in &im.points2d {
            w.f64(x);
            w.f64(y);
            w.u64(p.unwrap_or(u64::MAX));
        }
    }
    crate::io::write(&dir.join("images.bin"), &w.into_bytes())?;

    let mut w = Writer::default();
    w.u64(m.points.len() as u64);
    for p in &m.points {
        w.u64(p.id);
        p.xyz.iter().for_each(|&v| w.f64(v));
        w.bytes(&p.rgb);
        w.f64(p.error);
        w.u64(p.track.len() as u64);
        for &(i, k) in &p.track {
            w.u32(i);
            w.u32(k);
        }
    }
    crate::io::write(&dir.join("points3D.bin"), &w.into_bytes())
}

/// Reads one file with `parse`, turning its error into [`ModelFileError::Corrupt`].
fn parse_file<T>(
    path: &Path,
    parse: impl FnOnce(&mut Reader) -> Result<T, CorruptReason>,
) -> Result<T, ModelFileError> {
    let bytes = crate::io::read(path)?;
    let mut r = Reader::new(&bytes);
    let out = parse(&mut r).and_then(|v| {
        r.finish("the last record")?;
        Ok(v)
    });
    out.map_err(|reason| ModelFileError::Corrupt { path: path.to_owned(), reason })
}

pub(super) fn read(dir: &Path) -> Result<ColmapModel, ModelFileError> {
    let cameras = parse_file(&dir.join("cameras.bin"), |r| {
        let n = r.count_u64(24, "camera count")?;
        (0..n)
            .map(|_| {
                let id = r.u32("camera_id")?;
                let model = r.i32("model_id")?;
                let (width, height) = (r.u64("width")?, r.u64("height")?);
                let np = param_count(model).ok_or(CorruptReason::ColmapModel { camera: id, model })?;
                let params = (0..np).map(|_| r.f64("camera parameter")).collect::<Result<_, _>>()?;
                Ok(ColmapCamera { id, model, width, height, params })
            })
            .collect::<Result<Vec<_>, CorruptReason>>()
    })?;
    let images = parse_file(&dir.join("images.bin"), |r| {
        let n = r.count_u64(69, "image count")?;
        (0..n)
            .map(|_| {
                let id = r.u32("image_id")?;
                let mut v = [0.0; 7];
                for x in &mut v {
                    *x = r.f64("image pose")?;
                }
                let camera = r.u32("camera_id")?;
                let name = r.cstr("image name")?.to_owned();
                let np = r.count_u64(24, "points2D count")?;
                let points2d = (0..np)
                    .map(|_| {
                        let (x, y, id) = (r.f64("x")?, r.f64("y")?, r.u64("point3D_id")?);
                        Ok((x, y, (id != u64::MAX).then_some(id)))
                    })
                    .collect::<Result<_, CorruptReason>>()?;
                Ok(ColmapImage {
                    id,
                    q: [v[0], v[1], v[2], v[3]],
                    t: [v[4], v[5], v[6]],
                    camera,
                    name,
                    points2d,
                })
            })
            .collect::<Result<Vec<_>, CorruptReason>>()
    })?;
    let points = parse_file(&dir.join("points3D.bin"), |r| {
        let n = r.count_u64(51, "point count")?;
        (0..n)
            .map(|_| {
                let id = r.u64("point3D_id")?;
                let xyz = [r.f64("x")?, r.f64("y")?, r.f64("z")?];
                let c = r.take(3, "colour")?;
                let rgb = [c[0], c[1], c[2]];
                let error = r.f64("error")?;
                let nt = r.count_u64(8, "track length")?;
                let track = (0..nt)
                    .map(|_| Ok((r.u32("image_id")?, r.u32("point2D_idx")?)))
                    .collect::<Result<_, CorruptReason>>()?;
                Ok(ColmapPoint { id, xyz, rgb, error, track })
            })
            .collect::<Result<Vec<_>, CorruptReason>>()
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
