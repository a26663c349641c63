//! A voting visual hull of the pile, bounding the surface where the walk never saw it.
//!
//! Per keyframe a pile silhouette is derived from the geometry: the height-field columns of the
//! footprint (seen cells from the base up to their measured height, unseen cells at the base)
//! are projected into a downscaled image and filled, then the boundary is refined by a
//! two-class colour model (pile / not pile) learnt from that projection, GrabCut-style, so the
//! mask grows over the part of the pile the stereo missed. A voxel above a footprint column is
//! carved only when at least `votes` keyframes that see it place it outside their silhouette;
//! the hull's top per column is where the uncarved voxels from the base up end.

use markerless_geom::{Camera, Se3};
use markerless_image::RgbImage;
use nalgebra::{Point3, Vector2};
use rayon::prelude::*;

use crate::frame::GravityFrame;
use crate::heightfield::HeightField;
use crate::input::Views;
use crate::pairing::spread_indices;

/// Settings of the silhouettes and the voting hull.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HullParams {
    /// Keyframes whose silhouettes are used, spread evenly along the walk; 0 disables the hull.
    pub views: usize,
    /// Halve the images until they are at most this wide (px) for the silhouettes.
    pub max_width: usize,
    /// Views that must place a voxel outside their silhouette for it to be carved.
    pub votes: usize,
    /// Vertical voxel side (m); horizontally the voxels are the height-field cells.
    pub voxel_m: f64,
    /// Width of the band around the projected geometry the colour model may claim, as a
    /// fraction of the working image height.
    pub band: f64,
    /// Colour-model refinement iterations (re-learn the colours, relabel the band).
    pub iterations: usize,
}

impl Default for HullParams {
    fn default() -> Self {
        Self { views: 48, max_width: 240, votes: 3, voxel_m: 0.05, band: 0.15, iterations: 3 }
    }
}

/// A keyframe's pile silhouette on a downscaled pixel grid.
#[derive(Debug, Clone)]
pub struct Silhouette {
    /// Mask width (px).
    pub width: usize,
    /// Mask height (px).
    pub height: usize,
    /// Full-resolution pixels per mask pixel (a power of two).
    pub factor: usize,
    /// Row-major: pixel shows the pile.
    pub inside: Vec<bool>,
    /// The keyframe's pose, world to camera.
    pub cam_from_world: Se3,
}

impl Silhouette {
    /// Mask pixel of the full-resolution pixel `q`, if inside the mask grid.
    fn pixel(&self, q: &Vector2<f64>) -> Option<usize> {
        let f = self.factor as f64;
        let (x, y) = (((q.x - 0.5 * (f - 1.0)) / f).round(), ((q.y - 0.5 * (f - 1.0)) / f).round());
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    /// `Some(inside)` for a world point the keyframe sees, `None` when it projects outside the
    /// image or lies behind the camera.
    pub fn test(&self, camera: &Camera, x: &Point3<f64>) -> Option<bool> {
        let xc = self.cam_from_world * x;
        let q = camera.project(&xc.coords).filter(|q| camera.contains(q))?;
        self.pixel(&q).map(|k| self.inside[k])
    }
}

/// The measured pile the silhouettes are projected from, on a [`HeightField`] grid.
#[derive(Debug, Clone, Copy)]
pub struct PileGeometry<'a> {
    /// The gravity-aligned frame of the grid.
    pub frame: &'a GravityFrame,
    /// Measured heights (NaN unseen).
    pub field: &'a HeightField,
    /// Base height per cell (m), finite at least on the footprint.
    pub base: &'a [f64],
    /// Footprint cells.
    pub footprint: &'a [bool],
}

impl PileGeometry<'_> {
    /// The footprint's columns as `(a, b, bottom, top)` (m): seen cells from the base to the
    /// median of the seen heights in their 5×5 neighbourhood (exact on a plane; a few outlier
    /// cells, e.g. mismatched horizon pixels at eye height, would raise spikes into every
    /// silhouette), unseen ones flat at the base.
    fn columns(&self) -> Vec<([f64; 2], f64, f64)> {
        let f = self.field;
        (0..self.footprint.len())
            .filter(|&k| self.footprint[k] && self.base[k].is_finite())
            .map(|k| {
                let (i, j) = ((k % f.nx) as isize, (k / f.nx) as isize);
                let mut near: Vec<f64> = Vec::with_capacity(25);
                if f.height[k].is_finite() {
                    for (di, dj) in (-2..=2).flat_map(|dj| (-2..=2).map(move |di| (di, dj))) {
                        let (x, y) = (i + di, j + dj);
                        if x >= 0 && y >= 0 && (x as usize) < f.nx && (y as usize) < f.ny {
                            let h = f.height[y as usize * f.nx + x as usize];
                            if h.is_finite() {
                                near.push(h);
                            }
                        }
                    }
                }
                near.sort_by(|a, b| a.total_cmp(b));
                let top = near.get(near.len() / 2).map_or(self.base[k], |h| h.max(self.base[k]));
                (f.centre(k), self.base[k], top)
            })
            .collect()
    }
}

fn level_of(width: usize, max_width: usize) -> u32 {
    let mut l = 0;
    while (width >> l) > max_width.max(16) {
        l += 1;
    }
    l
}

/// Block mean of `img` over `f × f` pixels (RGB in 0–255), `(w / f) × (h / f)` pixels.
fn downscale(img: &RgbImage, f: usize) -> (usize, usize, Vec<[f32; 3]>) {
    let (w, h) = img.size();
    let (lw, lh) = (w / f, h / f);
    let px = img.as_slice();
    let mut out = vec![[0.0f32; 3]; lw * lh];
    for (k, o) in out.iter_mut().enumerate() {
        let (x0, y0) = ((k % lw) * f, (k / lw) * f);
        let mut s = [0.0f32; 3];
        for y in y0..y0 + f {
            for c in &px[y * w + x0..y * w + x0 + f] {
                for i in 0..3 {
                    s[i] += c[i] as f32;
                }
            }
        }
        *o = s.map(|v| v / (f * f) as f32);
    }
    (lw, lh, out)
}

/// Fills the projection of each column box (the convex hull of its 8 projected corners) into a
/// `w × h` mask at `factor`; boxes with a corner behind the camera are skipped.
fn raster_columns(
    camera: &Camera,
    pose: &Se3,
    frame: &GravityFrame,
    columns: &[([f64; 2], f64, f64)],
    half_cell: f64,
    (w, h, factor): (usize, usize, usize),
) -> Vec<bool> {
    let f = factor as f64;
    let mut mask = vec![false; w * h];
    let mut corners = Vec::with_capacity(8);
    for &([a, b], lo, hi) in columns {
        corners.clear();
        for (da, db, z) in [
            (-1.0, -1.0, lo),
            (1.0, -1.0, lo),
            (1.0, 1.0, lo),
            (-1.0, 1.0, lo),
            (-1.0, -1.0, hi),
            (1.0, -1.0, hi),
            (1.0, 1.0, hi),
            (-1.0, 1.0, hi),
        ] {
            let x = pose * frame.to_world(a + da * half_cell, b + db * half_cell, z);
            let Some(q) = camera.project(&x.coords) else { break };
            corners.push([(q.x - 0.5 * (f - 1.0)) / f, (q.y - 0.5 * (f - 1.0)) / f]);
        }
        if corners.len() < 8 {
            continue;
        }
        let poly = convex_hull(&corners);
        let (x0, x1, y0, y1) = poly.iter().fold(
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
            |(x0, x1, y0, y1), p| (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1])),
        );
        if x1 < -0.5 || y1 < -0.5 || x0 > w as f64 - 0.5 || y0 > h as f64 - 0.5 {
            continue;
        }
        let clampx = |v: f64| v.max(0.0).min(w as f64 - 1.0) as usize;
        let clampy = |v: f64| v.max(0.0).min(h as f64 - 1.0) as usize;
        let (xa, xb, ya, yb) =
            (clampx(x0.round()), clampx(x1.round()), clampy(y0.round()), clampy(y1.round()));
        for y in ya..=yb {
            for x in xa..=xb {
                // Pixels whose centre is inside, and every pixel the box touches at all when
                // it is smaller than a pixel.
                if inside_convex(&poly, [x as f64, y as f64]) || (xa == xb && ya == yb) {
                    mask[y * w + x] = true;
                }
            }
        }
    }
    mask
}

/// Counter-clockwise (in image coordinates, y down) convex hull of a few points.
fn convex_hull(p: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p = p.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross =
        |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        for i in 0..p.len() {
            let q = if pass == 0 { p[i] } else { p[p.len() - 1 - i] };
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Whether `q` lies in the convex polygon `poly` (from [`convex_hull`]), boundary included.
fn inside_convex(poly: &[[f64; 2]], q: [f64; 2]) -> bool {
    if poly.len() < 3 {
        return false;
    }
    (0..poly.len()).all(|i| {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]) >= -1e-9
    })
}

/// City-block (4-neighbour) distance (px) from every pixel to the nearest true pixel of `mask`,
/// by the two-pass transform; `u32::MAX / 2` when the mask is empty.
fn distance_to(mask: &[bool], w: usize, h: usize) -> Vec<u32> {
    let far = u32::MAX / 2;
    let mut d: Vec<u32> = mask.iter().map(|&m| if m { 0 } else { far }).collect();
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            if x > 0 {
                d[k] = d[k].min(d[k - 1] + 1);
            }
            if y > 0 {
                d[k] = d[k].min(d[k - w] + 1);
            }
        }
    }
    for y in (0..h).rev() {
        for x in (0..w).rev() {
            let k = y * w + x;
            if x + 1 < w {
                d[k] = d[k].min(d[k + 1] + 1);
            }
            if y + 1 < h {
                d[k] = d[k].min(d[k + w] + 1);
            }
        }
    }
    d
}

/// Colour histogram bins per channel.
const BINS: usize = 8;

fn bin(c: &[f32; 3]) -> usize {
    let b = |v: f32| ((v / 256.0 * BINS as f32) as usize).min(BINS - 1);
    (b(c[0]) * BINS + b(c[1])) * BINS + b(c[2])
}

/// Log-density per colour bin of the pixels where `select` is true (add-one smoothed).
fn log_histogram(bins: &[usize], select: impl Fn(usize) -> bool) -> Vec<f32> {
    let mut n = vec![1.0f32; BINS * BINS * BINS];
    for (k, &b) in bins.iter().enumerate() {
        if select(k) {
            n[b] += 1.0;
        }
    }
    let total: f32 = n.iter().sum();
    n.iter().map(|v| (v / total).ln()).collect()
}

/// Mean of `v` over the `(2r+1)²` window of each pixel (clipped at the border).
fn box_mean(v: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut rows = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            rows[y * w + x] = v[y * w + x0..=y * w + x1].iter().sum::<f32>() / (x1 - x0 + 1) as f32;
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
        for x in 0..w {
            out[y * w + x] = (y0..=y1).map(|yy| rows[yy * w + x]).sum::<f32>() / (y1 - y0 + 1) as f32;
        }
    }
    out
}

/// True pixels of `cand` connected (8-neighbour) to a true pixel of `seed` (`seed ⊆ cand`).
fn connected_to(seed: &[bool], cand: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut out = seed.to_vec();
    let mut stack: Vec<usize> = (0..seed.len()).filter(|&k| seed[k]).collect();
    while let Some(k) = stack.pop() {
        let (x, y) = ((k % w) as isize, (k / w) as isize);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (xx, yy) = (x + dx, y + dy);
                if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                    continue;
                }
                let q = yy as usize * w + xx as usize;
                if cand[q] && !out[q] {
                    out[q] = true;
                    stack.push(q);
                }
            }
        }
    }
    out
}

/// `mask` with every false 4-connected region of at most `max_px` pixels that does not reach
/// the image border set true.
fn fill_holes(mask: &[bool], w: usize, h: usize, max_px: usize) -> Vec<bool> {
    let free: Vec<bool> = mask.iter().map(|m| !m).collect();
    let mut out = mask.to_vec();
    for hole in crate::toe::components4(w, &free) {
        let open = hole.iter().any(|&k| k % w == 0 || k / w == 0 || k % w == w - 1 || k / w == h - 1);
        if !open && hole.len() <= max_px {
            for k in hole {
                out[k] = true;
            }
        }
    }
    out
}

/// Refines a geometry mask: pixels within `band_px` of it join the pile where a two-class
/// colour model (histograms of the mask's and the rest's colours, re-learnt each iteration)
/// favours the pile over a 5×5 neighbourhood and they connect to the mask; holes of up to
/// 0.5 % of the image are filled. The geometry mask itself is kept.
fn refine(
    colours: &[[f32; 3]],
    w: usize,
    h: usize,
    geometry: &[bool],
    band_px: u32,
    iterations: usize,
) -> Vec<bool> {
    if !geometry.iter().any(|&m| m) {
        return geometry.to_vec();
    }
    let bins: Vec<usize> = colours.iter().map(bin).collect();
    let dist = distance_to(geometry, w, h);
    let band: Vec<bool> = dist.iter().map(|&d| d > 0 && d <= band_px).collect();
    let mut label = geometry.to_vec();
    for it in 0..iterations {
        let fg = log_histogram(&bins, |k| label[k]);
        // The first background model skips the ring next to the geometry, where missed pile is
        // most likely.
        let bg = log_histogram(&bins, |k| !label[k] && (it > 0 || dist[k] > 2));
        let llr: Vec<f32> = bins.iter().map(|&b| (fg[b] - bg[b]).clamp(-5.0, 5.0)).collect();
        let smooth = box_mean(&llr, w, h, 2);
        let cand: Vec<bool> = (0..w * h).map(|k| geometry[k] || (band[k] && smooth[k] > 0.0)).collect();
        let next = connected_to(geometry, &cand, w, h);
        if next == label {
            break;
        }
        label = next;
    }
    fill_holes(&label, w, h, w * h / 200)
}

/// Pile silhouettes of `params.views` keyframes spread along the walk, from the projected
/// geometry refined by the colour model.
pub fn silhouettes(views: &Views, pile: &PileGeometry, params: &HullParams) -> Vec<Silhouette> {
    let cam = &views.camera;
    let factor = 1usize << level_of(cam.width() as usize, params.max_width);
    let columns = pile.columns();
    let half = 0.5 * pile.field.cell_m;
    spread_indices(views.views.len(), params.views)
        .into_par_iter()
        .map(|i| {
            let v = &views.views[i];
            let (w, h, colours) = downscale(&v.image, factor);
            let geometry = raster_columns(cam, &v.cam_from_world, pile.frame, &columns, half, (w, h, factor));
            let band_px = (params.band * h as f64).round().max(1.0) as u32;
            let inside = refine(&colours, w, h, &geometry, band_px, params.iterations);
            Silhouette { width: w, height: h, factor, inside, cam_from_world: v.cam_from_world }
        })
        .collect()
}

/// The columns [`hull_tops`] bounds: cells of a [`HeightField`] grid and where their voxels
/// start and stop.
#[derive(Debug, Clone, Copy)]
pub struct HullColumns<'a> {
    /// The gravity-aligned frame of the grid.
    pub frame: &'a GravityFrame,
    /// The grid.
    pub field: &'a HeightField,
    /// Cells to bound.
    pub cells: &'a [usize],
    /// Per grid cell: height (m) the lowest voxel starts at.
    pub base: &'a [f64],
    /// Per grid cell: height (m) above which the column counts as unbounded.
    pub ceiling: &'a [f64],
}

/// The hull's top height (m, along up) over each of `columns.cells`: voxels of
/// `params.voxel_m` stacked from the base up to the ceiling, the first one whose centre at
/// least `params.votes` silhouettes place outside ends the column at that centre. NaN where the
/// column reaches its ceiling uncarved (the silhouettes do not bound it).
pub fn hull_tops(
    camera: &Camera,
    sils: &[Silhouette],
    columns: &HullColumns,
    params: &HullParams,
) -> Vec<f64> {
    let (voxel, votes) = (params.voxel_m, params.votes.max(1));
    columns
        .cells
        .par_iter()
        .map(|&k| {
            let [a, b] = columns.field.centre(k);
            let mut z = columns.base[k];
            while z < columns.ceiling[k] {
                let x = columns.frame.to_world(a, b, z + 0.5 * voxel);
                let mut out = 0;
                for s in sils {
                    if s.test(camera, &x) == Some(false) {
                        out += 1;
                        if out >= votes {
                            return z + 0.5 * voxel;
                        }
                    }
                }
                z += voxel;
            }
            f64::NAN
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_model_recovers_the_part_of_the_silhouette_the_geometry_missed() {
        // A brownish disc on a greenish textured background; the "geometry" covers only its
        // lower half.
        let (w, h) = (120usize, 90usize);
        let mut rng = 12345u32;
        let mut noise = || {
            rng = rng.wrapping_mul(1_103_515_245).wrapping_add(12345);
            ((rng >> 16) % 40) as f32 - 20.0
        };
        let disc = |x: usize, y: usize| ((x as f64 - 60.0).powi(2) + (y as f64 - 50.0).powi(2)).sqrt() < 25.0;
        let colours: Vec<[f32; 3]> = (0..w * h)
            .map(|k| {
                let n = noise();
                if disc(k % w, k / w) {
                    [150.0 + n, 120.0 + n, 90.0 + n]
                } else {
                    [60.0 + n, 110.0 + n, 50.0 + n]
                }
            })
            .collect();
        let truth: Vec<bool> = (0..w * h).map(|k| disc(k % w, k / w)).collect();
        let geometry: Vec<bool> = (0..w * h).map(|k| truth[k] && k / w >= 50).collect();
        let refined = refine(&colours, w, h, &geometry, 20, 3);
        let (mut both, mut either) = (0, 0);
        for k in 0..w * h {
            both += (refined[k] && truth[k]) as usize;
            either += (refined[k] || truth[k]) as usize;
        }
        let before =
            geometry.iter().filter(|m| **m).count() as f64 / truth.iter().filter(|m| **m).count() as f64;
        let iou = both as f64 / either as f64;
        assert!(before < 0.55, "{before}");
        assert!(iou > 0.95, "IoU {iou}");
    }

    /// Camera at `eye` looking at `target` (x right, y down, z forward), world +z up.
    fn look_at(eye: nalgebra::Vector3<f64>, target: nalgebra::Vector3<f64>) -> Se3 {
        let f = (target - eye).normalize();
        let right = f.cross(&nalgebra::Vector3::z()).normalize();
        let down = f.cross(&right);
        let r = nalgebra::Matrix3::from_rows(&[right.transpose(), down.transpose(), f.transpose()]);
        let rot =
            nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
        Se3::new(rot, -(rot * eye))
    }

    #[test]
    fn voting_hull_contains_the_pile_despite_two_bad_silhouettes() {
        // Paraboloid pile h = 1.8 (1 − r²/4) (m) on z = 0, 24 views on a 7 m circle at 1.6 m.
        let truth = |a: f64, b: f64| (1.8 * (1.0 - (a * a + b * b) / 4.0)).max(0.0);
        let pts: Vec<[f64; 3]> = (0..3600)
            .map(|k| {
                let (a, b) = ((k % 60) as f64 * 0.1 - 2.95, (k / 60) as f64 * 0.1 - 2.95);
                [a, b, truth(a, b)]
            })
            .collect();
        let field = HeightField::from_points(&pts, [-3.0, 3.0, -3.0, 3.0], 0.1, 1);
        let frame = GravityFrame::new(nalgebra::Vector3::z());
        let camera = Camera::pinhole(160, 120, 110.0, 110.0, 79.5, 59.5).unwrap();
        let base = vec![0.0; field.height.len()];
        let footprint: Vec<bool> = field.height.iter().map(|h| *h > 0.0).collect();
        let columns =
            PileGeometry { frame: &frame, field: &field, base: &base, footprint: &footprint }.columns();
        let mut sils: Vec<Silhouette> = (0..24)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 24.0;
                let eye = nalgebra::Vector3::new(7.0 * t.cos(), 7.0 * t.sin(), 1.6);
                let pose = look_at(eye, nalgebra::Vector3::new(0.0, 0.0, 0.6));
                let inside = raster_columns(&camera, &pose, &frame, &columns, 0.05, (160, 120, 1));
                Silhouette { width: 160, height: 120, factor: 1, inside, cam_from_world: pose }
            })
            .collect();
        // Two views lose the pile entirely (a failed segmentation).
        for s in &mut sils[5..7] {
            s.inside.fill(false);
        }
        let cells: Vec<usize> = (0..field.height.len()).filter(|&k| footprint[k]).collect();
        let ceiling = vec![5.0; field.height.len()];
        let columns =
            HullColumns { frame: &frame, field: &field, cells: &cells, base: &base, ceiling: &ceiling };
        let tops = |votes| {
            hull_tops(&camera, &sils, &columns, &HullParams { votes, voxel_m: 0.05, ..HullParams::default() })
        };
        let (robust, naive) = (tops(3), tops(1));
        let mut over = 0.0;
        for (i, &k) in cells.iter().enumerate() {
            let [a, b] = field.centre(k);
            assert!(
                robust[i] >= truth(a, b) - 0.05,
                "cell ({a}, {b}): hull {} below {}",
                robust[i],
                truth(a, b)
            );
            over += robust[i] - truth(a, b);
        }
        // Tight on average: within 15 cm of the surface.
        assert!(over / (cells.len() as f64) < 0.15, "mean overshoot {} m", over / cells.len() as f64);
        // Without voting a single bad view carves the pile away.
        assert!(naive.iter().all(|&t| t == 0.025));
    }

    #[test]
    fn box_projection_fills_the_convex_outline() {
        let poly = convex_hull(&[[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [2.0, 1.0]]);
        assert_eq!(poly.len(), 4);
        assert!(inside_convex(&poly, [2.0, 1.5]) && inside_convex(&poly, [4.0, 3.0]));
        assert!(!inside_convex(&poly, [4.1, 1.0]) && !inside_convex(&poly, [2.0, -0.1]));
    }

    #[test]
    fn distances_and_hole_filling() {
        let (w, h) = (7, 5);
        let mut ring = vec![false; w * h];
        for y in 1..4 {
            for x in 1..6 {
                ring[y * w + x] = !(y == 2 && (2..5).contains(&x));
            }
        }
        assert!(fill_holes(&ring, w, h, 3)[2 * w + 3] && !fill_holes(&ring, w, h, 2)[2 * w + 3]);
        assert!(!fill_holes(&ring, w, h, 100)[0]);
        let d = distance_to(&ring, w, h);
        assert_eq!((d[0], d[2 * w + 3], d[2 * w + 1]), (2, 1, 0));
    }
}
