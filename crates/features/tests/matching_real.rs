//! The blocked matrix-product matcher against brute force by definition (every distance in
//! `f64`, sorted) on real SIFT descriptors of neighbouring Middlebury temple photos.

mod common;

use common::*;
use markerless_features::*;

/// Ratio- and mutual-tested matches from exact pairwise distances.
fn by_definition(q: &[f32], t: &[f32], params: &MatchParams) -> Vec<(usize, usize, f64)> {
    let dist = |a: &[f32], b: &[f32]| {
        a.iter().zip(b).map(|(&x, &y)| (x as f64 - y as f64).powi(2)).sum::<f64>().sqrt()
    };
    let (qs, ts): (Vec<&[f32]>, Vec<&[f32]>) = (q.chunks(SIFT_DIM).collect(), t.chunks(SIFT_DIM).collect());
    let column_best: Vec<usize> = ts
        .iter()
        .map(|b| (0..qs.len()).min_by(|&i, &k| dist(qs[i], b).total_cmp(&dist(qs[k], b))).unwrap())
        .collect();
    qs.iter()
        .enumerate()
        .filter_map(|(i, a)| {
            let mut d: Vec<(f64, usize)> = ts.iter().enumerate().map(|(j, b)| (dist(a, b), j)).collect();
            d.sort_by(|x, y| x.0.total_cmp(&y.0));
            let ((best, j), second) = (d[0], d[1].0);
            let ratio_ok = params.ratio >= 1.0 || best < params.ratio as f64 * second;
            let keep = ratio_ok && (!params.mutual || column_best[j] == i);
            keep.then_some((i, j, best))
        })
        .collect()
}

#[test]
fn fast_matcher_equals_brute_force_on_temple_photos() {
    let views = ring("templeSparseRing/templeSR");
    let sift_params = SiftParams::default();
    let a = sift(&gray(&views[0].0), &sift_params).unwrap();
    let b = sift(&gray(&views[1].0), &sift_params).unwrap();
    assert!(a.keypoints.len() > 300 && b.keypoints.len() > 300, "real photos give many features");
    for params in [MatchParams::default(), MatchParams { ratio: 1.0, mutual: false, ..Default::default() }] {
        let fast = match_float(&a.descriptors, &b.descriptors, SIFT_DIM, &params).unwrap();
        let truth = by_definition(&a.descriptors, &b.descriptors, &params);
        assert!(truth.len() > 100, "{} matches by definition", truth.len());
        assert_eq!(
            fast.iter().map(|m| (m.query, m.train)).collect::<Vec<_>>(),
            truth.iter().map(|&(i, j, _)| (i, j)).collect::<Vec<_>>()
        );
        for (m, &(_, _, d)) in fast.iter().zip(&truth) {
            assert!((m.distance as f64 - d).abs() < 1e-4, "distance {} vs {d}", m.distance);
        }
    }
}
