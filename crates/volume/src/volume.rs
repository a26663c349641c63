//! The volume stage end to end: base plane, dense stereo, height field, pile footprint, volume
//! against the chosen base with a 95 % interval, and warnings.

use std::time::Instant;

use markerless_geom::{Camera, Se3};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::base::{fit_ground_plane, BaseChoice, GroundPlane, PlaneFitParams};
use crate::carve::{carve_threshold_volume, CarveParams};
use crate::error::VolumeError;
use crate::frame::GravityFrame;
use crate::heightfield::HeightField;
use crate::hull::{hull_tops, silhouettes, HullColumns, HullParams, PileGeometry};
use crate::input::Views;
use crate::stereo::{dense_points, DensePoint, StereoParams};
use crate::toe::{select_pile, PileRegion, ToeParams};

/// How the volume is measured (`--method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Dense stereo height field integrated over the toe polygon.
    #[default]
    HeightField,
    /// The published baseline: colour-threshold silhouette carving ([`carve_threshold_volume`])
    /// over the footprint's bounding box; its interval holds the scale's uncertainty only.
    CarveThreshold,
}

impl std::str::FromStr for Method {
    type Err = VolumeError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "height-field" => Ok(Self::HeightField),
            "carve-threshold" => Ok(Self::CarveThreshold),
            other => Err(VolumeError::Setting {
                setting: "method",
                value: format!("'{other}'"),
                requirement: "height-field or carve-threshold",
            }),
        }
    }
}

/// Settings of [`estimate_volume`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VolumeParams {
    /// How the volume is measured.
    pub method: Method,
    /// Surface the volume is measured against.
    pub base: BaseChoice,
    /// Ground-plane RANSAC settings.
    pub plane: PlaneFitParams,
    /// Dense stereo settings.
    pub stereo: StereoParams,
    /// Height-field cell side (m); grown automatically if the grid would exceed 250 000 cells.
    pub cell_m: f64,
    /// The pile's certain part and how far its foot is followed.
    pub toe: ToeParams,
    /// Dense points needed for a cell to count as seen.
    pub min_points_per_cell: usize,
    /// Fill enclosed unseen patches with the quadratic through the seen cells within this
    /// distance (m) where it is higher than the harmonic fill; 0 keeps the harmonic fill only.
    pub dome_band_m: f64,
    /// Voting visual hull bounding the unseen cells (`views` 0 disables it).
    pub hull: HullParams,
}

impl Default for VolumeParams {
    fn default() -> Self {
        Self {
            method: Method::HeightField,
            base: BaseChoice::Plane,
            plane: PlaneFitParams::default(),
            stereo: StereoParams::default(),
            cell_m: 0.1,
            toe: ToeParams { threshold_m: 0.1, floor_m: 0.03, search_m: 1.0, min_area_m2: 0.5, at: None },
            min_points_per_cell: 3,
            dome_band_m: 0.6,
            hull: HullParams::default(),
        }
    }
}

/// Something the site manager should know about the measurement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Warning {
    /// The walk does not go all the way round the pile.
    PartialWalk {
        /// Turns around the pile (1 = full circle).
        winding: f64,
    },
    /// The metric scale is poorly observed.
    WeakScale {
        /// Relative standard deviation of the scale.
        rel_sigma: f64,
    },
    /// The pile is cut by the image border in most keyframes.
    PileAtImageBorder {
        /// Fraction of keyframes where the pile leaves the image.
        fraction_of_views: f64,
    },
    /// A large part of the footprint was never seen and is interpolated.
    LargeUnseenArea {
        /// Unseen fraction of the footprint.
        fraction: f64,
    },
    /// The colour-threshold carving baseline is far from the height field on the same data
    /// (its masks missed the pile, or kept the background).
    BaselineDisagrees {
        /// Carved volume, m³.
        carved_m3: f64,
        /// Height-field volume, m³.
        height_field_m3: f64,
    },
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Warning::PartialWalk { winding } => write!(
                f,
                "the walk covers only {:.0}° around the pile; walk a full circle for a reliable volume",
                winding * 360.0
            ),
            Warning::WeakScale { rel_sigma } => write!(
                f,
                "the metric scale is uncertain by {:.1}% (volume by {:.1}%); move the phone more briskly or add a ruler",
                rel_sigma * 100.0,
                rel_sigma * 300.0
            ),
            Warning::PileAtImageBorder { fraction_of_views } => write!(
                f,
                "the pile leaves the image in {:.0}% of the keyframes; walk further away from it",
                fraction_of_views * 100.0
            ),
            Warning::LargeUnseenArea { fraction } => write!(
                f,
                "{:.0}% of the pile's footprint was never seen and is interpolated",
                fraction * 100.0
            ),
            Warning::BaselineDisagrees { carved_m3, height_field_m3 } => write!(
                f,
                "the colour-threshold carving gives {carved_m3:.2} m³ where the height field gives {height_field_m3:.2} m³: its RGB 30–120 masks do not match this pile's colours"
            ),
        }
    }
}

/// A measured pile.
#[derive(Debug, Clone)]
pub struct VolumeEstimate {
    /// Net volume above the base over the footprint (m³).
    pub volume_m3: f64,
    /// 95 % interval of the volume (m³).
    pub ci95_m3: [f64; 2],
    /// Volume of material above the base (m³).
    pub fill_m3: f64,
    /// Volume of voids below the base inside the footprint (m³).
    pub cut_m3: f64,
    /// Net volume against each base choice `[plane, lowest, triangulated]` (m³).
    pub volume_by_base_m3: [f64; 3],
    /// Standard deviation from the scale's uncertainty (m³).
    pub sigma_scale_m3: f64,
    /// Standard deviation from the surface (unseen area, base, method disagreement, noise) (m³).
    pub sigma_surface_m3: f64,
    /// Footprint area (m²).
    pub area_m2: f64,
    /// Highest point above the base (m).
    pub max_height_m: f64,
    /// Seen fraction of the footprint.
    pub seen_fraction: f64,
    /// Base the volume is measured against.
    pub base: BaseChoice,
    /// How the volume was measured.
    pub method: Method,
    /// The fitted ground plane.
    pub plane: GroundPlane,
    /// The gravity-aligned frame of the grid.
    pub frame: GravityFrame,
    /// The measured height field.
    pub field: HeightField,
    /// Surface height per cell with unseen footprint cells interpolated (m; NaN outside the
    /// footprint where unseen).
    pub surface: Vec<f64>,
    /// Base height per footprint cell (m; NaN outside).
    pub base_height: Vec<f64>,
    /// Top of the voting visual hull per cell of the footprint's bounding box (m; NaN outside
    /// it, where the silhouettes do not bound the column, or with the hull disabled).
    pub hull_top: Vec<f64>,
    /// The pile's footprint and toe.
    pub region: PileRegion,
    /// Fused dense points.
    pub dense: Vec<DensePoint>,
    /// Keyframe centres `[a, b, h]` in the gravity frame (m), walk order.
    pub path: Vec<[f64; 3]>,
    /// Per keyframe: whether the pile leaves the image.
    pub pile_at_border: Vec<bool>,
    /// Warnings for the report.
    pub warnings: Vec<Warning>,
    /// Wall time of the phases (s).
    pub timings_s: PhaseTimes,
}

/// Wall time (s) of the phases of [`estimate_volume`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Ground plane fit.
    pub base: f64,
    /// Dense stereo (depth maps, consistency, points).
    pub stereo: f64,
    /// Height field, toe, fill, integration and checks (the hull excluded).
    pub surface: f64,
    /// Silhouettes and the voting visual hull.
    #[serde(default)]
    pub hull: f64,
}

fn percentile_bounds(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let k = v.len() / 50;
    (v[k], v[v.len() - 1 - k])
}

/// Grid bounds `[a0, a1, b0, b1]` covering the walk and the bulk (2–98 %) of the sparse points.
fn grid_bounds(local_points: &[[f64; 3]], path: &[[f64; 3]]) -> [f64; 4] {
    let (mut a, mut b): (Vec<f64>, Vec<f64>) = local_points.iter().map(|p| (p[0], p[1])).unzip();
    let (mut a0, mut a1) = percentile_bounds(&mut a);
    let (mut b0, mut b1) = percentile_bounds(&mut b);
    for p in path {
        a0 = a0.min(p[0]);
        a1 = a1.max(p[0]);
        b0 = b0.min(p[1]);
        b1 = b1.max(p[1]);
    }
    [a0, a1, b0, b1]
}

/// Horizontal box `[a0, a1, b0, b1]` (m) around the true cells of `mask`, grown by `margin_m`.
fn footprint_box(field: &HeightField, mask: &[bool], margin_m: f64) -> [f64; 4] {
    let mut b = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    for k in (0..mask.len()).filter(|&k| mask[k]) {
        let [x, y] = field.centre(k);
        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
    }
    let m = margin_m + 0.5 * field.cell_m;
    [b[0] - m, b[1] + m, b[2] - m, b[3] + m]
}

/// Base height per cell of `mask` for `choice`.
fn base_heights(
    choice: BaseChoice,
    field: &HeightField,
    plane: &GroundPlane,
    region: &PileRegion,
) -> Vec<f64> {
    let ring: Vec<([f64; 2], f64)> = region
        .toe_ring
        .iter()
        .filter(|&&k| field.height[k].is_finite())
        .map(|&k| (field.centre(k), field.height[k]))
        .collect();
    let lowest = ring.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
    (0..field.height.len())
        .map(|k| {
            if !region.mask[k] {
                return f64::NAN;
            }
            let [a, b] = field.centre(k);
            match choice {
                _ if ring.is_empty() => plane.height(a, b),
                BaseChoice::Plane => plane.height(a, b),
                BaseChoice::Lowest => lowest,
                BaseChoice::Triangulated => {
                    let (s, w) = ring.iter().fold((0.0, 0.0), |(s, w), (c, h)| {
                        let wi = 1.0 / ((c[0] - a).powi(2) + (c[1] - b).powi(2)).max(1e-6);
                        (s + wi * h, w + wi)
                    });
                    s / w
                }
            }
        })
        .collect()
}

/// (net, fill, cut) volume (m³) of `surface − base` over the footprint.
fn integrate(surface: &[f64], base: &[f64], mask: &[bool], cell_area: f64) -> (f64, f64, f64) {
    let (mut fill, mut cut) = (0.0, 0.0);
    for k in 0..mask.len() {
        if mask[k] {
            let d = surface[k] - base[k];
            if d > 0.0 {
                fill += d;
            } else {
                cut -= d;
            }
        }
    }
    ((fill - cut) * cell_area, fill * cell_area, cut * cell_area)
}

/// Per keyframe: whether more than 1 % of the footprint's surface points in front of the camera
/// project outside the image.
fn border_views(
    views: &Views,
    frame: &GravityFrame,
    field: &HeightField,
    surface: &[f64],
    mask: &[bool],
) -> Vec<bool> {
    let pts: Vec<Point3<f64>> = (0..mask.len())
        .filter(|&k| mask[k] && surface[k].is_finite())
        .map(|k| {
            let [a, b] = field.centre(k);
            frame.to_world(a, b, surface[k])
        })
        .collect();
    let outside = |cam: &Camera, pose: &Se3| {
        let (mut front, mut out) = (0usize, 0usize);
        for p in &pts {
            let x: Vector3<f64> = (pose * p).coords;
            if x.z <= 0.0 {
                continue;
            }
            front += 1;
            if !cam.project(&x).is_some_and(|q| cam.contains(&q)) {
                out += 1;
            }
        }
        front > 0 && out as f64 > 0.01 * front as f64
    };
    views.views.iter().map(|v| outside(&views.camera, &v.cam_from_world)).collect()
}

/// The voting visual hull's top per cell of the footprint's bounding box (NaN elsewhere): the
/// silhouettes are projected from the seen cells over the ground plane, voxels stack from the
/// plane up to twice the highest seen point plus 0.5 m.
fn visual_hull(
    views: &Views,
    frame: &GravityFrame,
    plane: &GroundPlane,
    field: &HeightField,
    mask: &[bool],
    params: &HullParams,
) -> Vec<f64> {
    let ground: Vec<f64> = (0..field.height.len())
        .map(|k| {
            let [a, b] = field.centre(k);
            plane.height(a, b)
        })
        .collect();
    let seen_top = (0..mask.len())
        .filter(|&k| mask[k] && field.height[k].is_finite())
        .map(|k| field.height[k] - ground[k])
        .fold(0.0, f64::max);
    let pile = PileGeometry { frame, field, base: &ground, footprint: mask };
    let sils = silhouettes(views, &pile, params);
    let [a0, a1, b0, b1] = footprint_box(field, mask, 0.0);
    let cells: Vec<usize> = (0..mask.len())
        .filter(|&k| {
            let [a, b] = field.centre(k);
            (a0..=a1).contains(&a) && (b0..=b1).contains(&b)
        })
        .collect();
    let ceiling: Vec<f64> = ground.iter().map(|g| g + 2.0 * seen_top + 0.5).collect();
    let columns = HullColumns { frame, field, cells: &cells, base: &ground, ceiling: &ceiling };
    let tops = hull_tops(&views.camera, &sils, &columns, params);
    let mut out = vec![f64::NAN; mask.len()];
    for (&k, t) in cells.iter().zip(tops) {
        out[k] = t;
    }
    out
}

/// Measures the pile the walk circles: fits the ground plane to the sparse points, builds the
/// dense height field by multi-view stereo, selects the footprint, and integrates the surface
/// against `params.base`, with a 95 % interval from the scale (V ∝ s³) and the surface.
pub fn estimate_volume(views: &Views, params: &VolumeParams) -> Result<VolumeEstimate, VolumeError> {
    views.validate()?;
    if views.points.len() < 20 {
        return Err(VolumeError::TooFewPoints { given: views.points.len(), needed: 20 });
    }
    if !(params.cell_m.is_finite() && params.cell_m > 0.0) {
        return Err(VolumeError::Setting {
            setting: "cell size (m)",
            value: params.cell_m.to_string(),
            requirement: "positive",
        });
    }
    let frame = GravityFrame::new(views.gravity_up);
    let t0 = Instant::now();
    let plane = fit_ground_plane(&views.points, &frame, &params.plane)?;
    let t1 = Instant::now();
    let path: Vec<[f64; 3]> = views.views.iter().map(|v| frame.to_local(&v.centre().coords)).collect();
    let sparse_local: Vec<[f64; 3]> = views.points.iter().map(|p| frame.to_local(p)).collect();
    let bounds = grid_bounds(&sparse_local, &path);
    let mut cell = params.cell_m;
    while ((bounds[1] - bounds[0]) / cell) * ((bounds[3] - bounds[2]) / cell) > 250_000.0 {
        cell *= 1.25;
    }
    let dense = dense_points(views, &params.stereo)?;
    let t2 = Instant::now();
    let dense_local: Vec<[f64; 3]> = dense.iter().map(|p| frame.to_local(&p.position)).collect();
    let field = HeightField::from_points(&dense_local, bounds, cell, params.min_points_per_cell);
    let above: Vec<f64> = (0..field.height.len())
        .map(|k| {
            field.height[k] - {
                let [a, b] = field.centre(k);
                plane.height(a, b)
            }
        })
        .collect();
    let walk: Vec<[f64; 2]> = path.iter().map(|p| [p[0], p[1]]).collect();
    let region = select_pile(&field, &above, &params.toe, &walk)?;
    let lower = field.filled(&region.mask);
    let mut surface = if params.dome_band_m > 0.0 {
        field.dome_filled(&region.mask, params.dome_band_m, 0.5)
    } else {
        lower.clone()
    };
    let t3 = Instant::now();
    let hull_top = if params.method == Method::HeightField && params.hull.views > 0 {
        visual_hull(views, &frame, &plane, &field, &region.mask, &params.hull)
    } else {
        vec![f64::NAN; field.height.len()]
    };
    let t4 = Instant::now();
    // Unseen footprint cells: the fill, capped by the hull's top (an upper bound; raising the
    // fill towards it overshot on every measured pile but the broadest, bench/volume/README.md);
    // the truth lies between the harmonic fill and the hull.
    let mut unseen_span = vec![f64::NAN; field.height.len()];
    for k in (0..field.height.len()).filter(|&k| region.mask[k] && field.height[k].is_nan()) {
        let upper = hull_top[k];
        if upper.is_finite() {
            surface[k] = surface[k].min(upper);
            unseen_span[k] = (upper - lower[k]).max(0.0);
        }
    }
    let area = cell * cell;
    let by_base = [BaseChoice::Plane, BaseChoice::Lowest, BaseChoice::Triangulated]
        .map(|c| integrate(&surface, &base_heights(c, &field, &plane, &region), &region.mask, area));
    let base_height = base_heights(params.base, &field, &plane, &region);
    let (mut volume, mut fill, mut cut) = integrate(&surface, &base_height, &region.mask, area);

    let inside: Vec<usize> = (0..region.mask.len()).filter(|&k| region.mask[k]).collect();
    let unseen: Vec<usize> = inside.iter().copied().filter(|&k| field.height[k].is_nan()).collect();
    let seen_fraction = 1.0 - unseen.len() as f64 / inside.len().max(1) as f64;
    // Half the span between the bounds where the hull bounds the cell, half its height above
    // the base where nothing does.
    let unseen_sigma: f64 = unseen
        .iter()
        .map(|&k| {
            if unseen_span[k].is_finite() {
                0.5 * unseen_span[k]
            } else {
                0.5 * (surface[k] - base_height[k]).max(0.0)
            }
        })
        .sum::<f64>()
        * area;
    let noise_var: f64 = inside
        .iter()
        .filter(|&&k| field.height[k].is_finite())
        .map(|&k| (1.4826 * field.spread[k]).powi(2) / field.count[k].max(1) as f64)
        .sum::<f64>()
        * area
        * area;
    let footprint = inside.len() as f64 * area;
    let sigma_base = plane.rms_m / (plane.inliers.max(1) as f64).sqrt() * footprint;
    let sigma_method = 0.5 * (by_base[0].0 - by_base[2].0).abs();
    let mut sigma_surface =
        (unseen_sigma.powi(2) + sigma_base.powi(2) + sigma_method.powi(2) + noise_var).sqrt();
    let max_height_m = inside.iter().map(|&k| surface[k] - base_height[k]).fold(0.0, f64::max);
    let mut warnings = Vec::new();
    if params.method == Method::CarveThreshold {
        let box_bounds = footprint_box(&field, &region.mask, 0.5);
        let carved = carve_threshold_volume(
            views,
            &frame,
            &plane,
            box_bounds,
            1.5 * max_height_m.max(0.1),
            &CarveParams::default(),
        )?;
        if (carved - volume).abs() > 0.25 * volume.abs() {
            warnings.push(Warning::BaselineDisagrees { carved_m3: carved, height_field_m3: volume });
        }
        (volume, fill, cut, sigma_surface) = (carved, carved, 0.0, 0.0);
    }
    let sigma_scale = 3.0 * views.scale_rel_sigma * volume.abs();
    let half = 1.96 * (sigma_surface.powi(2) + sigma_scale.powi(2)).sqrt();

    let pile_at_border = border_views(views, &frame, &field, &surface, &region.mask);
    if region.winding < 0.9 {
        warnings.push(Warning::PartialWalk { winding: region.winding });
    }
    if views.scale_rel_sigma > 0.01 {
        warnings.push(Warning::WeakScale { rel_sigma: views.scale_rel_sigma });
    }
    let border_frac = pile_at_border.iter().filter(|b| **b).count() as f64 / pile_at_border.len() as f64;
    if border_frac > 0.5 {
        warnings.push(Warning::PileAtImageBorder { fraction_of_views: border_frac });
    }
    if seen_fraction < 0.8 {
        warnings.push(Warning::LargeUnseenArea { fraction: 1.0 - seen_fraction });
    }
    for w in &warnings {
        tracing::warn!("{w}");
    }
    Ok(VolumeEstimate {
        volume_m3: volume,
        ci95_m3: [volume - half, volume + half],
        fill_m3: fill,
        cut_m3: cut,
        volume_by_base_m3: by_base.map(|v| v.0),
        sigma_scale_m3: sigma_scale,
        sigma_surface_m3: sigma_surface,
        area_m2: footprint,
        max_height_m,
        seen_fraction,
        base: params.base,
        method: params.method,
        plane,
        frame,
        field,
        surface,
        base_height,
        hull_top,
        region,
        dense,
        path,
        pile_at_border,
        warnings,
        timings_s: PhaseTimes {
            base: (t1 - t0).as_secs_f64(),
            stereo: (t2 - t1).as_secs_f64(),
            surface: (t2.elapsed() - (t4 - t3)).as_secs_f64(),
            hull: (t4 - t3).as_secs_f64(),
        },
    })
}
