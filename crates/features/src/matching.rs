//! Brute-force descriptor matching with the mutual-nearest-neighbour and Lowe ratio tests:
//! squared L2 distances from contiguous `f32` rows (blocks of dot products as one matrix
//! product, plus precomputed norms in the scan) or Hamming distances of 256-bit strings
//! (popcount). Blocks of queries run in parallel; the result is deterministic.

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

/// Query rows handled together: one key block is `BLOCK` × train rows.
const BLOCK: usize = 64;

/// Independent running minima per row scan: the scan vectorises across them.
const LANES: usize = 16;

/// A descriptor set that can list, for a block of its rows, keys to every row of another: any
/// increasing function of the distance, `raw(i, j) + row_offset(i) + column_offset(j)`.
trait Metric: Sync {
    fn len(&self) -> usize;
    /// Raw keys of rows `rows` of `self` to every row of `train`, row-major into `out`
    /// (`rows.len()` × `train.len()`).
    fn raw_keys(&self, rows: Range<usize>, train: &Self, out: &mut [f32]);
    /// Per-row key offsets (`len()` values; `None`: all zero).
    fn offsets(&self) -> Option<&[f32]>;
    /// The distance of a key.
    fn distance(key: f32) -> f32;
    /// The key ratio equivalent to distance ratio `ratio`.
    fn key_ratio(ratio: f32) -> f32;
}

/// Row-major float descriptors with their squared norms; keys are squared L2 distances.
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

    /// ‖q − t‖² = ‖q‖² + ‖t‖² − 2 q·t: the raw keys are −2 q·t, one matrix product per block.
    fn raw_keys(&self, rows: Range<usize>, train: &Self, out: &mut [f32]) {
        let (m, n) = (rows.len(), train.len());
        let q =
            MatRef::from_row_major_slice(&self.data[rows.start * self.dim..rows.end * self.dim], m, self.dim);
        let t = MatRef::from_row_major_slice(train.data, n, self.dim);
        let dots = MatMut::from_row_major_slice_mut(&mut out[..m * n], m, n);
        matmul(dots, Accum::Replace, q, t.transpose(), -2.0f32, Par::Seq);
    }

    fn offsets(&self) -> Option<&[f32]> {
        Some(&self.norms)
    }

    fn distance(key: f32) -> f32 {
        key.max(0.0).sqrt()
    }

    fn key_ratio(ratio: f32) -> f32 {
        ratio * ratio
    }
}

impl Metric for [BinaryDescriptor] {
    fn len(&self) -> usize {
        <[BinaryDescriptor]>::len(self)
    }

    fn raw_keys(&self, rows: Range<usize>, train: &Self, out: &mut [f32]) {
        hamming_block(&self[rows], train, out);
    }

    fn offsets(&self) -> Option<&[f32]> {
        None
    }

    fn distance(key: f32) -> f32 {
        key
    }

    fn key_ratio(ratio: f32) -> f32 {
        ratio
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

/// Nearest and second-nearest keys of one query, and the nearest train row.
#[derive(Clone, Copy)]
struct Nearest {
    best: f32,
    index: usize,
    second: f32,
}

/// Per-train nearest query: keys and query indices, ties to the lower index.
#[derive(Clone)]
struct ColumnBest {
    key: Vec<f32>,
    query: Vec<u32>,
}

impl ColumnBest {
    fn new(n: usize) -> Self {
        Self { key: vec![f32::INFINITY; n], query: vec![u32::MAX; n] }
    }

    fn merge(mut self, other: Self) -> Self {
        for ((k, q), (&ok, &oq)) in
            self.key.iter_mut().zip(self.query.iter_mut()).zip(other.key.iter().zip(&other.query))
        {
            if ok < *k || (ok == *k && oq < *q) {
                (*k, *q) = (ok, oq);
            }
        }
        self
    }
}

/// `if a < b { a } else { b }`: a plain compare-and-select, unlike `f32::min`'s NaN handling.
#[inline(always)]
fn lesser(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// Scans query `query`'s keys `raw[j] + offset + col_offsets[j]` (written back into `raw`):
/// the column minima they improve (earlier queries win ties), then its nearest and
/// second-nearest keys with [`LANES`] independent running minima (lane `l` sees the columns
/// `j ≡ l (mod LANES)`), then the first column holding the nearest. Each pass is compares and
/// selects over plain slices, which the compiler turns into vector instructions. Compiled also
/// for AVX-512 and AVX2, chosen at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx512dq", "x86_64+avx2+fma"))]
fn scan_row(
    raw: &mut [f32],
    offset: f32,
    col_offsets: &[f32],
    query: u32,
    columns: &mut ColumnBest,
) -> Nearest {
    let n = raw.len();
    let (keys, queries, col_offsets) = (&mut columns.key[..n], &mut columns.query[..n], &col_offsets[..n]);
    for (((d, &o), k), q) in raw.iter_mut().zip(col_offsets).zip(keys.iter_mut()).zip(queries.iter_mut()) {
        *d += offset + o;
        let better = *d < *k;
        *k = if better { *d } else { *k };
        *q = if better { query } else { *q };
    }
    let (mut best, mut second) = ([f32::INFINITY; LANES], [f32::INFINITY; LANES]);
    let chunks = raw.chunks_exact(LANES);
    let tail = chunks.remainder();
    // d below best: d is the new best and best the new second; else d may be the new second.
    for chunk in chunks {
        let chunk: &[f32; LANES] = chunk.try_into().expect("exact chunk");
        for l in 0..LANES {
            let d = chunk[l];
            second[l] = lesser(second[l], if d > best[l] { d } else { best[l] });
            best[l] = lesser(best[l], d);
        }
    }
    for (l, &d) in tail.iter().enumerate() {
        second[l] = lesser(second[l], if d > best[l] { d } else { best[l] });
        best[l] = lesser(best[l], d);
    }
    // The first lane with the smallest key wins; the runner-up is the smallest of every other
    // key kept (a tie in another lane makes it equal to the best).
    let mut win = 0;
    for lane in 1..LANES {
        if best[lane] < best[win] {
            win = lane;
        }
    }
    let mut runner_up = second[win];
    for lane in (0..LANES).filter(|&l| l != win) {
        runner_up = lesser(runner_up, best[lane]);
    }
    // Column j sits in lane j mod LANES (the tail continues the lanes).
    let index = (win..n).step_by(LANES).find(|&j| raw[j] == best[win]).unwrap_or(0);
    Nearest { best: best[win], index, second: runner_up }
}

fn match_sets<M: Metric + ?Sized>(query: &M, train: &M, params: &MatchParams) -> Vec<Match> {
    let (nq, nt) = (query.len(), train.len());
    if nt == 0 || nq == 0 {
        return Vec::new();
    }
    let zeros;
    let col_offsets = match train.offsets() {
        Some(o) => o,
        None => {
            zeros = vec![0.0f32; nt];
            &zeros
        }
    };
    let (rows, columns) = (0..nq.div_ceil(BLOCK))
        .into_par_iter()
        .fold(
            || (Vec::new(), ColumnBest::new(nt), vec![0.0f32; BLOCK * nt]),
            |(mut rows, mut columns, mut buf): (Vec<Nearest>, ColumnBest, Vec<f32>), b| {
                let block = b * BLOCK..((b + 1) * BLOCK).min(nq);
                query.raw_keys(block.clone(), train, &mut buf);
                for (i, raw) in block.zip(buf.chunks_exact_mut(nt)) {
                    let offset = query.offsets().map_or(0.0, |o| o[i]);
                    rows.push(scan_row(raw, offset, col_offsets, i as u32, &mut columns));
                }
                (rows, columns, buf)
            },
        )
        .map(|(rows, columns, _)| (rows, columns))
        .reduce(
            || (Vec::new(), ColumnBest::new(nt)),
            |(mut ra, ca), (rb, cb)| {
                ra.extend(rb);
                (ra, ca.merge(cb))
            },
        );
    let key_ratio = M::key_ratio(params.ratio);
    rows.into_iter()
        .enumerate()
        .filter_map(|(i, n)| {
            let ratio_ok = params.ratio >= 1.0 || !n.second.is_finite() || n.best < key_ratio * n.second;
            let mutual_ok = !params.mutual || columns.query[n.index] as usize == i;
            let distance = M::distance(n.best);
            (ratio_ok && mutual_ok && distance <= params.max_distance).then_some(Match {
                query: i,
                train: n.index,
                distance,
            })
        })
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
