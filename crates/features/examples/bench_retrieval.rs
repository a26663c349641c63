//! Times loop-candidate retrieval on the Middlebury temple and dino rings pooled (32 views) and
//! reports its precision against the true cameras (same object, optical axes within 60°).
//!
//! `cargo run --release -p markerless-features --example bench_retrieval -- <shared/data> [clusters]`

use markerless_features::*;
use markerless_image::load_gray;
use std::path::Path;
use std::time::Instant;

/// Image paths and optical axes (world frame) of one ring's `_par.txt` (P = K [R t]).
fn ring(dir: &Path, prefix: &str) -> Vec<(std::path::PathBuf, [f64; 3])> {
    let par = dir.join(format!("{prefix}_par.txt"));
    let text = std::fs::read_to_string(&par).unwrap_or_else(|e| panic!("{}: {e}", par.display()));
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let r: Vec<f64> = f[16..19].iter().map(|s| s.parse().unwrap()).collect();
            (par.parent().unwrap().join(f[0]), [r[0], r[1], r[2]])
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let data = Path::new(args.get(1).map_or("../shared/data", String::as_str)).join("middlebury_mview");
    let clusters: usize = args.get(2).map_or(16, |s| s.parse().expect("clusters: a whole number"));
    let views: Vec<(usize, std::path::PathBuf, [f64; 3])> =
        [("templeSparseRing/templeSR", 0), ("dinoSparseRing/dinoSR", 1)]
            .iter()
            .flat_map(|&(p, o)| ring(&data, p).into_iter().map(move |(path, axis)| (o, path, axis)))
            .collect();
    let params = SiftParams { upsample: false, max_features: Some(300), ..Default::default() };
    let t = Instant::now();
    let features: Vec<SiftFeatures> =
        views.iter().map(|v| sift(&load_gray(&v.1).unwrap().to_f32(), &params).unwrap()).collect();
    let t_sift = t.elapsed().as_secs_f64() * 1e3;
    let pooled: Vec<f32> = features.iter().flat_map(|f| f.descriptors.iter().copied()).collect();
    let t = Instant::now();
    let book =
        Codebook::train(&pooled, SIFT_DIM, &CodebookParams { clusters, ..Default::default() }).unwrap();
    let t_train = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let per_image: Vec<&[f32]> = features.iter().map(|f| f.descriptors.as_slice()).collect();
    let globals = book.vlad_vectors(&per_image).unwrap();
    let t_vlad = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let found =
        loop_candidates(&globals, &LoopParams { top_k: 2, exclude_window: 1, ..Default::default() }).unwrap();
    let t_query = t.elapsed().as_secs_f64() * 1e3;
    let overlapping = |i: usize, j: usize| {
        let (a, b) = (&views[i], &views[j]);
        let cos = a.2.iter().zip(&b.2).map(|(x, y)| x * y).sum::<f64>();
        a.0 == b.0 && cos.clamp(-1.0, 1.0).acos().to_degrees() < 60.0
    };
    let top1 = found.iter().enumerate().filter(|(i, c)| overlapping(*i, c[0].image)).count();
    let top2 = found
        .iter()
        .enumerate()
        .map(|(i, c)| c.iter().filter(|c| overlapping(i, c.image)).count())
        .sum::<usize>();
    let n = views.len();
    let pairs: Vec<(usize, usize)> =
        (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).filter(|p| p.0.abs_diff(p.1) > 1).collect();
    let chance = pairs.iter().filter(|p| overlapping(p.0, p.1)).count() as f64 / pairs.len() as f64;
    println!(
        "views {n} descriptors {} clusters {clusters} | top-1 {top1}/{n} = {:.3} | top-2 {top2}/{} = {:.3} | chance {chance:.3} | ms: sift {t_sift:.0}, train {t_train:.1}, vlad {t_vlad:.1}, query {t_query:.2}",
        pooled.len() / SIFT_DIM,
        top1 as f64 / n as f64,
        2 * n,
        top2 as f64 / (2 * n) as f64
    );
}
