//! Brute-force descriptor matching with the mutual-nearest-neighbour and Lowe ratio tests:
//! L2 distances from contiguous `f32` rows (blocks of dot products as one matrix product,
//! against precomputed norms) or Hamming distances of 256-bit strings (popcount). Blocks of
//! queries run in parallel; the result is deterministic.

use crate::error::check_param;
use crate::{BinaryDescriptor, FeatureError};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;
use std::ops::Range;

/// A correspondence between query descriptor `query` and train descriptor `train`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Index into the query set.
    pub query: usize,
    /// Index into the train set.
    pub train: usize,
    /// Descriptor distance (L2, or Hamming bits for binary descriptors).
    pub distance: f32,
}

/// Which nearest neighbours become matches.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchParams {
    /// Lowe's ratio: keep a match only if its distance is below `ratio` × the second-nearest
    /// distance (1 disables the test).
    pub ratio: f32,
    /// Keep a match only if the query is also the train descriptor's nearest neighbour.
    pub mutual: bool,
    /// Reject matches farther than this distance.
    pub max_distance: f32,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self { ratio: 0.8, mutual: true, max_distance: f32::INFINITY }
    }
}

/// Number of differing bits of two 256-bit descriptors.
#[inline(always)]
pub fn hamming(a: &BinaryDescriptor, b: &BinaryDescriptor) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
}

/// Query rows handled together: one distance block is `BLOCK` × train rows.
const BLOCK: usize = 64;

/// A descriptor set that can list the distances of a block of its rows to every row of another.
trait Metric: Sync {
    fn len(&self) -> usize;
    /// Distances of rows `rows` of `self` to every row of `train`, row-major into `out`
    /// (`rows.len()` × `train.len()`).
    fn distances(&self, rows: Range<usize>, train: &Self, out: &mut [f32]);
}

/// Row-major float descriptors with their squared norms.
struct FloatRows<'a> {
    data: &'a [f32],
    dim: usize,
    norms: Vec<f32>,
}

impl<'a> FloatRows<'a> {
    fn new(data: &'a [f32], dim: usize) -> Self {
        let norms = data.par_chunks_exact(dim).map(|r| r.iter().map(|x| x * x).sum()).collect();
        Self { data, dim, norms }
    }
}

impl Metric for FloatRows<'_> {
    fn len(&self) -> usize {
        self.norms.len()
    }

    /// ‖q − t‖ = √(‖q‖² + ‖t‖² − 2 q·t), the dot products of the block as one matrix product.
    fn distances(&self, rows: Range<usize>, train: &Self, out: &mut [f32]) {
        let (m, n) = (rows.len(), train.len());
        let q =
            MatRef::from_row_major_slice(&self.data[rows.start * self.dim..rows.end * self.dim], m, self.dim);
        let t = MatRef::from_row_major_slice(train.data, n, self.dim);
        let dots = MatMut::from_row_major_slice_mut(&mut out[..m * n], m, n);
        matmul(dots, Accum::Replace, q, t.transpose(), -2.0f32, Par::Seq);
        for (row, &nq) in out.chunks_exact_mut(n).zip(&self.norms[rows]) {
            for (o, &nt) in row.iter_mut().zip(&train.norms) {
                *o = (nq + nt + *o).max(0.0).sqrt();
            }
        }
    }
}

impl Metric for [BinaryDescriptor] {
    fn len(&self) -> usize {
        <[BinaryDescriptor]>::len(self)
    }

    fn distances(&self, rows: Range<usize>, train: &Self, out: &mut [f32]) {
        hamming_block(&self[rows], train, out);
    }
}

/// Hamming distances of every `query` row to every `train` row, row-major into `out`.
/// Compiled also for AVX-512 with its vector bit count and for AVX2 with `popcnt`, chosen at run
/// time (the baseline x86-64 build counts bits without an instruction for it).
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512bw+avx512vl+avx512dq+avx512vpopcntdq+popcnt",
    "x86_64+avx2+popcnt"
))]
fn hamming_block(query: &[BinaryDescriptor], train: &[BinaryDescriptor], out: &mut [f32]) {
    for (q, row) in query.iter().zip(out.chunks_exact_mut(train.len())) {
        for (o, t) in row.iter_mut().zip(train) {
            *o = hamming(q, t) as f32;
        }
    }
}

/// Nearest and second-nearest train rows of one query.
#[derive(Clone, Copy)]
struct Nearest {
    best: f32,
    index: usize,
    second: f32,
}

/// Per-train nearest query `(distance, index)`, ties to the lower index.
type ColumnBest = Vec<(f32, usize)>;

fn merge_columns(mut a: ColumnBest, b: ColumnBest) -> ColumnBest {
    for (x, y) in a.iter_mut().zip(b) {
        if y.0 < x.0 || (y.0 == x.0 && y.1 < x.1) {
            *x = y;
        }
    }
    a
}

fn match_sets<M: Metric + ?Sized>(query: &M, train: &M, params: &MatchParams) -> Vec<Match> {
    let (nq, nt) = (query.len(), train.len());
    if nt == 0 || nq == 0 {
        return Vec::new();
    }
    let empty_columns = || vec![(f32::INFINITY, usize::MAX); nt];
    let (rows, columns) = (0..nq.div_ceil(BLOCK))
        .into_par_iter()
        .fold(
            || (Vec::new(), empty_columns(), vec![0.0f32; BLOCK * nt]),
            |(mut rows, mut columns, mut buf): (Vec<Nearest>, ColumnBest, Vec<f32>), b| {
                let block = b * BLOCK..((b + 1) * BLOCK).min(nq);
                query.distances(block.clone(), train, &mut buf);
                for (i, dists) in block.zip(buf.chunks_exact(nt)) {
                    let mut n = Nearest { best: f32::INFINITY, index: 0, second: f32::INFINITY };
                    for (j, (&d, column)) in dists.iter().zip(columns.iter_mut()).enumerate() {
                        if d < n.second {
                            if d < n.best {
                                n = Nearest { best: d, index: j, second: n.best };
                            } else {
                                n.second = d;
                            }
                        }
                        if d < column.0 {
                            *column = (d, i);
                        }
                    }
                    rows.push(n);
                }
                (rows, columns, buf)
            },
        )
        .map(|(rows, columns, _)| (rows, columns))
        .reduce(
            || (Vec::new(), empty_columns()),
            |(mut ra, ca), (rb, cb)| {
                ra.extend(rb);
                (ra, merge_columns(ca, cb))
            },
        );
    rows.into_iter()
        .enumerate()
        .filter(|(i, n)| {
            let ratio_ok = params.ratio >= 1.0 || !n.second.is_finite() || n.best < params.ratio * n.second;
            let mutual_ok = !params.mutual || columns[n.index].1 == *i;
            ratio_ok && mutual_ok && n.best <= params.max_distance
        })
        .map(|(i, n)| Match { query: i, train: n.index, distance: n.best })
        .collect()
}

fn check(params: &MatchParams) -> Result<(), FeatureError> {
    check_param("ratio", params.ratio as f64, params.ratio > 0.0 && params.ratio <= 1.0, "in (0, 1]")?;
    let d = params.max_distance;
    if d.is_nan() || d < 0.0 {
        return Err(FeatureError::BadParameter {
            name: "max_distance",
            value: d as f64,
            requirement: ">= 0",
        });
    }
    Ok(())
}

/// Matches row-major float descriptors (`dim` values each) by L2 distance; one match per
/// query at most, in query order.
pub fn match_float(
    query: &[f32],
    train: &[f32],
    dim: usize,
    params: &MatchParams,
) -> Result<Vec<Match>, FeatureError> {
    check(params)?;
    check_param("dim", dim as f64, dim > 0, "descriptor length must be > 0")?;
    for (which, data) in [("query", query), ("train", train)] {
        if data.len() % dim != 0 {
            return Err(FeatureError::DescriptorLength { which, len: data.len(), dim });
        }
    }
    Ok(match_sets(&FloatRows::new(query, dim), &FloatRows::new(train, dim), params))
}

/// Matches 256-bit descriptors by Hamming distance; one match per query at most, in query order.
pub fn match_binary(
    query: &[BinaryDescriptor],
    train: &[BinaryDescriptor],
    params: &MatchParams,
) -> Result<Vec<Match>, FeatureError> {
    check(params)?;
    Ok(match_sets(query, train, params))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Brute force by definition, for checking the fast path.
    fn naive(q: &[f32], t: &[f32], dim: usize) -> Vec<(usize, f32, f32)> {
        q.chunks(dim)
            .map(|a| {
                let mut d: Vec<(f32, usize)> = t
                    .chunks(dim)
                    .enumerate()
                    .map(|(j, b)| (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt(), j))
                    .collect();
                d.sort_by(|x, y| x.0.total_cmp(&y.0));
                (d[0].1, d[0].0, d[1].0)
            })
            .collect()
    }

    #[test]
    fn float_matches_agree_with_naive_search() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let dim = 131; // not a multiple of 8: exercises the tail
        let t: Vec<f32> = (0..300 * dim).map(|_| rng.gen_range(-1.0..1.0)).collect();
        // Queries: noisy copies of train rows 0, 3, 6, ... plus pure noise.
        let mut q = Vec::new();
        for i in 0..100 {
            q.extend(t[3 * i * dim..(3 * i + 1) * dim].iter().map(|v| v + rng.gen_range(-0.05..0.05)));
        }
        let params = MatchParams { ratio: 1.0, mutual: false, ..Default::default() };
        let m = match_float(&q, &t, dim, &params).unwrap();
        let truth = naive(&q, &t, dim);
        assert_eq!(m.len(), 100);
        for (mm, (j, d, _)) in m.iter().zip(&truth) {
            assert_eq!(mm.train, *j);
            assert_eq!(mm.train, 3 * mm.query);
            assert!((mm.distance - d).abs() < 1e-3);
        }
        let strict = match_float(&q, &t, dim, &MatchParams::default()).unwrap();
        assert_eq!(strict.len(), 100, "clear matches pass the ratio and mutual tests");
    }

    #[test]
    fn ratio_and_mutual_tests_reject_ambiguity() {
        // Query 0 sits exactly between train 0 and 1 (ratio 1): rejected by the ratio test.
        // Queries 1 and 2 both prefer train 2, which prefers query 2: mutual keeps only 2.
        let t = [0.0, 0.0, 2.0, 0.0, 10.0, 0.0];
        let q = [1.0, 0.0, 10.5, 5.0, 10.2, 0.0];
        let m = match_float(&q, &t, 2, &MatchParams::default()).unwrap();
        assert_eq!(m.iter().map(|m| (m.query, m.train)).collect::<Vec<_>>(), vec![(2, 2)]);
        let loose = match_float(&q, &t, 2, &MatchParams { ratio: 1.0, mutual: false, ..Default::default() });
        assert_eq!(loose.unwrap().len(), 3);
    }

    #[test]
    fn hamming_matching_finds_flipped_copies() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let t: Vec<BinaryDescriptor> = (0..200).map(|_| rng.gen()).collect();
        let q: Vec<BinaryDescriptor> = t
            .iter()
            .map(|d| {
                let mut d = *d;
                for _ in 0..20 {
                    let b = rng.gen_range(0..256);
                    d[b / 64] ^= 1 << (b % 64);
                }
                d
            })
            .collect();
        assert!(hamming(&q[0], &t[0]) <= 20);
        let m = match_binary(&q, &t, &MatchParams::default()).unwrap();
        assert_eq!(m.len(), 200);
        assert!(m.iter().all(|m| m.query == m.train));
    }

    #[test]
    fn hamming_distances_count_the_differing_bits() {
        // Runs the dispatched (AVX-512 or AVX2) clone on such machines; bits counted one by one.
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut set = |n: usize| -> Vec<BinaryDescriptor> {
            (0..n).map(|_| std::array::from_fn(|_| rng.gen())).collect()
        };
        let (q, t) = (set(5), set(37));
        let mut out = vec![0.0f32; 5 * 37];
        hamming_block(&q, &t, &mut out);
        for (i, a) in q.iter().enumerate() {
            for (j, b) in t.iter().enumerate() {
                let bits =
                    (0..256).filter(|&k| (a[k / 64] >> (k % 64)) & 1 != (b[k / 64] >> (k % 64)) & 1).count();
                assert_eq!(out[i * 37 + j], bits as f32, "({i}, {j})");
            }
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let err = match_float(&[0.0; 5], &[0.0; 4], 2, &MatchParams::default()).unwrap_err();
        assert!(matches!(err, FeatureError::DescriptorLength { which: "query", .. }));
        assert!(match_float(&[], &[], 2, &MatchParams::default()).unwrap().is_empty());
        let bad = MatchParams { ratio: 0.0, ..Default::default() };
        assert!(match_binary(&[], &[], &bad).is_err());
    }
}
