//! `place`: the table plane from the dense depth of one TV keyframe inside a rectangle the user
//! drew, the flat region around it segmented and outlined, the map made metric by a known length,
//! and the virtual object's pose on the plane.
//!
//! Pixels are keyframe pixels (floats, (0, 0) the centre of the top-left pixel); everything
//! else is in the map frame and units (metres once a known length was given).

mod region;

use std::path::PathBuf;

use markerless_geom::robust::{ransac, PlaneEstimator, RansacOptions};
use markerless_geom::{Camera, Plane, Se3};
use markerless_volume::{keyframe_depth, KeyframeDepth, StereoParams, View};
use nalgebra::{Point3, Rotation3, UnitQuaternion, Vector2, Vector3};
use serde::Serialize;

pub use region::{signed_area, simplify, Mask};

use crate::composite::{load_object, Composite, CompositeOptions, Compositor};
use crate::error::StudioError;
use crate::map::StudioMap;

/// The plane a virtual object stands on, found by [`place`] (map frame).
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedPlane {
    /// `normal · X = d`, the normal towards the keyframe's camera.
    pub plane: Plane,
    /// Outline of the flat region, counter-clockwise seen from the normal's side.
    pub polygon: Vec<Vector3<f64>>,
    /// RMS distance of the depth inside the rectangle from the plane (its inliers), map units.
    pub rms: f64,
    /// The TV keyframe it was found in.
    pub keyframe: u32,
}

/// The virtual object and where it stands (map frame).
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedObject {
    /// The OBJ file (absolute, or relative to the map folder).
    pub path: PathBuf,
    /// Object frame (x forward, z up, origin at its bottom centre) to map frame.
    pub world_from_object: Se3,
    /// Map units per OBJ metre.
    pub scale: f64,
}

/// Two keyframe pixels whose rays meet the plane `metres` apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnownLength {
    /// First pixel.
    pub from: Vector2<f64>,
    /// Second pixel.
    pub to: Vector2<f64>,
    /// Their distance on the plane, metres.
    pub metres: f64,
}

/// What the user asked `place` for.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaceRequest {
    /// The TV keyframe (frame index) the pixels are in.
    pub keyframe: u32,
    /// The rectangle on the plane: x, y of its top-left corner, width, height (pixels).
    pub rect: [f64; 4],
    /// The OBJ file (metres, x forward, z up, origin at its bottom centre).
    pub object: PathBuf,
    /// Pixel whose ray meets the plane at the object's origin (default: the region's centroid).
    pub at: Option<Vector2<f64>>,
    /// Pixel whose ray meets the plane in the object's +x direction from its origin (default:
    /// towards the keyframe's camera).
    pub toward: Option<Vector2<f64>>,
    /// A known length that makes the map metric.
    pub known_length: Option<KnownLength>,
    /// Extra rotation of the object about the plane normal, degrees (counter-clockwise seen
    /// from above).
    pub rotate_deg: f64,
}

/// Settings of `place`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaceOptions {
    /// The plane sweep of the keyframe.
    pub stereo: StereoParams,
    /// Seed of the plane RANSAC.
    pub seed: u64,
    /// Pixels within this many standard deviations of the plane belong to the region.
    pub region_sigmas: f64,
    /// Least share of the rectangle's pixels with a depth.
    pub min_depth_share: f64,
    /// Least share of those on one plane.
    pub min_inlier_share: f64,
}

impl Default for PlaceOptions {
    fn default() -> Self {
        Self {
            stereo: StereoParams {
                max_width: 1024,
                planes: 128,
                window: 3,
                neighbours: 2,
                partner_angle_deg: 8.0,
                ..StereoParams::default()
            },
            seed: 0,
            region_sigmas: 3.0,
            min_depth_share: 0.1,
            min_inlier_share: 0.5,
        }
    }
}

/// What `place` found, as `place --json` prints it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlaceReport {
    /// The keyframe.
    pub keyframe: u32,
    /// The keyframes its depth was matched against.
    pub stereo_partners: Vec<u32>,
    /// Pixels of the rectangle (at the depth map's resolution) with a depth.
    pub depth_pixels: usize,
    /// Pixels of the rectangle at the depth map's resolution.
    pub rect_pixels: usize,
    /// Depth pixels on the plane.
    pub plane_inliers: usize,
    /// Unit normal, map frame.
    pub normal: [f64; 3],
    /// Plane offset, map units (metres when metric).
    pub d: f64,
    /// RMS distance of the inliers, map units.
    pub rms: f64,
    /// Standard deviation of the inliers' distances (robust), map units.
    pub sigma: f64,
    /// Vertices of the region's outline.
    pub polygon_vertices: usize,
    /// Area of the region, map units².
    pub area: f64,
    /// Metres per map unit of the map before (`None`: not metric).
    pub metres_per_unit_before: Option<f64>,
    /// Factor the map was rescaled by (the known length), `None` when it was not.
    pub rescaled_by: Option<f64>,
    /// The object's origin, map frame.
    pub object_origin: [f64; 3],
    /// Things the user should know (the map is not metric).
    pub warnings: Vec<String>,
}

/// Finds the plane and region of `request.rect` in its keyframe, makes the map metric when a
/// known length is given and places the object; returns the new map (nothing is written).
pub fn place(
    map: &StudioMap,
    camera: &Camera,
    request: &PlaceRequest,
    options: &PlaceOptions,
) -> Result<(StudioMap, PlaceReport), StudioError> {
    let index = check_request(map, camera, request)?;
    load_object(&request.object)?;
    let views: Vec<View> = map
        .tv
        .frames
        .iter()
        .zip(&map.keyframe_images)
        .map(|(f, (_, image))| View { image: image.clone(), cam_from_world: f.cam_from_world })
        .collect();
    let pose = views[index].cam_from_world;
    let centre = Point3::from(pose.centre());
    let rect = pixel_rect(request.rect, camera);
    let sweep_points = points_in(map, camera, &pose, rect);
    let depth = keyframe_depth(camera, &views, &sweep_points, index, &options.stereo)
        .map_err(|e| StudioError::NoPlane(format!("keyframe {}: {e}", request.keyframe)))?;
    let f = depth.factor;
    let level_rect = rect.map(|v| (v / f).round().max(0.0) as usize);
    let level_rect = [
        level_rect[0],
        level_rect[1],
        level_rect[2].min(depth.width - 1),
        level_rect[3].min(depth.height - 1),
    ];
    let rect_pixels = (level_rect[2] + 1 - level_rect[0]) * (level_rect[3] + 1 - level_rect[1]);
    let inside: Vec<Point3<f64>> = (level_rect[1]..=level_rect[3])
        .flat_map(|y| (level_rect[0]..=level_rect[2]).map(move |x| (x, y)))
        .filter_map(|(x, y)| depth.point(x, y))
        .collect();
    if (inside.len() as f64) < options.min_depth_share * rect_pixels as f64 || inside.len() < 30 {
        return Err(StudioError::NoPlane(format!(
            "only {} of the {rect_pixels} pixels in the rectangle have a depth; draw it over a textured flat surface that other keyframes see too",
            inside.len()
        )));
    }
    // The rectangle gives the plane; the whole flat region around it, a wider base, refines it.
    let first = fit_plane(&inside, &centre, options)?;
    let on_first: Vec<Point3<f64>> = region_points(&depth, &segment(&depth, &first, level_rect, options));
    let fit = fit_plane(&on_first, &centre, options).unwrap_or(first);
    let region = segment(&depth, &fit, level_rect, options);
    let outline = simplify(&region.outline(), 1.0);
    let hit = |px: Vector2<f64>| ray_hit(camera, &pose, &fit.plane, px);
    let mut polygon: Vec<Vector3<f64>> =
        outline.iter().filter_map(|p| hit(Vector2::new(p[0] * f, p[1] * f))).map(|p| p.coords).collect();
    if polygon.len() < 3 {
        return Err(StudioError::NoPlane("the flat region around the rectangle has no outline".into()));
    }
    let (u, v) = plane_basis(&fit.plane.normal);
    let flat: Vec<[f64; 2]> = polygon.iter().map(|p| [p.dot(&u), p.dot(&v)]).collect();
    if signed_area(&flat) < 0.0 {
        polygon.reverse();
    }
    let area = signed_area(&flat).abs();

    // The known length rescales everything, the plane and polygon included.
    let mut out = map.clone();
    let mut warnings = Vec::new();
    let rescaled_by = match &request.known_length {
        Some(k) => {
            let a = hit(k.from).ok_or_else(|| off_plane("--known-length", k.from))?;
            let b = hit(k.to).ok_or_else(|| off_plane("--known-length", k.to))?;
            let units = (b - a).norm();
            if units.is_nan() || units <= 1e-9 * (a - centre).norm() {
                return Err(StudioError::Place {
                    flag: "--known-length",
                    reason:
                        "the two pixels meet the plane at the same point; click two points that far apart"
                            .into(),
                });
            }
            Some(k.metres / units)
        }
        None => {
            if map.metres_per_unit.is_none() {
                warnings.push(
                    "the map is not metric: the object is placed at 1 metre per map unit; pass --known-length for its real size"
                        .to_string(),
                );
            }
            None
        }
    };
    let s = rescaled_by.unwrap_or(1.0);
    if let Some(s) = rescaled_by {
        out = out.scaled(s);
        out.metres_per_unit = Some(1.0);
    }
    let plane = Plane { normal: fit.plane.normal, d: fit.plane.d * s };
    let polygon: Vec<Vector3<f64>> = polygon.iter().map(|p| p * s).collect();
    let scaled_pose = Se3::new(pose.rotation, pose.translation * s);
    let scaled_centre = centre * s;
    let on_plane = |px: Vector2<f64>| ray_hit(camera, &scaled_pose, &plane, px);
    let origin = match request.at {
        Some(px) => on_plane(px).ok_or_else(|| off_plane("--at", px))?,
        None => plane.project(&Point3::from(centroid(&polygon, &plane.normal))),
    };
    let forward = match request.toward {
        Some(px) => on_plane(px).ok_or_else(|| off_plane("--toward", px))? - origin,
        None => scaled_centre - origin,
    };
    let forward = forward - plane.normal * forward.dot(&plane.normal);
    if forward.norm() < 1e-9 * (origin - scaled_centre).norm() {
        return Err(StudioError::Place {
            flag: "--toward",
            reason: "the pixel meets the plane at the object's origin; click a point away from it".into(),
        });
    }
    let x = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(plane.normal),
        request.rotate_deg.to_radians(),
    ) * forward.normalize();
    let z = plane.normal;
    let rotation = Rotation3::from_basis_unchecked(&[x, z.cross(&x), z]);
    let metres_per_unit = out.metres_per_unit.unwrap_or(1.0);
    out.plane =
        Some(PlacedPlane { plane, polygon: polygon.clone(), rms: fit.rms * s, keyframe: request.keyframe });
    out.object = Some(PlacedObject {
        path: request.object.clone(),
        world_from_object: Se3::new(UnitQuaternion::from_rotation_matrix(&rotation), origin.coords),
        scale: 1.0 / metres_per_unit,
    });
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let report = PlaceReport {
        keyframe: request.keyframe,
        stereo_partners: depth.partners.iter().map(|&i| map.tv.frames[i].index).collect(),
        depth_pixels: inside.len(),
        rect_pixels,
        plane_inliers: fit.inliers,
        normal: plane.normal.into(),
        d: plane.d,
        rms: fit.rms * s,
        sigma: fit.sigma * s,
        polygon_vertices: polygon.len(),
        area: area * s * s,
        metres_per_unit_before: map.metres_per_unit,
        rescaled_by,
        object_origin: origin.coords.into(),
        warnings,
    };
    Ok((out, report))
}

/// Keyframe `map.plane.keyframe` with the placed object (its OBJ `parts`) and its shadow: what
/// `place` shows the user.
pub fn preview(
    map: &StudioMap,
    camera: &Camera,
    parts: &[markerless_render::Object],
) -> Result<Composite, StudioError> {
    let plane = map.plane.as_ref().ok_or_else(|| StudioError::Options("the map has no plane yet".into()))?;
    let index = map.tv.frames.iter().position(|f| f.index == plane.keyframe).ok_or_else(|| {
        StudioError::Options(format!("the plane's keyframe {} is not in the map", plane.keyframe))
    })?;
    let compositor = Compositor::new(map, parts, &CompositeOptions::default())?;
    let frame = map.keyframe_images.get(index).map(|(_, image)| image.clone()).ok_or_else(|| {
        StudioError::Options(format!("the map was read without the picture of keyframe {}", plane.keyframe))
    })?;
    Ok(compositor.composite(frame, camera, &map.tv.frames[index].cam_from_world))
}

/// Index of the keyframe in the map after every flag was checked against it.
fn check_request(map: &StudioMap, camera: &Camera, r: &PlaceRequest) -> Result<usize, StudioError> {
    let Some(index) = map.tv.frames.iter().position(|f| f.index == r.keyframe) else {
        let mut near: Vec<u32> = map.tv.frames.iter().map(|f| f.index).collect();
        near.sort_by_key(|&k| (k as i64 - r.keyframe as i64).abs());
        let near: Vec<String> = near.iter().take(4).map(|k| k.to_string()).collect();
        return Err(StudioError::Place {
            flag: "--keyframe",
            reason: format!(
                "frame {} is not a keyframe of the map (MAP/tv/images.txt); the nearest are {}",
                r.keyframe,
                near.join(", ")
            ),
        });
    };
    if map.keyframe_images.get(index).map(|(k, _)| *k) != Some(r.keyframe) {
        return Err(StudioError::Place {
            flag: "--keyframe",
            reason: format!("the map has no picture of keyframe {}; learn the map again", r.keyframe),
        });
    }
    let (w, h) = (camera.width() as f64, camera.height() as f64);
    let [x, y, rw, rh] = r.rect;
    if !(r.rect.iter().all(|v| v.is_finite()) && rw >= 2.0 && rh >= 2.0) {
        return Err(StudioError::Place {
            flag: "--rect",
            reason: format!("{x},{y},{rw},{rh} must be finite with a width and height of at least 2 pixels"),
        });
    }
    if x < -0.5 || y < -0.5 || x + rw > w - 0.5 || y + rh > h - 0.5 {
        return Err(StudioError::Place {
            flag: "--rect",
            reason: format!(
                "{x},{y},{rw},{rh} reaches past keyframe {}'s {w}x{h} picture; draw it inside",
                r.keyframe
            ),
        });
    }
    let inside = |flag: &'static str, p: &Vector2<f64>| {
        if camera.contains(p) {
            Ok(())
        } else {
            Err(StudioError::Place {
                flag,
                reason: format!("pixel {},{} lies outside the {w}x{h} picture", p.x, p.y),
            })
        }
    };
    if let Some(p) = &r.at {
        inside("--at", p)?;
    }
    if let Some(p) = &r.toward {
        inside("--toward", p)?;
    }
    if let Some(k) = &r.known_length {
        inside("--known-length", &k.from)?;
        inside("--known-length", &k.to)?;
        if !(k.metres.is_finite() && k.metres > 0.0) {
            return Err(StudioError::Place {
                flag: "--known-length",
                reason: format!("the length {} m must be a positive number of metres", k.metres),
            });
        }
    }
    if !r.rotate_deg.is_finite() {
        return Err(StudioError::Place {
            flag: "--rotate",
            reason: "must be a finite number of degrees".into(),
        });
    }
    Ok(index)
}

fn off_plane(flag: &'static str, px: Vector2<f64>) -> StudioError {
    StudioError::Place {
        flag,
        reason: format!("the ray of pixel {},{} does not meet the plane; click a point on it", px.x, px.y),
    }
}

/// `[x0, y0, x1, y1]`: the rectangle's inclusive pixel bounds.
fn pixel_rect(rect: [f64; 4], camera: &Camera) -> [f64; 4] {
    let [x, y, w, h] = rect;
    let max = [camera.width() as f64 - 1.0, camera.height() as f64 - 1.0];
    [x.ceil().max(0.0), y.ceil().max(0.0), (x + w).floor().min(max[0]), (y + h).floor().min(max[1])]
}

/// The map points the keyframe sees inside `rect`, or all it sees when fewer than 10 are
/// inside (the sweep's range comes from them).
fn points_in(map: &StudioMap, camera: &Camera, pose: &Se3, rect: [f64; 4]) -> Vec<Vector3<f64>> {
    let seen = |p: &Vector3<f64>| camera.project(&pose.act(p)).filter(|px| camera.contains(px));
    let all: Vec<(Vector3<f64>, Vector2<f64>)> =
        map.tv.points.iter().filter_map(|p| seen(&p.xyz).map(|px| (p.xyz, px))).collect();
    let inside: Vec<Vector3<f64>> = all
        .iter()
        .filter(|(_, px)| px.x >= rect[0] && px.x <= rect[2] && px.y >= rect[1] && px.y <= rect[3])
        .map(|(p, _)| *p)
        .collect();
    if inside.len() >= 10 {
        inside
    } else {
        all.into_iter().map(|(p, _)| p).collect()
    }
}

/// A plane fitted to depth points and the spread of its inliers.
struct PlaneFit {
    plane: Plane,
    inliers: usize,
    rms: f64,
    sigma: f64,
    median_range: f64,
}

/// RANSAC with a threshold of 0.4 % of the median range, then total least squares on the
/// points within `region_sigmas` robust standard deviations, twice.
fn fit_plane(
    points: &[Point3<f64>],
    centre: &Point3<f64>,
    o: &PlaceOptions,
) -> Result<PlaneFit, StudioError> {
    let mut ranges: Vec<f64> = points.iter().map(|p| (p - centre).norm()).collect();
    ranges.sort_by(f64::total_cmp);
    let median_range = ranges[ranges.len() / 2];
    let est = PlaneEstimator::new(points).map_err(|e| StudioError::NoPlane(e.to_string()))?;
    let ransac_options =
        RansacOptions { threshold: 0.004 * median_range, seed: o.seed, ..RansacOptions::default() };
    let found = ransac(&est, &ransac_options).map_err(|e| StudioError::NoPlane(e.to_string()))?;
    let mut plane = found.model;
    let mut inliers: Vec<&Point3<f64>> = found.inliers.iter().map(|&i| &points[i]).collect();
    let mut sigma = ransac_options.threshold;
    for _ in 0..2 {
        let mut dist: Vec<f64> = inliers.iter().map(|p| plane.signed_distance(p).abs()).collect();
        dist.sort_by(f64::total_cmp);
        sigma = 1.4826 * dist[dist.len() / 2];
        let keep: Vec<&Point3<f64>> =
            points.iter().filter(|p| plane.signed_distance(p).abs() <= o.region_sigmas * sigma).collect();
        if keep.len() < 3 {
            break;
        }
        plane = Plane::fit(keep.iter().copied()).unwrap_or(plane);
        inliers = keep;
    }
    if (inliers.len() as f64) < o.min_inlier_share * points.len() as f64 {
        return Err(StudioError::NoPlane(format!(
            "only {:.0} % of the depth inside the rectangle lies on one plane; draw it over a flat surface",
            100.0 * inliers.len() as f64 / points.len() as f64
        )));
    }
    let rms =
        (inliers.iter().map(|p| plane.signed_distance(p).powi(2)).sum::<f64>() / inliers.len() as f64).sqrt();
    Ok(PlaneFit { plane: plane.facing(centre), inliers: inliers.len(), rms, sigma, median_range })
}

/// The flat region: depth pixels within `region_sigmas` (grown with the squared range, as
/// stereo noise grows) of the plane, closed and opened, the component under the rectangle with
/// its holes filled.
fn segment(depth: &KeyframeDepth, fit: &PlaneFit, rect: [usize; 4], o: &PlaceOptions) -> Mask {
    let c = depth.centre();
    let on = Mask::from_fn(depth.width, depth.height, |x, y| {
        depth.point(x, y).is_some_and(|p| {
            let r = (p - c).norm() / fit.median_range;
            fit.plane.signed_distance(&p).abs() <= o.region_sigmas * fit.sigma * r * r
        })
    });
    let radius = (depth.width / 320).max(1);
    let cleaned = on.closed(radius).opened(radius);
    cleaned.component_in(rect).unwrap_or(cleaned).filled()
}

/// The depth points of the pixels of `region`.
fn region_points(depth: &KeyframeDepth, region: &Mask) -> Vec<Point3<f64>> {
    (0..depth.height)
        .flat_map(|y| (0..depth.width).map(move |x| (x, y)))
        .filter(|&(x, y)| region.on[y * depth.width + x])
        .filter_map(|(x, y)| depth.point(x, y))
        .collect()
}

/// Where the ray of keyframe pixel `px` meets `plane`.
fn ray_hit(camera: &Camera, cam_from_world: &Se3, plane: &Plane, px: Vector2<f64>) -> Option<Point3<f64>> {
    let bearing = camera.unproject(&px)?;
    let direction = cam_from_world.rotation.inverse() * bearing;
    plane.intersect(&Point3::from(cam_from_world.centre()), &direction)
}

/// Two unit vectors spanning the plane with normal `n`, (u, v, n) right-handed.
fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let u = n.cross(&helper).normalize();
    (u, n.cross(&u))
}

/// Area centroid of a planar polygon with normal `n`.
fn centroid(polygon: &[Vector3<f64>], n: &Vector3<f64>) -> Vector3<f64> {
    let o = polygon[0];
    let (mut sum, mut area) = (Vector3::zeros(), 0.0);
    for w in polygon[1..].windows(2) {
        let a = 0.5 * (w[0] - o).cross(&(w[1] - o)).dot(n);
        sum += (o + w[0] + w[1]) / 3.0 * a;
        area += a;
    }
    if area.abs() > 0.0 {
        sum / area
    } else {
        polygon.iter().sum::<Vector3<f64>>() / polygon.len() as f64
    }
}
