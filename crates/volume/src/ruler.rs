//! Metric scale from a reference object: a ruler of known length with red end marks lying in
//! view of the walk.
//!
//! It lives in `volume` rather than `sfm` because it needs the keyframe images together with
//! their poses ([`View`]), which is exactly the volume stage's input; `sfm` works on tracks and
//! has no image dependency.
//!
//! Steps: red pixels by hue/saturation/value (robust to shading), 8-connected components with
//! their pixel centroid, association of components across keyframes by a
//! RANSAC over two-view triangulations scored by the keyframes each explains, and multi-view
//! triangulation of each mark's centre from bearings, which gives the ruler's axis line. The
//! ruler's length runs tip to tip: each blob's outermost pixel edge along the imaged axis is
//! back-projected onto the axis line, and each tip is extrapolated to a side-on view (the red
//! end face smears the blob outwards by about its height times cot of the viewing angle). Poses
//! may be in any (up-to-scale) world frame.

use markerless_geom::robust::{ransac, ImageUnits, RansacOptions, Scoring, TriangulationEstimator};
use markerless_geom::triangulate::{reprojection_error, triangulate_multiview};
use markerless_geom::{Camera, Se3};
use markerless_image::RgbImage;
use nalgebra::{Vector2, Vector3};

use crate::input::View;

/// Settings of [`ruler_scale`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RulerParams {
    /// Largest hue distance from pure red (degrees).
    pub max_hue_deg: f64,
    /// Smallest HSV saturation, (max − min) / max.
    pub min_saturation: f64,
    /// Smallest HSV value, max channel / 255.
    pub min_value: f64,
    /// Smallest component area (pixels).
    pub min_area_px: usize,
    /// Largest reprojection error (px) of a detection explained by a mark.
    pub max_reprojection_px: f64,
    /// Smallest angle (rad) between the two rays of an association hypothesis.
    pub min_ray_angle_rad: f64,
    /// Smallest angle (rad) between a keyframe's ray to a mark and the ruler for its tip to count
    /// (the end face's smear grows as cot of it).
    pub min_side_angle_rad: f64,
}

impl Default for RulerParams {
    fn default() -> Self {
        Self {
            max_hue_deg: 25.0,
            min_saturation: 0.5,
            min_value: 0.2,
            min_area_px: 4,
            max_reprojection_px: 3.0,
            min_ray_angle_rad: 2f64.to_radians(),
            min_side_angle_rad: 20f64.to_radians(),
        }
    }
}

/// Why the ruler could not give a scale; every message says what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RulerError {
    /// The ruler length is not a positive number of metres.
    #[error("--ruler-length must be a positive length in metres, is {0}")]
    BadLength(f64),
    /// No keyframe shows a red blob.
    #[error(
        "no red end marks found in any of the {keyframes} keyframes; film the ruler's red ends from a few metres or drop --ruler-length"
    )]
    NoMarks {
        /// Keyframes searched.
        keyframes: usize,
    },
    /// Red blobs were seen but no mark is consistent across two keyframes.
    #[error(
        "red blobs in {keyframes_with_blobs} keyframes, but none is the same point seen from two keyframes; keep both red ends of the ruler in view for several steps of the walk"
    )]
    NotConsistent {
        /// Keyframes with at least one red blob.
        keyframes_with_blobs: usize,
    },
    /// Too few keyframes see a mark from the side to place the ruler's tips.
    #[error(
        "the ruler's ends are seen from the side in only {views:?} keyframes (need 3 each); walk past the ruler broadside"
    )]
    TooFewSideViews {
        /// Side-on keyframes per end.
        views: [usize; 2],
    },
    /// Only one of the two marks was triangulated.
    #[error(
        "only one end of the ruler seen (in {views} keyframes); keep both red ends in view for several steps of the walk"
    )]
    OnlyOneEnd {
        /// Keyframes that see the end found.
        views: usize,
    },
}

/// A red blob in one keyframe.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkBlob {
    /// Index of the keyframe in the input slice.
    pub view: usize,
    /// Pixel centroid (px, pixel (0, 0) is the centre of the top-left pixel).
    pub centroid: Vector2<f64>,
    /// The blob's pixel centres (px).
    pub pixels: Vec<Vector2<f64>>,
}

/// The ruler's scale and geometry, in the poses' world frame ("units").
#[derive(Debug, Clone, PartialEq)]
pub struct RulerScale {
    /// Metres per world unit: ruler length / measured length.
    pub metres_per_unit: f64,
    /// Standard deviation of `metres_per_unit`.
    pub std: f64,
    /// The ruler's tips (world units).
    pub ends: [Vector3<f64>; 2],
    /// Tip-to-tip length (world units).
    pub length_units: f64,
    /// Keyframes that see each mark.
    pub views_per_end: [usize; 2],
    /// Keyframes whose tip measurement was used, per end.
    pub tip_views: [usize; 2],
    /// RMS reprojection error of the mark centres (px).
    pub rmse_px: f64,
}

/// Hue distance from red (degrees), saturation and value of an 8-bit RGB pixel.
fn hsv_redness(p: [u8; 3]) -> (f64, f64, f64) {
    let [r, g, b] = p.map(f64::from);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    if max <= 0.0 || max == min {
        return (180.0, 0.0, max / 255.0);
    }
    let d = max - min;
    let hue = if max == r {
        60.0 * (g - b) / d
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let hue = hue.rem_euclid(360.0);
    (hue.min(360.0 - hue), d / max, max / 255.0)
}

/// Red blobs of one keyframe not touching the image border (a cut blob's centroid is biased).
pub fn red_blobs(image: &RgbImage, view: usize, params: &RulerParams) -> Vec<MarkBlob> {
    let (w, h) = image.size();
    let red: Vec<bool> = image
        .as_slice()
        .iter()
        .map(|&p| {
            let (hue, s, v) = hsv_redness(p);
            hue <= params.max_hue_deg && s >= params.min_saturation && v >= params.min_value
        })
        .collect();
    let mut seen = vec![false; w * h];
    let mut blobs = Vec::new();
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !red[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let (mut pixels, mut border) = (Vec::new(), false);
        while let Some(k) = stack.pop() {
            let (x, y) = (k % w, k / w);
            pixels.push(Vector2::new(x as f64, y as f64));
            border |= x == 0 || y == 0 || x + 1 == w || y + 1 == h;
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let q = ny as usize * w + nx as usize;
                    if red[q] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                }
            }
        }
        if pixels.len() >= params.min_area_px && !border {
            let centroid = pixels.iter().sum::<Vector2<f64>>() / pixels.len() as f64;
            blobs.push(MarkBlob { view, centroid, pixels });
        }
    }
    blobs
}

/// A mark found across keyframes: its centre and the blobs (one per keyframe) it explains.
struct Mark {
    centre: Vector3<f64>,
    blobs: Vec<usize>,
}

/// The blobs (one per keyframe, the closest) that a world point explains within the tolerance.
fn explained(
    x: &Vector3<f64>,
    blobs: &[MarkBlob],
    free: &[bool],
    poses: &[Se3],
    camera: &Camera,
    tol: f64,
) -> Vec<usize> {
    let mut best: Vec<Option<(usize, f64)>> = vec![None; poses.len()];
    for (i, b) in blobs.iter().enumerate().filter(|(i, _)| free[*i]) {
        if poses[b.view].act(x).z <= 0.0 {
            continue;
        }
        let Some(e) = reprojection_error(camera, &poses[b.view], x, &b.centroid) else { continue };
        if e < tol && best[b.view].is_none_or(|(_, be)| e < be) {
            best[b.view] = Some((i, e));
        }
    }
    best.into_iter().flatten().map(|(i, _)| i).collect()
}

/// Seed of the association RANSAC.
const ASSOCIATION_SEED: u64 = 0;

/// The mark explaining the most keyframes among the free blobs: a RANSAC over two-view
/// triangulations of their centroids, refined over the blobs it explains.
fn best_mark(
    blobs: &[MarkBlob],
    bearings: &[Vector3<f64>],
    free: &[bool],
    poses: &[Se3],
    camera: &Camera,
    params: &RulerParams,
) -> Option<Mark> {
    let candidates: Vec<usize> = (0..blobs.len()).filter(|&i| free[i]).collect();
    let views: Vec<Se3> = candidates.iter().map(|&i| poses[blobs[i].view]).collect();
    let rays: Vec<Vector3<f64>> = candidates.iter().map(|&i| bearings[i]).collect();
    let estimator =
        TriangulationEstimator::new(&views, &rays, ImageUnits::of(camera), params.min_ray_angle_rad).ok()?;
    let options = RansacOptions {
        threshold: params.max_reprojection_px,
        scoring: Scoring::InlierCount,
        seed: ASSOCIATION_SEED,
        ..RansacOptions::default()
    };
    let centre = ransac(&estimator, &options).ok()?.model;
    let support = explained(&centre, blobs, free, poses, camera, params.max_reprojection_px);
    if support.len() < 2 {
        return None;
    }
    let mut mark = Mark { centre, blobs: support };
    for _ in 0..3 {
        let ps: Vec<Se3> = mark.blobs.iter().map(|&k| poses[blobs[k].view]).collect();
        let bs: Vec<Vector3<f64>> = mark.blobs.iter().map(|&k| bearings[k]).collect();
        let Ok(x) = triangulate_multiview(&ps, &bs) else { break };
        let support = explained(&x, blobs, free, poses, camera, params.max_reprojection_px);
        if support.len() < 2 {
            break;
        }
        mark = Mark { centre: x, blobs: support };
    }
    Some(mark)
}

/// Position along the axis line `origin + s·axis` (world units) of a blob's outer tip: the
/// outer edge of its outermost pixel along the imaged `outward` direction, back-projected onto
/// the line (closest point to the pixel's ray). `None` when the geometry does not project.
fn tip_position(
    blob: &MarkBlob,
    pose: &Se3,
    camera: &Camera,
    centre: &Vector3<f64>,
    outward: &Vector3<f64>,
    axis: &Vector3<f64>,
    origin: &Vector3<f64>,
) -> Option<f64> {
    let p0 = camera.project(&pose.act(centre))?;
    let p1 = camera.project(&pose.act(&(centre + outward * 1e-3)))?;
    let d = (p1 - p0).try_normalize(1e-15)?;
    let far = blob.pixels.iter().map(|p| p.dot(&d)).fold(f64::NEG_INFINITY, f64::max);
    // The pixel's edge along d, measured from the centroid's foot on the far pixel row.
    let q = blob.centroid + d * (far - blob.centroid.dot(&d) + 0.5 * (d.x.abs() + d.y.abs()));
    let ray_cam = camera.unproject(&q)?;
    let ray = pose.rotation.inverse() * ray_cam;
    let c = pose.centre();
    // Closest point of the line origin + s·axis to the ray c + r·ray.
    let w0 = origin - c;
    let (b, dd, e) = (axis.dot(&ray), axis.dot(&w0), ray.dot(&w0));
    let den = 1.0 - b * b / ray.norm_squared();
    if den <= 1e-9 {
        return None;
    }
    Some((b * e / ray.norm_squared() - dd) / den)
}

/// The tip position seen side-on and its standard error, from `[cot θ, s]` samples (θ: angle
/// between the view ray and the ruler): a red end face of height h lengthens the blob outwards
/// (sign `outward`) by about h·cot θ, so the tip is the intercept of the outward-constrained
/// least-squares line `s = s0 + outward·k·cot θ` (k ≥ 0). Needs three samples.
fn side_on_tip(samples: &[[f64; 2]], outward: f64) -> Option<(f64, f64)> {
    let n = samples.len() as f64;
    if samples.len() < 3 {
        return None;
    }
    let mx = samples.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = samples.iter().map(|p| p[1]).sum::<f64>() / n;
    let sxx = samples.iter().map(|p| (p[0] - mx).powi(2)).sum::<f64>();
    let sxy = samples.iter().map(|p| (p[0] - mx) * (p[1] - my)).sum::<f64>();
    let k = if sxx > 1e-12 { (outward * sxy / sxx).max(0.0) } else { 0.0 };
    let s0 = my - outward * k * mx;
    let rss = samples.iter().map(|p| (p[1] - s0 - outward * k * p[0]).powi(2)).sum::<f64>();
    let var = rss / (n - 2.0);
    let se = (var * (1.0 / n + if sxx > 1e-12 { mx * mx / sxx } else { 0.0 })).sqrt();
    Some((s0, se))
}

/// Finds the ruler's two red end marks in the keyframes, triangulates them and returns the
/// scale `length_m / measured length` with its standard deviation (from the tips' regression
/// standard errors).
pub fn ruler_scale(
    camera: &Camera,
    views: &[View],
    length_m: f64,
    params: &RulerParams,
) -> Result<RulerScale, RulerError> {
    if !(length_m.is_finite() && length_m > 0.0) {
        return Err(RulerError::BadLength(length_m));
    }
    let blobs: Vec<MarkBlob> =
        views.iter().enumerate().flat_map(|(i, v)| red_blobs(&v.image, i, params)).collect();
    let with_blobs = {
        let mut v: Vec<usize> = blobs.iter().map(|b| b.view).collect();
        v.dedup();
        v.len()
    };
    if blobs.is_empty() {
        return Err(RulerError::NoMarks { keyframes: views.len() });
    }
    let poses: Vec<Se3> = views.iter().map(|v| v.cam_from_world).collect();
    let bearings: Vec<Vector3<f64>> =
        blobs.iter().map(|b| camera.unproject(&b.centroid).unwrap_or_else(Vector3::zeros)).collect();
    let mut free: Vec<bool> = bearings.iter().map(|b| b.norm() > 0.0).collect();
    let Some(first) = best_mark(&blobs, &bearings, &free, &poses, camera, params) else {
        return Err(RulerError::NotConsistent { keyframes_with_blobs: with_blobs });
    };
    for &k in &first.blobs {
        free[k] = false;
    }
    let Some(second) = best_mark(&blobs, &bearings, &free, &poses, camera, params) else {
        return Err(RulerError::OnlyOneEnd { views: first.blobs.len() });
    };
    let (a, b) = (first, second);
    let centre_d = (b.centre - a.centre).norm();
    let axis = (b.centre - a.centre) / centre_d;

    // Tips along the axis line from C_a, extrapolated to a side-on view.
    let tips = |mark: &Mark, outward: Vector3<f64>| -> Vec<[f64; 2]> {
        mark.blobs
            .iter()
            .filter_map(|&k| {
                let pose = &poses[blobs[k].view];
                let side = (mark.centre - pose.centre()).normalize().dot(&axis).abs().acos();
                if side < params.min_side_angle_rad {
                    return None;
                }
                let s = tip_position(&blobs[k], pose, camera, &mark.centre, &outward, &axis, &a.centre)?;
                Some([1.0 / side.tan(), s])
            })
            .collect()
    };
    let (tip_a, tip_b) = (tips(&a, -axis), tips(&b, axis));
    let (Some((ta, sa)), Some((tb, sb))) = (side_on_tip(&tip_a, -1.0), side_on_tip(&tip_b, 1.0)) else {
        return Err(RulerError::TooFewSideViews { views: [tip_a.len(), tip_b.len()] });
    };
    let length_units = tb - ta;
    let metres_per_unit = length_m / length_units;
    let sigma_len = (sa * sa + sb * sb).sqrt();

    let sq: Vec<f64> = a
        .blobs
        .iter()
        .map(|&k| (k, &a.centre))
        .chain(b.blobs.iter().map(|&k| (k, &b.centre)))
        .filter_map(|(k, x)| reprojection_error(camera, &poses[blobs[k].view], x, &blobs[k].centroid))
        .map(|e| e * e)
        .collect();
    Ok(RulerScale {
        metres_per_unit,
        std: metres_per_unit * sigma_len / length_units,
        ends: [a.centre + axis * ta, a.centre + axis * tb],
        length_units,
        views_per_end: [a.blobs.len(), b.blobs.len()],
        tip_views: [tip_a.len(), tip_b.len()],
        rmse_px: (sq.iter().sum::<f64>() / sq.len().max(1) as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_redness_separates_red_from_grey_and_orange() {
        let (h, s, v) = hsv_redness([200, 10, 12]);
        assert!(h < 2.0 && s > 0.9 && v > 0.7, "{h} {s} {v}");
        let (_, s, _) = hsv_redness([120, 118, 119]);
        assert!(s < 0.05);
        let (h, _, _) = hsv_redness([230, 140, 20]);
        assert!(h > 25.0, "orange hue {h}");
        let (h, _, _) = hsv_redness([200, 10, 60]);
        assert!((h - 15.8).abs() < 0.1, "crimson hue {h}");
    }

    #[test]
    fn blob_centroid_of_a_drawn_bar_skips_specks_and_cut_blobs() {
        // A 9×3 red bar on grey plus a red speck and a red blob cut by the border.
        let img = RgbImage::from_fn(40, 20, |x, y| {
            if (10..19).contains(&x) && (5..8).contains(&y) || (x, y) == (30, 15) || x < 2 && y < 2 {
                [180, 20, 20]
            } else {
                [128, 128, 128]
            }
        });
        let blobs = red_blobs(&img, 3, &RulerParams::default());
        assert_eq!(blobs.len(), 1, "{blobs:?}");
        let b = &blobs[0];
        assert_eq!((b.view, b.pixels.len()), (3, 27));
        assert!((b.centroid - Vector2::new(14.0, 6.0)).norm() < 1e-12);
    }
}
