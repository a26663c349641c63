//! Loop-candidate retrieval against ground truth: the calibrated Middlebury rings (true viewing
//! directions) and exactly known warps of unrelated real images.

mod common;

use common::*;
use markerless_features::*;
use markerless_image::pyr_down;

/// Few, coarse features keep these tests fast in the dev profile.
fn quick_sift() -> SiftParams {
    SiftParams { upsample: false, max_features: Some(300), ..Default::default() }
}

fn candidates(features: &[SiftFeatures], clusters: usize, params: &LoopParams) -> Vec<Vec<Candidate>> {
    let pooled: Vec<f32> = features.iter().flat_map(|f| f.descriptors.iter().copied()).collect();
    let book =
        Codebook::train(&pooled, SIFT_DIM, &CodebookParams { clusters, ..Default::default() }).unwrap();
    let per_image: Vec<&[f32]> = features.iter().map(|f| f.descriptors.as_slice()).collect();
    loop_candidates(&book.vlad_vectors(&per_image).unwrap(), params).unwrap()
}

/// Angle between the optical axes of two views, degrees.
fn axis_angle(a: &View, b: &View) -> f64 {
    let axis = |v: &View| v.2.rotation.inverse() * nalgebra::Vector3::z();
    axis(a).angle(&axis(b)).to_degrees()
}

#[test]
fn ring_candidates_are_truly_overlapping_views() {
    let (temple, dino) = (ring("templeSparseRing/templeSR"), ring("dinoSparseRing/dinoSR"));
    // Both rings pooled: a candidate is right when it shows the same object from an optical
    // axis within 60°. Temporal neighbours (±1) are excluded, as in a video. Measured: top-1
    // 25/32 = 0.78, top-2 0.66, chance 0.09.
    let views: Vec<(usize, &View)> =
        temple.iter().map(|v| (0, v)).chain(dino.iter().map(|v| (1, v))).collect();
    let features: Vec<SiftFeatures> =
        views.iter().map(|v| sift(&gray(&v.1 .0), &quick_sift()).unwrap()).collect();
    let params = LoopParams { top_k: 2, exclude_window: 1, ..Default::default() };
    let found = candidates(&features, 16, &params);
    let overlapping =
        |i: usize, j: usize| views[i].0 == views[j].0 && axis_angle(views[i].1, views[j].1) < 60.0;
    let (mut right, mut total) = ([0usize; 2], [0usize; 2]);
    for (i, c) in found.iter().enumerate() {
        for (rank, c) in c.iter().enumerate() {
            total[rank] += 1;
            right[rank] += overlapping(i, c.image) as usize;
        }
    }
    let n = views.len();
    let eligible = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).filter(|&(i, j)| i.abs_diff(j) > 1);
    let (pos, all) = eligible.fold((0, 0), |(p, a), (i, j)| (p + overlapping(i, j) as usize, a + 1));
    let chance = pos as f64 / all as f64;
    let top1 = right[0] as f64 / total[0] as f64;
    let top2 = (right[0] + right[1]) as f64 / (total[0] + total[1]) as f64;
    eprintln!("precision top-1 {top1:.3} ({}/{}), top-2 {top2:.3}, chance {chance:.3}", right[0], total[0]);
    assert_eq!(total, [n, n]);
    assert!(top1 >= 0.7, "top-1 precision {top1:.3} (chance {chance:.3})");
    assert!(top2 >= 3.0 * chance, "top-2 precision {top2:.3} (chance {chance:.3})");
}

#[test]
fn warped_copies_rank_above_unrelated_images() {
    let names = [
        "opencv_samples/graf_homography/graf1.png",
        "opencv_samples/aloe_stereo/aloeL.jpg",
        "opencv_samples/basketball_flow/basketball1.png",
        "opencv_samples/rubberwhale_flow/rubberwhale1.png",
    ];
    let paths: Vec<_> = names.iter().map(|n| data(n)).collect();
    let bases: Vec<_> = paths.iter().map(|p| pyr_down(&gray(p))).collect();
    // Image 4k + w is base w under warp k: identity, 20° & ×0.9, −35° & ×1.1 about the centre.
    let warps = [(0.0f32, 1.0f32), (20.0, 0.9), (-35.0, 1.1)];
    let images: Vec<_> = warps
        .iter()
        .flat_map(|&(deg, s)| {
            bases.iter().map(move |b| {
                let centre = [b.width() as f32 / 2.0, b.height() as f32 / 2.0];
                warp(b, &Similarity::about(deg.to_radians(), s, centre))
            })
        })
        .collect();
    let features: Vec<SiftFeatures> = images.iter().map(|im| sift(im, &quick_sift()).unwrap()).collect();
    let found = candidates(&features, 16, &LoopParams { top_k: 2, ..Default::default() });
    for (i, c) in found.iter().enumerate() {
        let mut got: Vec<usize> = c.iter().map(|c| c.image % bases.len()).collect();
        got.dedup();
        assert_eq!(got, vec![i % bases.len()], "image {i}: candidates {c:?}");
    }
}
