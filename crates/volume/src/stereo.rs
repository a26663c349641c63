//! Dense multi-view stereo: depth maps of reference keyframes spread along the walk, by plane
//! sweep with windowed ZNCC against stereo partners at a useful triangulation angle, on a
//! downscaled pyramid level, then cross-view consistency filtering between references.
//!
//! Depth is the range along the unit bearing of a pixel (m), so any lens model works. Sweep
//! planes are spheres of constant range around the reference centre, spaced uniformly in inverse
//! range between bounds taken from the sparse points seen by the view.

use markerless_geom::{Camera, Se3};
use markerless_image::{pyr_down, sample_bilinear, GrayF32Image, RgbImage};
use nalgebra::{Point3, Vector2, Vector3};
use rayon::prelude::*;

use crate::error::VolumeError;
use crate::input::{View, Views};
use crate::pairing::{spread_indices, stereo_partners, Viewpoint};

/// Settings of the plane sweep and its filters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoParams {
    /// Halve the images until they are at most this wide (px).
    pub max_width: usize,
    /// Number of range hypotheses per pixel.
    pub planes: usize,
    /// ZNCC window radius (px at the working level; window is `2r+1` square).
    pub window: usize,
    /// Keyframes that get a depth map, spread evenly along the walk.
    pub references: usize,
    /// Stereo partners matched against each reference; also the number of neighbouring
    /// references its depths are checked against.
    pub neighbours: usize,
    /// Triangulation angle (degrees) the stereo partners are chosen for, at the reference's
    /// median scene range.
    pub partner_angle_deg: f64,
    /// Minimum mean ZNCC of the winning hypothesis.
    pub min_zncc: f32,
    /// Minimum grey-level standard deviation in the window (0–255 scale).
    pub min_std: f32,
    /// Relative range tolerance of the cross-view consistency check.
    pub consistency_rel: f64,
    /// Neighbour depth maps that must agree for a pixel to be kept.
    pub min_consistent: usize,
}

impl Default for StereoParams {
    fn default() -> Self {
        Self {
            max_width: 480,
            planes: 48,
            window: 3,
            references: 24,
            neighbours: 2,
            partner_angle_deg: 8.0,
            min_zncc: 0.6,
            min_std: 3.0,
            consistency_rel: 0.015,
            min_consistent: 1,
        }
    }
}

/// A fused dense surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DensePoint {
    /// World position (m).
    pub position: Vector3<f64>,
    /// Colour sampled from its reference keyframe.
    pub colour: [u8; 3],
    /// Index of the reference keyframe.
    pub view: usize,
}

/// One keyframe at the working pyramid level.
struct LevelView {
    gray: GrayF32Image,
    /// World-frame unit ray per working-level pixel (row-major); zero where unprojection fails.
    rays: Vec<Vector3<f32>>,
    pose: Se3,
    centre: Point3<f64>,
    /// Range bounds (m) of the sweep, `None` when too few sparse points are seen.
    range: Option<(f64, f64)>,
}

/// A depth map at the working level: range along the ray (m), 0 where invalid, and the mean
/// ZNCC of the winning hypothesis (0 where invalid).
struct DepthMap {
    range: Vec<f32>,
    score: Vec<f32>,
}

fn level_of(width: usize, max_width: usize) -> u32 {
    let mut l = 0;
    while (width >> l) > max_width.max(16) {
        l += 1;
    }
    l
}

/// Sweep range bounds and median range (m) of the sparse points a pose sees, `None` when it
/// sees fewer than 10.
fn range_bounds(cam: &Camera, points: &[Vector3<f64>], pose: &Se3) -> Option<(f64, f64, f64)> {
    let mut r: Vec<f64> = points
        .iter()
        .filter_map(|p| {
            let x = pose * Point3::from(*p);
            let px = cam.project(&x.coords)?;
            cam.contains(&px).then(|| x.coords.norm())
        })
        .collect();
    if r.len() < 10 {
        return None;
    }
    r.sort_by(|a, b| a.total_cmp(b));
    let lo = r[r.len() / 50];
    let hi = r[r.len() - 1 - r.len() / 50];
    Some((lo * 0.8, r[r.len() / 2], hi * 1.25))
}

fn build_level(camera: &Camera, v: &View, level: u32, range: Option<(f64, f64)>) -> LevelView {
    let mut gray = v.image.to_gray_f32();
    for _ in 0..level {
        gray = pyr_down(&gray);
    }
    let f = (1u32 << level) as f64;
    let world_from_cam = v.cam_from_world.rotation.inverse();
    let (w, h) = gray.size();
    let rays = (0..w * h)
        .map(|k| {
            let px = Vector2::new((k % w) as f64 * f, (k / w) as f64 * f);
            camera.unproject(&px).map_or(Vector3::zeros(), |b| (world_from_cam * b.normalize()).cast())
        })
        .collect();
    LevelView { gray, rays, pose: v.cam_from_world, centre: v.centre(), range }
}

/// Sum over the `(2r+1)²` window of each pixel by prefix sums (f64); NaN where the window
/// leaves the image. `col` holds `(h + 1) · w` values of scratch.
fn box_sum(src: &[f32], w: usize, h: usize, r: usize, col: &mut [f64], out: &mut [f32]) {
    let mut pre = vec![0.0f64; w + 1];
    col[..w].fill(0.0);
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        for x in 0..w {
            pre[x + 1] = pre[x] + row[x] as f64;
        }
        let (done, next) = col.split_at_mut((y + 1) * w);
        let (prev, cur) = (&done[y * w..], &mut next[..w]);
        for x in 0..w {
            let hs = if x < r || x + r >= w { f64::NAN } else { pre[x + r + 1] - pre[x - r] };
            cur[x] = prev[x] + hs;
        }
    }
    for y in 0..h {
        let o = &mut out[y * w..(y + 1) * w];
        if y < r || y + r >= h {
            o.fill(f32::NAN);
            continue;
        }
        let (hi, lo) = (&col[(y + r + 1) * w..(y + r + 2) * w], &col[(y - r) * w..(y - r + 1) * w]);
        for x in 0..w {
            o[x] = (hi[x] - lo[x]) as f32;
        }
    }
}

/// Streaming `(2r+1)²` window sums of four interleaved quantities, with the same f64 prefix-sum
/// arithmetic as [`box_sum`] (so bit-identical results) but one row pass and a ring of `2r + 2`
/// running column sums instead of a whole-image buffer.
struct WindowSums {
    w: usize,
    r: usize,
    /// One input row of the four quantities.
    input: Vec<[f32; 4]>,
    /// Horizontal prefix sums of the current row (`w + 1`).
    pre: Vec<[f64; 4]>,
    /// Column sums of the last `2r + 2` rows of horizontal window sums.
    ring: Vec<[f64; 4]>,
    /// Window sums of one output row, columns `r..w − r`.
    out: Vec<[f64; 4]>,
}

impl WindowSums {
    fn new(w: usize, r: usize) -> Self {
        let inner = w.saturating_sub(2 * r);
        Self {
            w,
            r,
            input: vec![[0.0; 4]; w],
            pre: vec![[0.0; 4]; w + 1],
            ring: vec![[0.0; 4]; (2 * r + 2) * inner],
            out: vec![[0.0; 4]; inner],
        }
    }

    /// Feeds rows `0..h` through `fill(y, row)` and calls `emit(y, r, sums)` for every row `y`
    /// whose window lies inside the image, with the sums of columns `r..w − r`.
    #[inline(always)]
    fn run(
        &mut self,
        h: usize,
        mut fill: impl FnMut(usize, &mut [[f32; 4]]),
        mut emit: impl FnMut(usize, usize, &[[f64; 4]]),
    ) {
        let (w, r) = (self.w, self.r);
        if w <= 2 * r || h <= 2 * r {
            return;
        }
        let inner = w - 2 * r;
        let slots = 2 * r + 2;
        self.ring[..inner].fill([0.0; 4]);
        for t in 0..h {
            fill(t, &mut self.input);
            for x in 0..w {
                let (p, v) = (self.pre[x], self.input[x]);
                self.pre[x + 1] = [0, 1, 2, 3].map(|q| p[q] + v[q] as f64);
            }
            // Column sum row t + 1 = row t + this row's horizontal window sums.
            let (prev, cur) = (t % slots, (t + 1) % slots);
            for i in 0..inner {
                let (hi, lo) = (self.pre[i + 2 * r + 1], self.pre[i]);
                let c = self.ring[prev * inner + i];
                self.ring[cur * inner + i] = [0, 1, 2, 3].map(|q| c[q] + (hi[q] - lo[q]));
            }
            if t >= 2 * r {
                let y = t - r;
                let old = (t + 1 - (2 * r + 1)) % slots;
                for i in 0..inner {
                    let (hi, lo) = (self.ring[cur * inner + i], self.ring[old * inner + i]);
                    self.out[i] = [0, 1, 2, 3].map(|q| hi[q] - lo[q]);
                }
                emit(y, r, &self.out);
            }
        }
    }
}

/// Camera-frame point to working-level pixel: an inlined fast path for undistorted pinholes.
enum LevelProjection<'a> {
    Pinhole { fx: f32, fy: f32, cx: f32, cy: f32 },
    Generic { camera: &'a markerless_geom::Camera, factor: f64 },
}

impl LevelProjection<'_> {
    fn new(camera: &markerless_geom::Camera, factor: f64) -> LevelProjection<'_> {
        let undistorted = matches!(camera.model(), markerless_geom::CameraModel::Pinhole { distortion } if distortion.iter().all(|&k| k == 0.0));
        if undistorted {
            let ((fx, fy), (cx, cy)) = (camera.focal(), camera.principal_point());
            let g = |v: f64| (v / factor) as f32;
            LevelProjection::Pinhole { fx: g(fx), fy: g(fy), cx: g(cx), cy: g(cy) }
        } else {
            LevelProjection::Generic { camera, factor }
        }
    }

    #[inline(always)]
    fn project(&self, x: &Vector3<f32>) -> Option<(f32, f32)> {
        match *self {
            LevelProjection::Pinhole { fx, fy, cx, cy } => {
                (x.z > 1e-6).then(|| (fx * x.x / x.z + cx, fy * x.y / x.z + cy))
            }
            LevelProjection::Generic { camera, factor } => {
                camera.project(&x.cast::<f64>()).map(|q| ((q.x / factor) as f32, (q.y / factor) as f32))
            }
        }
    }
}

/// Plane-sweep depth map of reference `r` against `nbs`. Compiled also for AVX2 + FMA and
/// chosen at run time (same results: no multiply-adds are fused implicitly).
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
fn sweep(
    camera: &Camera,
    levels: &[LevelView],
    r: usize,
    nbs: &[usize],
    p: &StereoParams,
    f: f64,
) -> DepthMap {
    let rv = &levels[r];
    let (w, h) = rv.gray.size();
    let n = w * h;
    let Some((dmin, dmax)) = rv.range.filter(|_| !nbs.is_empty()) else {
        return DepthMap { range: vec![0.0; n], score: vec![0.0; n] };
    };
    let win = ((2 * p.window + 1) * (2 * p.window + 1)) as f32;
    let refi = rv.gray.as_slice();
    let mut tmp = vec![0.0f64; n + w];
    let (mut s_r, mut s_rr) = (vec![0.0f32; n], vec![0.0f32; n]);
    box_sum(refi, w, h, p.window, &mut tmp, &mut s_r);
    let sq: Vec<f32> = refi.iter().map(|v| v * v).collect();
    box_sum(&sq, w, h, p.window, &mut tmp, &mut s_rr);
    let mu_r: Vec<f32> = s_r.iter().map(|s| s / win).collect();
    let sd_r: Vec<f32> = s_rr.iter().zip(&mu_r).map(|(s, m)| (s / win - m * m).max(0.0).sqrt()).collect();
    // Per neighbour: x_nb = b + range · a_p (camera frame of the neighbour).
    let geo: Vec<(Vector3<f32>, Vec<Vector3<f32>>)> = nbs
        .iter()
        .map(|&j| {
            let rot = levels[j].pose.rotation.to_rotation_matrix().matrix().cast::<f32>();
            let b = (levels[j].pose * rv.centre).coords.cast::<f32>();
            (b, rv.rays.iter().map(|ray| rot * ray).collect())
        })
        .collect();
    let planes = p.planes.max(3);
    let mut cost = vec![f32::NAN; planes * n];
    let usable: Vec<bool> = rv.rays.iter().map(|ray| *ray != Vector3::zeros()).collect();
    let proj = LevelProjection::new(camera, f);
    let (mut agg, mut cnt) = (vec![0.0f32; n], vec![0u8; n]);
    let mut scratch = WindowSums::new(w, p.window);
    let inv = |k: usize| 1.0 / dmax + (1.0 / dmin - 1.0 / dmax) * k as f64 / (planes - 1) as f64;
    for k in 0..planes {
        let d = (1.0 / inv(k)) as f32;
        agg.fill(0.0);
        cnt.fill(0);
        for ((b, a), &j) in geo.iter().zip(nbs) {
            let nb = &levels[j].gray;
            // Warped neighbour row `y` as (valid, value, value², value · reference) per pixel.
            let warp_row = |y: usize, out: &mut [[f32; 4]]| {
                let span = y * w..(y + 1) * w;
                for (((o, a), &ok), &r) in
                    out.iter_mut().zip(&a[span.clone()]).zip(&usable[span.clone()]).zip(&refi[span])
                {
                    let x = b + a * d;
                    let sample = match proj.project(&x) {
                        Some((u, v)) if ok => sample_bilinear(nb, u, v),
                        _ => None,
                    };
                    *o = sample.map_or([0.0; 4], |s| [1.0, s, s * s, s * r]);
                }
            };
            scratch.run(h, warp_row, |y, x0, sums| {
                let row = y * w + x0;
                for (i, s) in sums.iter().enumerate() {
                    let px = row + i;
                    let [s_v, s_w, s_ww, s_rw] = s.map(|v| v as f32);
                    let mu_w = s_w / win;
                    let sd_w = (s_ww / win - mu_w * mu_w).max(0.0).sqrt();
                    if !(s_v > win - 0.5 && sd_w >= p.min_std && sd_r[px] >= p.min_std) {
                        continue;
                    }
                    let z = (s_rw / win - mu_r[px] * mu_w) / (sd_r[px] * sd_w);
                    if z.is_finite() {
                        agg[px] += z;
                        cnt[px] += 1;
                    }
                }
            });
        }
        // Plane-major, so this pass writes contiguously.
        for ((c, &a), &m) in cost[k * n..(k + 1) * n].iter_mut().zip(&agg).zip(&cnt) {
            if m as usize == nbs.len() {
                *c = a / m as f32;
            }
        }
    }
    let mut c = vec![0.0f32; planes];
    let (range, score) = (0..n)
        .map(|px| {
            for (k, v) in c.iter_mut().enumerate() {
                *v = cost[k * n + px];
            }
            let (kb, sb) = c.iter().enumerate().filter(|(_, s)| s.is_finite()).fold(
                (0, f32::NEG_INFINITY),
                |acc, (k, &s)| {
                    if s > acc.1 {
                        (k, s)
                    } else {
                        acc
                    }
                },
            );
            if sb < p.min_zncc
                || kb == 0
                || kb + 1 == planes
                || !c[kb - 1].is_finite()
                || !c[kb + 1].is_finite()
            {
                return (0.0, 0.0);
            }
            let (l, m, rr) = (c[kb - 1], sb, c[kb + 1]);
            let den = l - 2.0 * m + rr;
            let off = if den < 0.0 { (0.5 * (l - rr) / den).clamp(-0.5, 0.5) } else { 0.0 };
            let ik = inv(kb) + (inv(kb + 1) - inv(kb)) * off as f64;
            ((1.0 / ik) as f32, sb)
        })
        .unzip();
    DepthMap { range, score }
}

fn colour_at(img: &RgbImage, x: f64, y: f64) -> [u8; 3] {
    let (w, h) = img.size();
    img.get((x.round().max(0.0) as usize).min(w - 1), (y.round().max(0.0) as usize).min(h - 1))
}

fn check(p: &StereoParams) -> Result<(), VolumeError> {
    if p.planes < 3 || p.neighbours == 0 || p.references == 0 {
        return Err(VolumeError::Setting {
            setting: "stereo planes, references, neighbours",
            value: format!("{}, {}, {}", p.planes, p.references, p.neighbours),
            requirement: "at least 3, 1 and 1",
        });
    }
    if !(p.partner_angle_deg.is_finite() && p.partner_angle_deg > 0.0) {
        return Err(VolumeError::Setting {
            setting: "stereo partner angle (degrees)",
            value: p.partner_angle_deg.to_string(),
            requirement: "positive",
        });
    }
    Ok(())
}

/// One keyframe's depth map at the working pyramid level, and what lifts its pixels to the
/// world frame.
#[derive(Debug, Clone)]
pub struct KeyframeDepth {
    /// Working-level width (px).
    pub width: usize,
    /// Working-level height (px).
    pub height: usize,
    /// Keyframe pixels per working-level pixel (a power of two): working pixel (x, y) is
    /// keyframe pixel (x·factor, y·factor).
    pub factor: f64,
    /// Range along each working-level pixel's unit bearing (world units), row-major; 0 where
    /// there is no depth.
    pub range: Vec<f32>,
    /// Mean ZNCC of the winning hypothesis against the partners, in (min_zncc, 1]; 0 where
    /// there is no depth.
    pub score: Vec<f32>,
    /// The stereo partners matched (indices into the views).
    pub partners: Vec<usize>,
    rays: Vec<Vector3<f32>>,
    centre: Point3<f64>,
}

impl KeyframeDepth {
    /// World-frame unit ray of working-level pixel (x, y); `None` outside the image or the lens.
    pub fn ray(&self, x: usize, y: usize) -> Option<Vector3<f64>> {
        let ray = *self.rays.get(y * self.width + x).filter(|_| x < self.width)?;
        (ray != Vector3::zeros()).then(|| ray.cast())
    }

    /// The keyframe's centre (world frame).
    pub fn centre(&self) -> Point3<f64> {
        self.centre
    }

    /// World point of working-level pixel (x, y), `None` where it has no depth.
    pub fn point(&self, x: usize, y: usize) -> Option<Point3<f64>> {
        let range = *self.range.get(y * self.width + x).filter(|&&d| x < self.width && d > 0.0)?;
        Some(self.centre + self.ray(x, y)? * range as f64)
    }
}

/// Plane-sweep depth map of keyframe `reference` of `views` (all taken by `camera`) against
/// `p.neighbours` stereo partners at about `p.partner_angle_deg`, sweeping the range of the
/// sparse `points` (world frame) that it sees: pass the points of the region of interest for a
/// narrow sweep. `p.references` and the consistency settings are not used.
pub fn keyframe_depth(
    camera: &Camera,
    views: &[View],
    points: &[Vector3<f64>],
    reference: usize,
    p: &StereoParams,
) -> Result<KeyframeDepth, VolumeError> {
    check(p)?;
    if reference >= views.len() {
        return Err(VolumeError::Setting {
            setting: "reference keyframe",
            value: reference.to_string(),
            requirement: "an index into the keyframes given",
        });
    }
    let ranges: Vec<Option<(f64, f64, f64)>> =
        views.par_iter().map(|v| range_bounds(camera, points, &v.cam_from_world)).collect();
    let Some((near, _, far)) = ranges[reference] else {
        return Err(VolumeError::NoDepth {
            keyframe: reference,
            reason: "it sees fewer than 10 of the sparse points given; choose a keyframe that sees more of the region",
        });
    };
    let viewpoints: Vec<Viewpoint> =
        views.iter().zip(&ranges).map(|(v, r)| Viewpoint::new(&v.cam_from_world, r.map(|r| r.1))).collect();
    let partners = stereo_partners(&viewpoints, reference, p.neighbours, p.partner_angle_deg.to_radians());
    if partners.is_empty() {
        return Err(VolumeError::NoDepth {
            keyframe: reference,
            reason:
                "no other keyframe sees its scene at a useful angle; film the region from a few more places",
        });
    }
    let level = level_of(camera.width() as usize, p.max_width);
    let f = (1u32 << level) as f64;
    let mut built: Vec<LevelView> = std::iter::once(reference)
        .chain(partners.iter().copied())
        .collect::<Vec<_>>()
        .par_iter()
        .map(|&i| build_level(camera, &views[i], level, (i == reference).then_some((near, far))))
        .collect();
    let nbs: Vec<usize> = (1..built.len()).collect();
    let map = sweep(camera, &built, 0, &nbs, p, f);
    let LevelView { gray, rays, centre, .. } = built.swap_remove(0);
    let (width, height) = gray.size();
    Ok(KeyframeDepth { width, height, factor: f, range: map.range, score: map.score, partners, rays, centre })
}

/// Dense world points: plane-sweep depth maps of `references` keyframes spread along the walk,
/// each against `neighbours` stereo partners at about `partner_angle_deg`, kept where at least
/// `min_consistent` of the `neighbours` nearest other references agree within `consistency_rel`.
pub fn dense_points(views: &Views, p: &StereoParams) -> Result<Vec<DensePoint>, VolumeError> {
    views.validate()?;
    check(p)?;
    let level = level_of(views.camera.width() as usize, p.max_width);
    let f = (1u32 << level) as f64;
    let ranges: Vec<Option<(f64, f64, f64)>> = views
        .views
        .par_iter()
        .map(|v| range_bounds(&views.camera, &views.points, &v.cam_from_world))
        .collect();
    let viewpoints: Vec<Viewpoint> = views
        .views
        .iter()
        .zip(&ranges)
        .map(|(v, r)| Viewpoint::new(&v.cam_from_world, r.map(|r| r.1)))
        .collect();
    let refs = spread_indices(views.views.len(), p.references);
    let target = p.partner_angle_deg.to_radians();
    let partners: Vec<Vec<usize>> =
        refs.iter().map(|&r| stereo_partners(&viewpoints, r, p.neighbours, target)).collect();
    // Working-level images of the references and their partners only.
    let mut needed: Vec<usize> = refs.iter().chain(partners.iter().flatten()).copied().collect();
    needed.sort_unstable();
    needed.dedup();
    let built: Vec<LevelView> = needed
        .par_iter()
        .map(|&i| build_level(&views.camera, &views.views[i], level, ranges[i].map(|r| (r.0, r.2))))
        .collect();
    let slot = |i: usize| needed.binary_search(&i).expect("every used keyframe is built");
    let maps: Vec<DepthMap> = (0..refs.len())
        .into_par_iter()
        .map(|k| {
            let nbs: Vec<usize> = partners[k].iter().map(|&j| slot(j)).collect();
            sweep(&views.camera, &built, slot(refs[k]), &nbs, p, f)
        })
        .collect();
    // Consistency partners: the nearest other references.
    let checks: Vec<Vec<usize>> = (0..refs.len())
        .map(|k| {
            let c = viewpoints[refs[k]].centre;
            let mut o: Vec<(f64, usize)> = (0..refs.len())
                .filter(|&m| m != k)
                .map(|m| ((viewpoints[refs[m]].centre - c).norm(), m))
                .collect();
            o.sort_by(|a, b| a.0.total_cmp(&b.0));
            o.into_iter().take(p.neighbours).map(|(_, m)| m).collect()
        })
        .collect();
    let pts = (0..refs.len())
        .into_par_iter()
        .flat_map_iter(|k| {
            let rv = &built[slot(refs[k])];
            let w = rv.gray.width();
            let (built, maps, checks, refs, slot) = (&built, &maps, &checks, &refs, &slot);
            maps[k].range.iter().enumerate().filter(|(_, d)| **d > 0.0).filter_map(move |(px, &d)| {
                let x = rv.centre + rv.rays[px].cast::<f64>() * d as f64;
                let agree = checks[k]
                    .iter()
                    .filter(|&&m| {
                        let other = &built[slot(refs[m])];
                        let xc = other.pose * x;
                        let Some(q) = views.camera.project(&xc.coords) else { return false };
                        let (qx, qy) = ((q.x / f).round(), (q.y / f).round());
                        let (lw, lh) = other.gray.size();
                        if qx < 0.0 || qy < 0.0 || qx >= lw as f64 || qy >= lh as f64 {
                            return false;
                        }
                        let dj = maps[m].range[qy as usize * lw + qx as usize] as f64;
                        let rho = xc.coords.norm();
                        dj > 0.0 && (dj - rho).abs() < p.consistency_rel * rho
                    })
                    .count();
                (agree >= p.min_consistent).then(|| DensePoint {
                    position: x.coords,
                    colour: colour_at(&views.views[refs[k]].image, (px % w) as f64 * f, (px / w) as f64 * f),
                    view: refs[k],
                })
            })
        })
        .collect();
    Ok(pts)
}
