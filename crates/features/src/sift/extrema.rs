//! Scale-space extrema of the DoG with sub-pixel/sub-scale refinement (quadratic fit of the
//! 3-D Taylor expansion), low-contrast and edge (principal-curvature ratio) rejection.

use crate::scale_space::Octave;
use markerless_image::GrayF32Image;
use nalgebra::{Matrix3, Vector3};

/// Pixels next to an octave border that are never searched.
pub(crate) const BORDER: usize = 5;
/// Most refinement steps before a candidate is dropped.
const MAX_STEPS: usize = 5;

/// A refined extremum in octave coordinates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Extremum {
    /// Sub-pixel column and row in octave pixels.
    pub x: f32,
    /// Sub-pixel row in octave pixels.
    pub y: f32,
    /// Integer DoG layer (1..=layers) whose Gaussian image the descriptor samples.
    pub layer: usize,
    /// Sub-layer offset in [−0.5, 0.5].
    pub layer_offset: f32,
    /// |D(x̂)|, 0–1 intensity units.
    pub contrast: f32,
    /// |D| of the sample the search started from (the pre-threshold's test value).
    pub sample: f32,
}

impl Extremum {
    /// Whether the detector at contrast threshold `contrast` (same `layers`) finds it too.
    pub fn passes(&self, contrast: f32, layers: usize) -> bool {
        self.sample > 0.5 * contrast / layers as f32 && self.contrast * layers as f32 >= contrast
    }
}

/// Thresholds of the detector.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ExtremaThresholds {
    /// Minimum |D(x̂)|·layers (OpenCV `contrastThreshold`).
    pub contrast: f32,
    /// Maximum ratio of principal curvatures (OpenCV `edgeThreshold`, Lowe's r).
    pub edge: f32,
    /// Scales per octave.
    pub layers: usize,
}

/// Is `v` at `(x, y)` of DoG layer `l` strictly beyond `threshold` and no smaller (maxima) or no
/// larger (minima) than its 26 neighbours?
#[inline(always)]
fn is_extremum(dog: &[markerless_image::GrayF32Image], l: usize, x: usize, y: usize, v: f32) -> bool {
    let max = v > 0.0;
    let beyond = |n: f32| if max { n > v } else { n < v };
    // The own layer first: most candidates fail against an in-layer neighbour.
    for img in [&dog[l], &dog[l - 1], &dog[l + 1]] {
        for yy in y - 1..=y + 1 {
            let row = &img.row(yy)[x - 1..=x + 1];
            if beyond(row[0]) || beyond(row[1]) || beyond(row[2]) {
                return false;
            }
        }
    }
    true
}

/// Gradient and Hessian of the DoG at integer `(x, y, l)` by central differences.
#[inline(always)]
fn derivatives(
    dog: &[markerless_image::GrayF32Image],
    l: usize,
    x: usize,
    y: usize,
) -> (Vector3<f32>, Matrix3<f32>) {
    let (prev, cur, next) = (&dog[l - 1], &dog[l], &dog[l + 1]);
    let v = cur.get(x, y);
    let g = Vector3::new(
        0.5 * (cur.get(x + 1, y) - cur.get(x - 1, y)),
        0.5 * (cur.get(x, y + 1) - cur.get(x, y - 1)),
        0.5 * (next.get(x, y) - prev.get(x, y)),
    );
    let dxx = cur.get(x + 1, y) + cur.get(x - 1, y) - 2.0 * v;
    let dyy = cur.get(x, y + 1) + cur.get(x, y - 1) - 2.0 * v;
    let dss = next.get(x, y) + prev.get(x, y) - 2.0 * v;
    let dxy = 0.25
        * (cur.get(x + 1, y + 1) - cur.get(x - 1, y + 1) - cur.get(x + 1, y - 1) + cur.get(x - 1, y - 1));
    let dxs = 0.25 * (next.get(x + 1, y) - next.get(x - 1, y) - prev.get(x + 1, y) + prev.get(x - 1, y));
    let dys = 0.25 * (next.get(x, y + 1) - next.get(x, y - 1) - prev.get(x, y + 1) + prev.get(x, y - 1));
    (g, Matrix3::new(dxx, dxy, dxs, dxy, dyy, dys, dxs, dys, dss))
}

/// Moves a candidate to the quadratic fit's extremum (re-centring on the nearest sample while the
/// offset exceeds half a sample) and applies the contrast and edge tests.
#[inline(always)]
fn refine(
    octave: &Octave,
    th: &ExtremaThresholds,
    mut x: usize,
    mut y: usize,
    mut l: usize,
) -> Option<Extremum> {
    let dog = &octave.dog;
    let sample = dog[l].get(x, y).abs();
    let (w, h) = dog[0].size();
    let mut step = 0;
    let (offset, g) = loop {
        let (g, hess) = derivatives(dog, l, x, y);
        let offset = -hess.lu().solve(&g)?;
        if offset.iter().all(|o| o.abs() < 0.5) {
            break (offset, g);
        }
        step += 1;
        if step >= MAX_STEPS || offset.iter().any(|o| !o.is_finite() || o.abs() > 1e4) {
            return None;
        }
        let (nx, ny, nl) =
            (x as f32 + offset.x.round(), y as f32 + offset.y.round(), l as f32 + offset.z.round());
        if nl < 1.0
            || nl > th.layers as f32
            || nx < BORDER as f32
            || nx >= (w - BORDER) as f32
            || ny < BORDER as f32
            || ny >= (h - BORDER) as f32
        {
            return None;
        }
        (x, y, l) = (nx as usize, ny as usize, nl as usize);
    };
    let contrast = dog[l].get(x, y) + 0.5 * g.dot(&offset);
    if contrast.abs() * (th.layers as f32) < th.contrast {
        return None;
    }
    let (_, hess) = derivatives(dog, l, x, y);
    let (tr, det) = (hess[(0, 0)] + hess[(1, 1)], hess[(0, 0)] * hess[(1, 1)] - hess[(0, 1)] * hess[(0, 1)]);
    if det <= 0.0 || tr * tr * th.edge >= (th.edge + 1.0).powi(2) * det {
        return None;
    }
    Some(Extremum {
        x: x as f32 + offset.x,
        y: y as f32 + offset.y,
        layer: l,
        layer_offset: offset.z,
        contrast: contrast.abs(),
        sample,
    })
}

/// All refined extrema of DoG layer `l` (1..=layers) in row `y` of `octave`.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
pub(crate) fn extrema_in_row(octave: &Octave, th: &ExtremaThresholds, l: usize, y: usize) -> Vec<Extremum> {
    let dog = &octave.dog;
    let w = dog[l].width();
    // Pre-threshold on the raw sample (half the refined contrast), as Lowe and OpenCV do.
    let pre = 0.5 * th.contrast / th.layers as f32;
    let mut out = Vec::new();
    let mut flags = [false; CHUNK];
    let mut x0 = BORDER;
    while x0 < w - BORDER {
        let n = CHUNK.min(w - BORDER - x0);
        in_layer_candidates(&dog[l], x0, y, pre, &mut flags[..n]);
        for (i, _) in flags[..n].iter().enumerate().filter(|(_, &f)| f) {
            let x = x0 + i;
            if is_extremum(dog, l, x, y, dog[l].get(x, y)) {
                out.extend(refine(octave, th, x, y, l));
            }
        }
        x0 += n;
    }
    out
}

/// Pixels scanned per pass of [`in_layer_candidates`].
const CHUNK: usize = 64;

/// Marks the pixels `x0 + i` of row `y` of `img` beyond `±pre` that are no smaller (positive)
/// or no larger (negative) than their 8 neighbours in the same layer: a necessary condition
/// for a scale-space extremum, tested in a loop over shifted rows that vectorises.
#[inline(always)]
fn in_layer_candidates(img: &GrayF32Image, x0: usize, y: usize, pre: f32, flags: &mut [bool]) {
    let n = flags.len();
    let (up, row, down) = (img.row(y - 1), img.row(y), img.row(y + 1));
    fn s(r: &[f32], start: usize, n: usize) -> &[f32] {
        &r[start..start + n]
    }
    let s = |r, d: usize| s(r, x0 + d - 1, n);
    let (ul, uc, ur, l, c, r, dl, dc, dr) =
        (s(up, 0), s(up, 1), s(up, 2), s(row, 0), s(row, 1), s(row, 2), s(down, 0), s(down, 1), s(down, 2));
    for i in 0..n {
        let v = c[i];
        let hi = ul[i].max(uc[i]).max(ur[i]).max(l[i]).max(r[i]).max(dl[i]).max(dc[i]).max(dr[i]);
        let lo = ul[i].min(uc[i]).min(ur[i]).min(l[i]).min(r[i]).min(dl[i]).min(dc[i]).min(dr[i]);
        flags[i] = (v > pre && v >= hi) | (v < -pre && v <= lo);
    }
}
