//! `camera.json` reading and writing (format in `docs/FORMATS.md`).

use super::{Camera, CameraError, CameraModel};
use serde_json::{Map, Value};
use std::path::Path;

/// A `camera.json` that could not be read; names the file (or `<string>`) and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{source_name}: {kind}")]
pub struct CameraFileError {
    /// File path, or `<string>` when parsed from memory.
    pub source_name: String,
    /// What was wrong.
    pub kind: CameraFileErrorKind,
}

/// The reason a `camera.json` was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraFileErrorKind {
    /// The file could not be read.
    #[error("cannot read camera file: {0}")]
    Io(String),
    /// The text is not valid JSON.
    #[error("invalid JSON at line {line}, column {column}: {message}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Parser message.
        message: String,
    },
    /// The top-level value is not an object.
    #[error("expected a JSON object like {{\"model\": \"pinhole\", \"width\": 1920, ...}}")]
    NotAnObject,
    /// A required field is absent.
    #[error("missing field `{0}`: add it (see camera.json in docs/FORMATS.md)")]
    Missing(&'static str),
    /// A field has the wrong type or value.
    #[error("field `{field}` = {value} is invalid: {requirement}")]
    Invalid {
        /// Field name.
        field: String,
        /// The value as written.
        value: String,
        /// What it must be.
        requirement: &'static str,
    },
    /// The `model` is not one of the supported names.
    #[error(
        "field `model` = \"{0}\" is unknown: use \"pinhole\", \"fisheye_equidistant\" or \"kannala_brandt\""
    )]
    UnknownModel(String),
    /// `distortion` has the wrong number of coefficients for the model.
    #[error("field `distortion` has {got} coefficients but model \"{model}\" takes {expected}")]
    DistortionLength {
        /// Model name.
        model: &'static str,
        /// Required count.
        expected: usize,
        /// Supplied count.
        got: usize,
    },
    /// A field the format does not define (a misspelling, or another program's field).
    #[error("field `{0}` is not a camera.json field (known: {known}); remove or rename it (see docs/FORMATS.md)", known = FIELDS.join(", "))]
    UnknownField(String),
    /// A field appears twice.
    #[error("field `{0}` appears twice; keep one")]
    Duplicate(String),
    /// The values parse but do not form a valid camera.
    #[error("{0}")]
    Camera(#[from] CameraError),
}

/// The fields of `camera.json`.
const FIELDS: [&str; 9] = ["model", "width", "height", "fx", "fy", "cx", "cy", "distortion", "calibrated"];

/// Largest believable focal length, pixels.
const MAX_FOCAL_PX: f64 = 1e6;
/// Smallest believable field of view across the image width or height, degrees.
const MIN_FOV_DEG: f64 = 0.01;

/// A JSON object's members in file order, duplicates kept (a `Map` keeps only the last).
struct Members(Vec<(String, Value)>);

impl<'de> serde::Deserialize<'de> for Members {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Members;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Members, A::Error> {
                let mut members = Vec::new();
                while let Some(member) = map.next_entry()? {
                    members.push(member);
                }
                Ok(Members(members))
            }
        }
        deserializer.deserialize_map(Visitor)
    }
}

/// Refuses unknown and repeated fields.
fn check_members(text: &str) -> Result<(), CameraFileErrorKind> {
    let Ok(Members(members)) = serde_json::from_str::<Members>(text) else { return Ok(()) };
    for (i, (name, _)) in members.iter().enumerate() {
        if !FIELDS.contains(&name.as_str()) {
            return Err(CameraFileErrorKind::UnknownField(name.clone()));
        }
        if members[..i].iter().any(|(earlier, _)| earlier == name) {
            return Err(CameraFileErrorKind::Duplicate(name.clone()));
        }
    }
    Ok(())
}

/// Refuses a focal length (`fx` across `extent` pixels) no lens has.
fn check_focal(
    obj: &Map<String, Value>,
    name: &'static str,
    focal: f64,
    extent: u32,
) -> Result<(), CameraFileErrorKind> {
    let fov_deg = 2.0 * (extent as f64 / (2.0 * focal)).atan().to_degrees();
    if focal > MAX_FOCAL_PX || fov_deg < MIN_FOV_DEG {
        return Err(invalid(name, &obj[name], "is no lens's focal length: it must be at most 1e6 px and give a field of view of at least 0.01°; pass the camera.json of `markerless calibrate`"));
    }
    Ok(())
}

fn field<'a>(obj: &'a Map<String, Value>, name: &'static str) -> Result<&'a Value, CameraFileErrorKind> {
    obj.get(name).ok_or(CameraFileErrorKind::Missing(name))
}

fn invalid(field: &str, value: &Value, requirement: &'static str) -> CameraFileErrorKind {
    CameraFileErrorKind::Invalid { field: field.to_string(), value: value.to_string(), requirement }
}

fn number(obj: &Map<String, Value>, name: &'static str) -> Result<f64, CameraFileErrorKind> {
    let v = field(obj, name)?;
    match v.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        _ => Err(invalid(name, v, "must be a finite number")),
    }
}

fn size(obj: &Map<String, Value>, name: &'static str) -> Result<u32, CameraFileErrorKind> {
    let v = field(obj, name)?;
    let requirement = "must be a positive whole number of pixels";
    let x = v.as_f64().ok_or_else(|| invalid(name, v, requirement))?;
    if x >= 1.0 && x <= u32::MAX as f64 && x.fract() == 0.0 {
        Ok(x as u32)
    } else {
        Err(invalid(name, v, requirement))
    }
}

fn distortion<const N: usize>(
    obj: &Map<String, Value>,
    model: &'static str,
) -> Result<[f64; N], CameraFileErrorKind> {
    let mut out = [0.0; N];
    let Some(v) = obj.get("distortion") else { return Ok(out) };
    let list = v.as_array().ok_or_else(|| invalid("distortion", v, "must be an array of numbers"))?;
    if list.len() != N {
        return Err(CameraFileErrorKind::DistortionLength { model, expected: N, got: list.len() });
    }
    for (i, (slot, item)) in out.iter_mut().zip(list).enumerate() {
        *slot = match item.as_f64() {
            Some(x) if x.is_finite() => x,
            _ => return Err(invalid(&format!("distortion[{i}]"), item, "must be a finite number")),
        };
    }
    Ok(out)
}

fn parse(text: &str) -> Result<Camera, CameraFileErrorKind> {
    let value: Value = serde_json::from_str(text).map_err(|e| CameraFileErrorKind::Syntax {
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    let obj = value.as_object().ok_or(CameraFileErrorKind::NotAnObject)?;
    check_members(text)?;
    let model_value = field(obj, "model")?;
    let name = model_value.as_str().ok_or_else(|| invalid("model", model_value, "must be a string"))?;
    let model = match name {
        "pinhole" => CameraModel::Pinhole { distortion: distortion::<5>(obj, "pinhole")? },
        "fisheye_equidistant" => {
            distortion::<0>(obj, "fisheye_equidistant")?;
            CameraModel::FisheyeEquidistant
        }
        "kannala_brandt" => {
            CameraModel::KannalaBrandt { distortion: distortion::<4>(obj, "kannala_brandt")? }
        }
        other => return Err(CameraFileErrorKind::UnknownModel(other.to_string())),
    };
    let (width, height, fx, fy) =
        (size(obj, "width")?, size(obj, "height")?, number(obj, "fx")?, number(obj, "fy")?);
    let camera = Camera::new(width, height, fx, fy, number(obj, "cx")?, number(obj, "cy")?, model)?;
    check_focal(obj, "fx", fx, width)?;
    check_focal(obj, "fy", fy, height)?;
    Ok(camera)
}

impl Camera {
    /// Parses `camera.json` text; errors name `<string>` and the offending field.
    pub fn from_json_str(text: &str) -> Result<Camera, CameraFileError> {
        parse(text).map_err(|kind| CameraFileError { source_name: "<string>".to_string(), kind })
    }

    /// Reads a `camera.json` file; errors name the file and the offending field.
    pub fn from_json_file(path: &Path) -> Result<Camera, CameraFileError> {
        let wrap = |kind| CameraFileError { source_name: path.display().to_string(), kind };
        let text = std::fs::read_to_string(path).map_err(|e| {
            let advice = match e.kind() {
                std::io::ErrorKind::NotFound => {
                    "; check the path (`markerless calibrate` writes camera.json)"
                }
                _ => "",
            };
            wrap(CameraFileErrorKind::Io(format!("{e}{advice}")))
        })?;
        parse(&text).map_err(wrap)
    }

    /// Serializes to `camera.json` text that [`Camera::from_json_str`] reads back exactly.
    pub fn to_json_string(&self) -> String {
        let dist: Vec<String> = self.model.distortion().iter().map(|k| format!("{k:?}")).collect();
        format!(
            "{{\"model\": \"{}\", \"width\": {}, \"height\": {},\n \"fx\": {:?}, \"fy\": {:?}, \"cx\": {:?}, \"cy\": {:?},\n \"distortion\": [{}]}}\n",
            self.model.name(),
            self.width,
            self.height,
            self.fx,
            self.fy,
            self.cx,
            self.cy,
            dist.join(", ")
        )
    }
}
