//! Which photo pairs to match (every pair of a small set; neighbours by file name plus VLAD
//! retrieval candidates for a large one), descriptor matching with the ratio and mutual tests,
//! and two-view geometric verification with the known camera; pairs run in parallel.

use markerless_features::{
    exhaustive_pairs, loop_candidates, match_float, sequential_pairs, verify_calibrated, Codebook,
    CodebookParams, LoopParams, TwoViewConfig, SIFT_DIM,
};
use markerless_geom::Camera;
use nalgebra::Vector2;
use rayon::prelude::*;

use super::extract::PhotoFeatures;
use super::graph::PairMatches;
use super::{PhotoSetError, PhotoSetOptions};

/// The pairs to match, sorted: all of them up to `exhaustive_max` photos, else each photo with
/// its `sequential_overlap` successors by name and its `retrieval_top_k` most similar photos
/// by VLAD vector.
pub fn select_pairs(
    photos: &[PhotoFeatures],
    opts: &PhotoSetOptions,
) -> Result<Vec<(usize, usize)>, PhotoSetError> {
    let n = photos.len();
    if n <= opts.exhaustive_max {
        return Ok(exhaustive_pairs(n));
    }
    let mut pairs = sequential_pairs(n, opts.sequential_overlap);
    let retrieval = |source| PhotoSetError::Retrieval { source };
    let all: Vec<f32> = photos.iter().flat_map(|p| p.sift.descriptors.iter().copied()).collect();
    let codebook =
        Codebook::train(&all, SIFT_DIM, &CodebookParams { seed: opts.mapper.seed, ..Default::default() })
            .map_err(retrieval)?;
    // Photos without features have no global vector; they get no retrieval candidates.
    let described: Vec<usize> = (0..n).filter(|&i| !photos[i].sift.descriptors.is_empty()).collect();
    let sets: Vec<&[f32]> = described.iter().map(|&i| photos[i].sift.descriptors.as_slice()).collect();
    let globals = codebook.vlad_vectors(&sets).map_err(retrieval)?;
    let params = LoopParams { top_k: opts.retrieval_top_k, ..LoopParams::default() };
    for (q, candidates) in loop_candidates(&globals, &params).map_err(retrieval)?.into_iter().enumerate() {
        for c in candidates {
            let (a, b) = (described[q], described[c.image]);
            pairs.push((a.min(b), a.max(b)));
        }
    }
    pairs.sort_unstable();
    pairs.dedup();
    Ok(pairs)
}

fn pixels(f: &PhotoFeatures, idx: impl Iterator<Item = usize>) -> Vec<Vector2<f64>> {
    idx.map(|i| Vector2::new(f.sift.keypoints[i].x as f64, f.sift.keypoints[i].y as f64)).collect()
}

/// Matches and verifies one pair; `None` when no geometry explains enough matches.
fn match_pair(
    photos: &[PhotoFeatures],
    (a, b): (usize, usize),
    camera: &Camera,
    opts: &PhotoSetOptions,
) -> Result<Option<PairMatches>, PhotoSetError> {
    let (fa, fb) = (&photos[a], &photos[b]);
    let failed = |what: &'static str| {
        move |source| PhotoSetError::Matching { a: fa.path.clone(), b: fb.path.clone(), what, source }
    };
    let m = match_float(&fa.sift.descriptors, &fb.sift.descriptors, SIFT_DIM, &opts.matching)
        .map_err(failed("descriptor matching"))?;
    if m.len() < opts.verify.min_inliers {
        return Ok(None);
    }
    let x1 = pixels(fa, m.iter().map(|m| m.query));
    let x2 = pixels(fb, m.iter().map(|m| m.train));
    let seed = opts.mapper.seed ^ ((a as u64) << 32 | b as u64);
    let params = markerless_features::VerifyParams { seed, ..opts.verify.clone() };
    let g = verify_calibrated(camera, camera, &x1, &x2, &params).map_err(failed("verification"))?;
    if g.config == TwoViewConfig::Degenerate || g.inliers.len() < opts.verify.min_inliers {
        return Ok(None);
    }
    let matches = g.inliers.iter().map(|&i| (m[i].query as u32, m[i].train as u32)).collect();
    Ok(Some(PairMatches { a, b, matches }))
}

/// The verified matches of every pair in `pairs` that has a geometry; the error of the first
/// failing pair.
pub fn match_pairs(
    photos: &[PhotoFeatures],
    pairs: &[(usize, usize)],
    camera: &Camera,
    opts: &PhotoSetOptions,
) -> Result<Vec<PairMatches>, PhotoSetError> {
    let results: Vec<_> = pairs.par_iter().map(|&p| match_pair(photos, p, camera, opts)).collect();
    let mut verified = Vec::new();
    for r in results {
        verified.extend(r?);
    }
    Ok(verified)
}
