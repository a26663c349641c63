//! Wavefront OBJ meshes with MTL materials, as render objects in the model's own frame.
//!
//! Read: `v x y z`, `vn x y z`, `f` with `v`, `v/vt`, `v//vn` or `v/vt/vn` corners (negative
//! indices count from the end; polygons are fanned into triangles), `usemtl`, `mtllib`; in MTL
//! `newmtl`, `Kd r g b` (diffuse albedo) and `Ke r g b` (emission). Texture coordinates, groups
//! and smoothing statements are accepted and ignored. Faces without normals get their flat face
//! normal. One [`Object`] per material, in the order materials are first used.

use nalgebra::{Point3, Vector3};

use crate::material::Material;
use crate::mesh::{Mesh, MeshError};
use crate::render::Object;

/// An OBJ or MTL text could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ObjError {
    /// A statement is malformed.
    #[error("{file} line {line}: {message}")]
    Syntax {
        /// The OBJ or MTL file name.
        file: String,
        /// Line number from 1.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// `mtllib` names a file that could not be provided.
    #[error("{file}: material library `{library}` not found; put it next to the OBJ file")]
    MissingLibrary {
        /// The OBJ file name.
        file: String,
        /// The MTL name.
        library: String,
    },
    /// The mesh built from the file is invalid.
    #[error("{file}: {source}")]
    Mesh {
        /// The OBJ file name.
        file: String,
        /// Why.
        #[source]
        source: MeshError,
    },
}

/// Diffuse and emitted colour of one MTL material.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MtlColour {
    kd: [f32; 3],
    ke: [f32; 3],
}

impl MtlColour {
    fn material(&self) -> Material {
        if self.ke.iter().any(|&v| v > 0.0) {
            Material::Emissive(self.ke)
        } else {
            Material::Solid(self.kd)
        }
    }
}

/// Default for faces before any `usemtl` or with an unknown material: mid grey.
const DEFAULT: MtlColour = MtlColour { kd: [0.5; 3], ke: [0.0; 3] };

fn syntax(file: &str, line: usize, message: impl Into<String>) -> ObjError {
    ObjError::Syntax { file: file.to_owned(), line, message: message.into() }
}

fn numbers<const N: usize>(file: &str, line: usize, args: &[&str]) -> Result<[f32; N], ObjError> {
    if args.len() < N {
        return Err(syntax(file, line, format!("expected {N} numbers, found {}", args.len())));
    }
    let mut out = [0f32; N];
    for (o, a) in out.iter_mut().zip(args) {
        *o = a.parse().map_err(|_| syntax(file, line, format!("`{a}` is not a number")))?;
        if !o.is_finite() {
            return Err(syntax(file, line, format!("`{a}` is not finite")));
        }
    }
    Ok(out)
}

fn parse_mtl(file: &str, text: &str) -> Result<Vec<(String, MtlColour)>, ObjError> {
    let mut out: Vec<(String, MtlColour)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut parts = line.split_whitespace();
        let Some(key) = parts.next() else { continue };
        let args: Vec<&str> = parts.collect();
        match key {
            "newmtl" => {
                let name = args.first().ok_or_else(|| syntax(file, i + 1, "newmtl needs a name"))?;
                out.push((name.to_string(), DEFAULT));
            }
            "Kd" | "Ke" => {
                let c = numbers::<3>(file, i + 1, &args)?;
                let (_, m) =
                    out.last_mut().ok_or_else(|| syntax(file, i + 1, format!("{key} before newmtl")))?;
                if key == "Kd" {
                    m.kd = c;
                } else {
                    m.ke = c;
                }
            }
            _ => {}
        }
    }
    Ok(out)
}

/// Resolves an OBJ index (1-based, or negative from the end) against `count` items.
fn resolve(file: &str, line: usize, token: &str, count: usize) -> Result<usize, ObjError> {
    let i: i64 = token.parse().map_err(|_| syntax(file, line, format!("`{token}` is not an index")))?;
    let k = if i > 0 { i - 1 } else { count as i64 + i };
    if i == 0 || k < 0 || k >= count as i64 {
        return Err(syntax(file, line, format!("index {i} is out of range (1..={count})")));
    }
    Ok(k as usize)
}

/// Parses OBJ text named `file`; `library(name)` returns the text of a `mtllib` file.
/// Coordinates stay in the model's frame and units.
pub fn parse_obj(
    file: &str,
    text: &str,
    library: &dyn Fn(&str) -> Option<String>,
) -> Result<Vec<Object>, ObjError> {
    let mut materials: Vec<(String, MtlColour)> = Vec::new();
    let (mut v, mut vn): (Vec<Point3<f32>>, Vec<Vector3<f32>>) = (Vec::new(), Vec::new());
    // Per used material: positions, normals, triangles.
    type Part = (MtlColour, Vec<Point3<f32>>, Vec<Vector3<f32>>, Vec<[u32; 3]>);
    let mut parts: Vec<(String, Part)> = Vec::new();
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut tokens = line.split_whitespace();
        let Some(key) = tokens.next() else { continue };
        let args: Vec<&str> = tokens.collect();
        match key {
            "v" => v.push(Point3::from(numbers::<3>(file, line_no, &args)?)),
            "vn" => {
                let n = Vector3::from(numbers::<3>(file, line_no, &args)?);
                let len = n.norm();
                if len == 0.0 {
                    return Err(syntax(file, line_no, "zero-length normal"));
                }
                vn.push(n / len);
            }
            "mtllib" => {
                for name in &args {
                    let text = library(name).ok_or_else(|| ObjError::MissingLibrary {
                        file: file.to_owned(),
                        library: name.to_string(),
                    })?;
                    materials.extend(parse_mtl(name, &text)?);
                }
            }
            "usemtl" => current = args.first().map(|s| s.to_string()).unwrap_or_default(),
            "f" => {
                if args.len() < 3 {
                    return Err(syntax(file, line_no, "a face needs at least 3 corners"));
                }
                let mut corners = Vec::with_capacity(args.len());
                for a in &args {
                    let mut fields = a.split('/');
                    let p = resolve(file, line_no, fields.next().unwrap_or(""), v.len())?;
                    let _texture = fields.next();
                    let n = match fields.next() {
                        Some(t) if !t.is_empty() => Some(resolve(file, line_no, t, vn.len())?),
                        _ => None,
                    };
                    corners.push((p, n));
                }
                let part = match parts.iter().position(|(name, _)| *name == current) {
                    Some(k) => &mut parts[k].1,
                    None => {
                        let colour =
                            materials.iter().rev().find(|(n, _)| *n == current).map_or(DEFAULT, |m| m.1);
                        parts.push((current.clone(), (colour, Vec::new(), Vec::new(), Vec::new())));
                        &mut parts.last_mut().expect("just pushed").1
                    }
                };
                let face_normal =
                    (v[corners[1].0] - v[corners[0].0]).cross(&(v[corners[2].0] - v[corners[0].0]));
                let flat = face_normal.try_normalize(1e-12).unwrap_or(Vector3::z());
                let base = part.1.len() as u32;
                for &(p, n) in &corners {
                    part.1.push(v[p]);
                    part.2.push(n.map_or(flat, |k| vn[k]));
                }
                for k in 1..corners.len() as u32 - 1 {
                    part.3.push([base, base + k, base + k + 1]);
                }
            }
            _ => {}
        }
    }
    parts
        .into_iter()
        .map(|(_, (colour, positions, normals, triangles))| {
            let mesh = Mesh::new(positions, normals, triangles)
                .map_err(|source| ObjError::Mesh { file: file.to_owned(), source })?;
            Ok(Object { mesh, material: colour.material() })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const CUBE: &str = "# a unit cube in two materials\nmtllib c.mtl\n\
        v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
        vn 0 0 -1\n\
        usemtl red\nf 1//1 4//1 3//1 2//1\nf 5 6 7 8\nf 1 2 6 5\n\
        usemtl lamp\nf 2 3 7 6\nf 3 4 8 7\nf -1 -5 -8 -4\n";
    const MTL: &str = "newmtl red\nKd 0.8 0.1 0.1\nnewmtl lamp\nKd 1 1 1\nKe 4 4 3\n";

    #[test]
    fn a_two_material_cube_loads_closed_with_its_volume_and_colours() {
        let objects = parse_obj("c.obj", CUBE, &|name| (name == "c.mtl").then(|| MTL.to_string())).unwrap();
        assert_eq!(objects.len(), 2);
        assert_eq!(objects[0].material, Material::Solid([0.8, 0.1, 0.1]));
        assert_eq!(objects[1].material, Material::Emissive([4.0, 4.0, 3.0]));
        let mut all = objects[0].mesh.clone();
        all.append(&objects[1].mesh);
        assert_eq!(all.triangles().len(), 12);
        assert!(all.is_closed());
        assert!((all.signed_volume() - 1.0).abs() < 1e-6);
        // The given normal is kept; flat normals point out of the cube.
        assert_eq!(objects[0].mesh.normals()[0], -Vector3::z());
        assert_eq!(objects[0].mesh.normals()[4], Vector3::z());
    }

    #[test]
    fn bad_files_name_the_line_and_missing_libraries() {
        let err = parse_obj("x.obj", "v 0 0\n", &|_| None).unwrap_err();
        assert!(err.to_string().starts_with("x.obj line 1:"), "{err}");
        let err = parse_obj("x.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", &|_| None).unwrap_err();
        assert_eq!(err, syntax("x.obj", 4, "index 4 is out of range (1..=3)"));
        let err = parse_obj("x.obj", "mtllib m.mtl\n", &|_| None).unwrap_err();
        assert!(matches!(err, ObjError::MissingLibrary { .. }));
    }
}
