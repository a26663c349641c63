//! `map.json`: the map's human-readable part — the contract fields (`version`,
//! `metres_per_unit`, `fisheye_time_offset_s`, `time_alignment_residual_deg`, `rig`, `lamps`,
//! and once `place` ran `plane` and `object`) and the fit statistics behind them.

use std::path::PathBuf;

use markerless_geom::{quat_to_wxyz, Plane, Se3, Sim3};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::StudioMap;
use crate::lamps::Lamp;
use crate::place::{PlacedObject, PlacedPlane};
use crate::rig::Rig;
use crate::time_align::TimeAlignment;

/// The `map.json` version this build writes and reads.
pub const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapJson {
    version: u32,
    metres_per_unit: Option<f64>,
    fisheye_time_offset_s: f64,
    time_alignment_residual_deg: f64,
    time_alignment: TimeJson,
    rig: RigJson,
    lamps: Vec<Lamp>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    plane: Option<PlaneJson>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    object: Option<ObjectJson>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaneJson {
    normal: [f64; 3],
    d: f64,
    polygon: Vec<[f64; 3]>,
    rms: f64,
    keyframe: u32,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ObjectJson {
    path: PathBuf,
    q_world_object: [f64; 4],
    t_world_object: [f64; 3],
    scale: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TimeJson {
    pairs: usize,
    mean_rotation_deg: f64,
    ambiguity: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigJson {
    q_tv_fish: [f64; 4],
    t_tv_fish: [f64; 3],
    fisheye_scale: f64,
    t_tv_fish_std: [f64; 3],
    q_map_fisheye_world: [f64; 4],
    t_map_fisheye_world: [f64; 3],
    rotation_pairs: usize,
    rotation_inliers: usize,
    rotation_rms_deg: f64,
    epipole_check_deg: Option<f64>,
    centre_rms: f64,
    frames: usize,
}

/// The `map.json` fields of a map.
pub struct Header {
    /// Metres per map unit (`None` while up to scale).
    pub metres_per_unit: Option<f64>,
    /// The clock offset and its fit.
    pub time: TimeAlignment,
    /// The rig.
    pub rig: Rig,
    /// The lamps, map frame.
    pub lamps: Vec<Lamp>,
    /// The plane, once placed.
    pub plane: Option<PlacedPlane>,
    /// The object, once placed.
    pub object: Option<PlacedObject>,
}

/// `map.json` text of `map`.
pub fn encode(map: &StudioMap) -> String {
    let (rig, time) = (&map.rig, &map.time);
    let world = &rig.map_from_fisheye_world;
    let json = MapJson {
        version: VERSION,
        metres_per_unit: map.metres_per_unit,
        fisheye_time_offset_s: time.offset_s,
        time_alignment_residual_deg: time.residual_deg,
        time_alignment: TimeJson {
            pairs: time.pairs,
            mean_rotation_deg: time.mean_rotation_deg,
            ambiguity: time.ambiguity,
        },
        rig: RigJson {
            q_tv_fish: quat_to_wxyz(&rig.tv_from_fisheye.rotation),
            t_tv_fish: rig.tv_from_fisheye.translation.into(),
            fisheye_scale: rig.fisheye_scale,
            t_tv_fish_std: rig.lever_arm_std,
            q_map_fisheye_world: quat_to_wxyz(&world.rotation),
            t_map_fisheye_world: world.translation.into(),
            rotation_pairs: rig.rotation_pairs,
            rotation_inliers: rig.rotation_inliers,
            rotation_rms_deg: rig.rotation_rms_deg,
            epipole_check_deg: rig.epipole_check_deg,
            centre_rms: rig.centre_rms,
            frames: rig.frames,
        },
        lamps: map.lamps.clone(),
        plane: map.plane.as_ref().map(|p| PlaneJson {
            normal: p.plane.normal.into(),
            d: p.plane.d,
            polygon: p.polygon.iter().map(|v| (*v).into()).collect(),
            rms: p.rms,
            keyframe: p.keyframe,
        }),
        object: map.object.as_ref().map(|o| ObjectJson {
            path: o.path.clone(),
            q_world_object: quat_to_wxyz(&o.world_from_object.rotation),
            t_world_object: o.world_from_object.translation.into(),
            scale: o.scale,
        }),
    };
    serde_json::to_string_pretty(&json).expect("map.json fields serialize") + "\n"
}

/// The fields of `map.json` text, or what is wrong with it.
pub fn decode(text: &[u8]) -> Result<Header, String> {
    let json: MapJson =
        serde_json::from_slice(text).map_err(|e| format!("{e}; see docs/FORMATS.md, \"Studio map\""))?;
    if json.version != VERSION {
        return Err(format!(
            "version {} (this build reads version {VERSION}); re-run `markerless learn`",
            json.version
        ));
    }
    let r = &json.rig;
    let quat = |q: &[f64; 4], field: &str| unit_quaternion(q).map_err(|e| format!("rig.{field}: {e}"));
    let tv_from_fisheye = Se3::new(quat(&r.q_tv_fish, "q_tv_fish")?, Vector3::from(r.t_tv_fish));
    let scale = r.fisheye_scale;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(format!("rig.fisheye_scale = {scale} must be finite and positive"));
    }
    let world = Sim3::new(
        quat(&r.q_map_fisheye_world, "q_map_fisheye_world")?,
        Vector3::from(r.t_map_fisheye_world),
        scale,
    );
    let rig = Rig {
        tv_from_fisheye,
        fisheye_scale: scale,
        map_from_fisheye_world: world,
        lever_arm_std: r.t_tv_fish_std,
        rotation_pairs: r.rotation_pairs,
        rotation_inliers: r.rotation_inliers,
        rotation_rms_deg: r.rotation_rms_deg,
        epipole_check_deg: r.epipole_check_deg,
        centre_rms: r.centre_rms,
        frames: r.frames,
    };
    let time = TimeAlignment {
        offset_s: json.fisheye_time_offset_s,
        residual_deg: json.time_alignment_residual_deg,
        pairs: json.time_alignment.pairs,
        mean_rotation_deg: json.time_alignment.mean_rotation_deg,
        ambiguity: json.time_alignment.ambiguity,
    };
    let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    let plane = match json.plane {
        Some(p) => {
            let n = Vector3::from(p.normal);
            if !((n.norm() - 1.0).abs() < 1e-3
                && finite(&[p.d, p.rms])
                && p.polygon.iter().all(|v| finite(v)))
            {
                return Err("plane: normal must be a unit vector and d, rms and polygon finite".into());
            }
            Some(PlacedPlane {
                plane: Plane {
                    normal: if (n.norm() - 1.0).abs() < 1e-12 { n } else { n.normalize() },
                    d: p.d,
                },
                polygon: p.polygon.into_iter().map(Vector3::from).collect(),
                rms: p.rms,
                keyframe: p.keyframe,
            })
        }
        None => None,
    };
    let object = match json.object {
        Some(o) => {
            if !(finite(&o.t_world_object) && o.scale.is_finite() && o.scale > 0.0) {
                return Err("object: t_world_object must be finite and scale positive".into());
            }
            let rotation =
                unit_quaternion(&o.q_world_object).map_err(|e| format!("object.q_world_object: {e}"))?;
            Some(PlacedObject {
                path: o.path,
                world_from_object: Se3::new(rotation, Vector3::from(o.t_world_object)),
                scale: o.scale,
            })
        }
        None => None,
    };
    Ok(Header { metres_per_unit: json.metres_per_unit, time, rig, lamps: json.lamps, plane, object })
}

/// A rotation from `[w, x, y, z]` within 0.1 % of unit length: kept bit for bit when it is unit
/// to rounding (so a map reloads exactly), normalised otherwise.
fn unit_quaternion(q: &[f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    let quat = Quaternion::new(q[0], q[1], q[2], q[3]);
    let norm = quat.norm();
    if !(norm.is_finite() && (norm - 1.0).abs() < 1e-3) {
        return Err(format!("{q:?} is not a unit quaternion [w, x, y, z]"));
    }
    Ok(if (norm - 1.0).abs() < 1e-12 {
        UnitQuaternion::new_unchecked(quat)
    } else {
        UnitQuaternion::new_normalize(quat)
    })
}
