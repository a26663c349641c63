//! The published baseline (`--method carve-threshold`): silhouette space carving with colour
//! threshold masks (every RGB channel in 30–120), a component filter (components of at least
//! 15 % of the largest are kept), mask dilation and a voxel grid of about 3 million voxels over
//! the ground plane; a voxel survives only if every keyframe that sees it calls it pile.

use nalgebra::Point3;
use rayon::prelude::*;

use crate::base::GroundPlane;
use crate::error::VolumeError;
use crate::frame::GravityFrame;
use crate::input::Views;
use crate::toe::components;

/// Settings of [`carve_threshold_volume`] (defaults are the published ones).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarveParams {
    /// Inclusive RGB range a pile pixel must satisfy on every channel.
    pub rgb_range: [u8; 2],
    /// Components smaller than this fraction of the largest are dropped.
    pub min_component_fraction: f64,
    /// Dilation radius of the mask (px, square structuring element).
    pub dilation_px: usize,
    /// Approximate number of voxels.
    pub voxels: usize,
}

impl Default for CarveParams {
    fn default() -> Self {
        Self { rgb_range: [30, 120], min_component_fraction: 0.15, dilation_px: 2, voxels: 3_000_000 }
    }
}

/// Pile mask of one keyframe by the colour threshold, component filter and dilation.
pub fn threshold_mask(img: &markerless_image::RgbImage, p: &CarveParams) -> Vec<bool> {
    let (w, h) = img.size();
    let [lo, hi] = p.rgb_range;
    let raw: Vec<bool> = img.as_slice().iter().map(|c| c.iter().all(|&v| (lo..=hi).contains(&v))).collect();
    let comps = components(w, &raw);
    let largest = comps.iter().map(Vec::len).max().unwrap_or(0);
    let mut kept = vec![false; w * h];
    for c in comps.iter().filter(|c| c.len() as f64 >= p.min_component_fraction * largest as f64) {
        for &k in c {
            kept[k] = true;
        }
    }
    let r = p.dilation_px as isize;
    let mut rows = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            rows[y * w + x] = (-r..=r).any(|d| {
                let xx = x as isize + d;
                xx >= 0 && (xx as usize) < w && kept[y * w + xx as usize]
            });
        }
    }
    (0..w * h)
        .map(|k| {
            let (x, y) = (k % w, (k / w) as isize);
            (-r..=r).any(|d| {
                let yy = y + d;
                yy >= 0 && (yy as usize) < h && rows[yy as usize * w + x]
            })
        })
        .collect()
}

/// Carved volume (m³) above `plane` inside the horizontal box `bounds = [a0, a1, b0, b1]` (m)
/// up to `top_m` above the plane.
pub fn carve_threshold_volume(
    views: &Views,
    frame: &GravityFrame,
    plane: &GroundPlane,
    bounds: [f64; 4],
    top_m: f64,
    p: &CarveParams,
) -> Result<f64, VolumeError> {
    views.validate()?;
    let [a0, a1, b0, b1] = bounds;
    let box_volume = (a1 - a0) * (b1 - b0) * top_m;
    if !(box_volume.is_finite() && box_volume > 0.0 && p.voxels > 0) {
        return Err(VolumeError::Setting {
            setting: "carving box",
            value: format!("{bounds:?} × {top_m} m, {} voxels", p.voxels),
            requirement: "a positive volume and voxel count",
        });
    }
    let side = (box_volume / p.voxels as f64).cbrt();
    let (nx, ny, nz) = (
        ((a1 - a0) / side).ceil() as usize,
        ((b1 - b0) / side).ceil() as usize,
        (top_m / side).ceil() as usize,
    );
    let masks: Vec<Vec<bool>> = views.views.par_iter().map(|v| threshold_mask(&v.image, p)).collect();
    let (w, h) = (views.camera.width() as usize, views.camera.height() as usize);
    let kept: usize = (0..nx * ny)
        .into_par_iter()
        .map(|c| {
            let (a, b) = (a0 + (c % nx) as f64 * side + 0.5 * side, b0 + (c / nx) as f64 * side + 0.5 * side);
            let base = plane.height(a, b);
            (0..nz)
                .filter(|&z| {
                    let x: Point3<f64> = frame.to_world(a, b, base + (z as f64 + 0.5) * side);
                    views.views.iter().zip(&masks).all(|(v, m)| {
                        let xc = v.cam_from_world * x;
                        match views.camera.project(&xc.coords).filter(|q| views.camera.contains(q)) {
                            Some(q) => {
                                m[(q.y.round() as usize).min(h - 1) * w + (q.x.round() as usize).min(w - 1)]
                            }
                            None => true,
                        }
                    })
                })
                .count()
        })
        .sum();
    Ok(kept as f64 * side * side * side)
}
