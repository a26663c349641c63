//! SIFT-class features (Lowe 2004, with OpenCV/VLFeat default parameters): DoG extrema,
//! dominant orientations and 128-d gradient-histogram descriptors, optionally RootSIFT.

mod descriptor;
mod extrema;
mod orientation;
mod select;

use crate::error::{check_finite, check_param};
use crate::scale_space::{Octave, ScaleSpace};
use crate::{FeatureError, Keypoint};
use extrema::{extrema_in_row, ExtremaThresholds, Extremum, BORDER};
use markerless_image::GrayF32Image;
use rayon::prelude::*;

/// Length of a SIFT descriptor.
pub const SIFT_DIM: usize = descriptor::DIM;

/// SIFT detector and descriptor settings (defaults are OpenCV's `SIFT_create()`).
#[derive(Clone, Debug, PartialEq)]
pub struct SiftParams {
    /// Double the image first (octave −1), finding about 4× more small features.
    pub upsample: bool,
    /// Scales per octave.
    pub layers: usize,
    /// Blur of each octave's first image, octave pixels.
    pub sigma: f32,
    /// Minimum DoG contrast times `layers`, 0–1 intensity units (OpenCV `contrastThreshold`).
    pub contrast_threshold: f32,
    /// Maximum ratio of the principal curvatures (Lowe's r).
    pub edge_threshold: f32,
    /// Keep at most this many keypoints (`None`: all), the strongest by response spread over
    /// the image (each cell of a grid of about `max / 8` cells gives its strongest first).
    pub max_features: Option<usize>,
    /// An image with fewer keypoint positions (extrema, each described once per dominant
    /// orientation) than this at `contrast_threshold` gets `min_contrast_threshold` instead
    /// (0: never): weakly textured images then still give enough features.
    pub min_features: usize,
    /// The contrast threshold of images with fewer than `min_features` keypoint positions.
    pub min_contrast_threshold: f32,
    /// Map descriptors to RootSIFT (Arandjelović & Zisserman 2012) instead of plain SIFT.
    pub root_sift: bool,
}

impl Default for SiftParams {
    fn default() -> Self {
        Self {
            upsample: true,
            layers: 3,
            sigma: 1.6,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            max_features: None,
            min_features: 0,
            min_contrast_threshold: 0.0,
            root_sift: true,
        }
    }
}

/// Keypoints and their descriptors, `SIFT_DIM` contiguous `f32` per keypoint (unit L2 norm).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SiftFeatures {
    /// Keypoints in input-image pixels.
    pub keypoints: Vec<Keypoint>,
    /// Row-major descriptors, `keypoints.len() × SIFT_DIM`.
    pub descriptors: Vec<f32>,
}

impl SiftFeatures {
    /// Descriptor of keypoint `i`.
    pub fn descriptor(&self, i: usize) -> &[f32] {
        &self.descriptors[i * SIFT_DIM..(i + 1) * SIFT_DIM]
    }
}

fn check(params: &SiftParams) -> Result<(), FeatureError> {
    let p = params;
    check_param("layers", p.layers as f64, (1..=10).contains(&p.layers), "1 to 10 scales per octave")?;
    check_param("sigma", p.sigma as f64, p.sigma > 0.5, "above the assumed camera blur of 0.5 px")?;
    check_param("contrast_threshold", p.contrast_threshold as f64, p.contrast_threshold >= 0.0, ">= 0")?;
    let floor = p.min_contrast_threshold;
    let ok = (0.0..=p.contrast_threshold).contains(&floor);
    check_param("min_contrast_threshold", floor as f64, ok, "between 0 and contrast_threshold")?;
    check_param("edge_threshold", p.edge_threshold as f64, p.edge_threshold >= 1.0, ">= 1")
}

/// Extrema of one octave whose contrast reaches `contrast`.
fn octave_extrema(octave: &Octave, params: &SiftParams, contrast: f32) -> Vec<Extremum> {
    let th = ExtremaThresholds { contrast, edge: params.edge_threshold, layers: params.layers };
    let h = octave.dog[0].height();
    let rows: Vec<(usize, usize)> =
        (1..=params.layers).flat_map(|l| (BORDER..h - BORDER).map(move |y| (l, y))).collect();
    rows.par_iter().flat_map_iter(|&(l, y)| extrema_in_row(octave, &th, l, y)).collect()
}

/// Keypoints and descriptors of the extrema `extrema` of `octave` (one per dominant orientation).
fn describe_extrema(
    octave: &Octave,
    extrema: &[Extremum],
    params: &SiftParams,
) -> Vec<(Keypoint, [f32; SIFT_DIM])> {
    extrema
        .par_iter()
        .flat_map_iter(|e| {
            let sigma = params.sigma * 2f32.powf((e.layer as f32 + e.layer_offset) / params.layers as f32);
            let img = &octave.gauss[e.layer - 1];
            orientation::dominant_orientations(img, e.x, e.y, sigma).into_iter().map(move |angle| {
                let mut d = [0.0f32; SIFT_DIM];
                descriptor::describe(img, e.x, e.y, angle, sigma, params.root_sift, &mut d);
                let kp = Keypoint {
                    x: e.x * octave.to_input,
                    y: e.y * octave.to_input,
                    size: 2.0 * sigma * octave.to_input,
                    angle,
                    response: e.contrast,
                    octave: octave.index,
                };
                (kp, d)
            })
        })
        .collect()
}

/// Keypoints and descriptors of every octave of `unit` (0–1 intensities): one octave at a
/// time, or, when `params.min_features` may lower the threshold, extrema at the lower
/// threshold over the whole pyramid kept (4/3 of the largest octave), of which those the
/// normal threshold finds are kept if there are enough: exactly what a single search at the
/// chosen threshold finds.
fn features(
    space: &ScaleSpace,
    unit: &GrayF32Image,
    params: &SiftParams,
) -> Vec<(Keypoint, [f32; SIFT_DIM])> {
    let (threshold, floor) = (params.contrast_threshold, params.min_contrast_threshold);
    let octaves = space.octaves(unit, params.upsample);
    if params.min_features == 0 || floor >= threshold {
        return octaves
            .flat_map(|o| {
                let extrema = octave_extrema(&o, params, threshold);
                describe_extrema(&o, &extrema, params)
            })
            .collect();
    }
    let octaves: Vec<Octave> = octaves.collect();
    let candidates: Vec<Vec<Extremum>> = octaves.iter().map(|o| octave_extrema(o, params, floor)).collect();
    let layers = params.layers;
    let strong = candidates.iter().flatten().filter(|e| e.passes(threshold, layers)).count();
    let t = if strong < params.min_features { floor } else { threshold };
    octaves
        .iter()
        .zip(candidates)
        .flat_map(|(o, mut e)| {
            e.retain(|e| e.passes(t, layers));
            describe_extrema(o, &e, params)
        })
        .collect()
}

/// Detects SIFT keypoints in `img` (grey, 0–255) and describes them. Images too small for one
/// octave and featureless images give no features; non-finite pixels are an error.
pub fn sift(img: &GrayF32Image, params: &SiftParams) -> Result<SiftFeatures, FeatureError> {
    check(params)?;
    check_finite(img)?;
    let min_side = 2 * BORDER + 3;
    if img.width().min(img.height()) < min_side {
        return Ok(SiftFeatures::default());
    }
    let unit = img.map(|v| v / 255.0);
    let space = ScaleSpace::new(params.layers, params.sigma, min_side);
    let mut found = features(&space, &unit, params);
    if let Some(max) = params.max_features {
        if found.len() > max {
            let keypoints: Vec<Keypoint> = found.iter().map(|f| f.0).collect();
            let kept = select::spread_strongest(&keypoints, max, img.width(), img.height());
            found = kept.into_iter().map(|i| found[i]).collect();
        }
    }
    let mut out = SiftFeatures {
        keypoints: Vec::with_capacity(found.len()),
        descriptors: Vec::with_capacity(found.len() * SIFT_DIM),
    };
    for (kp, d) in found {
        out.keypoints.push(kp);
        out.descriptors.extend_from_slice(&d);
    }
    Ok(out)
}
