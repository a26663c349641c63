//! Approximate nearest neighbours among many float descriptors: one k-d tree (split on the
//! highest-variance dimension at its mean, as FLANN does) searched best-bin-first with a
//! budget of distance evaluations (Beis & Lowe 1997).

use crate::error::check_param;
use crate::{FeatureError, Match};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Most points in a leaf.
const LEAF_SIZE: usize = 8;
/// Points sampled per node to choose the split dimension.
const VARIANCE_SAMPLE: usize = 128;

#[derive(Clone, Copy, Debug)]
enum Node {
    /// Points `order[start..end]`.
    Leaf { start: u32, end: u32 },
    /// Points with `v[dim] < value` go left.
    Split { dim: u32, value: f32, left: u32, right: u32 },
}

/// A k-d tree over row-major descriptors (`dim` values each), borrowed from the caller.
pub struct KdTree<'a> {
    data: &'a [f32],
    dim: usize,
    nodes: Vec<Node>,
    order: Vec<u32>,
}

/// A branch not yet visited, ordered by its lower bound on the squared distance.
struct Pending {
    bound: f32,
    node: u32,
}

impl PartialEq for Pending {
    fn eq(&self, other: &Self) -> bool {
        self.bound == other.bound
    }
}
impl Eq for Pending {}
impl PartialOrd for Pending {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Pending {
    /// Reversed, so that `BinaryHeap` pops the smallest bound first.
    fn cmp(&self, other: &Self) -> Ordering {
        other.bound.total_cmp(&self.bound).then(other.node.cmp(&self.node))
    }
}

fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| (x - y) * (x - y)).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            acc[k] += (x[k] - y[k]) * (x[k] - y[k]);
        }
    }
    acc.iter().sum::<f32>() + tail
}

impl<'a> KdTree<'a> {
    /// Builds the tree over `data` (`dim` values per descriptor).
    pub fn build(data: &'a [f32], dim: usize) -> Result<Self, FeatureError> {
        check_param("dim", dim as f64, dim > 0, "descriptor length must be > 0")?;
        if !data.len().is_multiple_of(dim) {
            return Err(FeatureError::DescriptorLength { which: "train", len: data.len(), dim });
        }
        let n = data.len() / dim;
        let mut tree = Self { data, dim, nodes: Vec::new(), order: (0..n as u32).collect() };
        if n > 0 {
            tree.build_node(0, n);
        }
        Ok(tree)
    }

    /// Number of descriptors indexed.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// True when no descriptor is indexed.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    fn row(&self, i: u32) -> &'a [f32] {
        let i = i as usize;
        &self.data[i * self.dim..(i + 1) * self.dim]
    }

    /// Appends the node over `order[start..end]` (and its subtree) and returns its index.
    fn build_node(&mut self, start: usize, end: usize) -> u32 {
        let index = self.nodes.len() as u32;
        self.nodes.push(Node::Leaf { start: start as u32, end: end as u32 });
        if end - start <= LEAF_SIZE {
            return index;
        }
        // Mean and variance per dimension over an evenly spaced sample of the points.
        let step = ((end - start) / VARIANCE_SAMPLE).max(1);
        let sample: Vec<u32> = self.order[start..end].iter().step_by(step).copied().collect();
        let mut mean = vec![0.0f32; self.dim];
        let mut var = vec![0.0f32; self.dim];
        for &i in &sample {
            mean.iter_mut().zip(self.row(i)).for_each(|(m, v)| *m += v);
        }
        mean.iter_mut().for_each(|m| *m /= sample.len() as f32);
        for &i in &sample {
            var.iter_mut().zip(self.row(i)).zip(&mean).for_each(|((s, v), m)| *s += (v - m) * (v - m));
        }
        let dim = (0..self.dim).max_by(|&a, &b| var[a].total_cmp(&var[b]).then(b.cmp(&a))).unwrap_or(0);
        let value = mean[dim];
        // Partition: points below the mean first.
        let (data, d) = (self.data, self.dim);
        let slice = &mut self.order[start..end];
        let mut split = 0;
        for k in 0..slice.len() {
            if data[slice[k] as usize * d + dim] < value {
                slice.swap(k, split);
                split += 1;
            }
        }
        if split == 0 || split == slice.len() {
            return index; // all equal along the widest dimension: keep a leaf
        }
        let left = self.build_node(start, start + split);
        let right = self.build_node(start + split, end);
        self.nodes[index as usize] = Node::Split { dim: dim as u32, value, left, right };
        index
    }

    /// Nearest and second-nearest indexed descriptors of `query` (L2 distances), examining at
    /// most about `max_checks` descriptors: `(index, distance, second distance)`.
    pub fn nearest2(&self, query: &[f32], max_checks: usize) -> Option<(usize, f32, f32)> {
        if self.nodes.is_empty() || query.len() != self.dim {
            return None;
        }
        let (mut best, mut best_i, mut second) = (f32::INFINITY, 0u32, f32::INFINITY);
        let mut heap = BinaryHeap::new();
        heap.push(Pending { bound: 0.0, node: 0 });
        let mut checks = 0;
        while let Some(Pending { bound, node }) = heap.pop() {
            if bound >= second || (checks >= max_checks && best.is_finite()) {
                break;
            }
            let mut node = node;
            // Descend to a leaf, queueing the far side of every split.
            loop {
                match self.nodes[node as usize] {
                    Node::Split { dim, value, left, right } => {
                        let diff = query[dim as usize] - value;
                        let (near, far) = if diff < 0.0 { (left, right) } else { (right, left) };
                        heap.push(Pending { bound: bound + diff * diff, node: far });
                        node = near;
                    }
                    Node::Leaf { start, end } => {
                        for &i in &self.order[start as usize..end as usize] {
                            let d = squared_distance(query, self.row(i));
                            if d < best {
                                (second, best, best_i) = (best, d, i);
                            } else if d < second {
                                second = d;
                            }
                        }
                        checks += (end - start) as usize;
                        break;
                    }
                }
            }
        }
        best.is_finite().then(|| (best_i as usize, best.sqrt(), second.sqrt()))
    }
}

/// Matches each query row against `tree` by approximate nearest neighbours with Lowe's `ratio`
/// test (1 disables it), at most about `max_checks` distance evaluations per query; queries run
/// in parallel, one match per query at most, in query order.
pub fn match_approx(
    query: &[f32],
    tree: &KdTree<'_>,
    ratio: f32,
    max_checks: usize,
) -> Result<Vec<Match>, FeatureError> {
    check_param("ratio", ratio as f64, ratio > 0.0 && ratio <= 1.0, "in (0, 1]")?;
    check_param("max_checks", max_checks as f64, max_checks > 0, "> 0")?;
    if !query.len().is_multiple_of(tree.dim) {
        return Err(FeatureError::DescriptorLength { which: "query", len: query.len(), dim: tree.dim });
    }
    Ok(query
        .par_chunks_exact(tree.dim)
        .enumerate()
        .filter_map(|(i, q)| {
            let (j, d, d2) = tree.nearest2(q, max_checks)?;
            (ratio >= 1.0 || !d2.is_finite() || d < ratio * d2).then_some(Match {
                query: i,
                train: j,
                distance: d,
            })
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `n` random unit vectors of length `dim` in a few clusters (like real descriptors).
    fn clustered(rng: &mut ChaCha8Rng, n: usize, dim: usize) -> Vec<f32> {
        let centres: Vec<Vec<f32>> =
            (0..20).map(|_| (0..dim).map(|_| rng.gen_range(0.0..1.0)).collect()).collect();
        let mut out = Vec::with_capacity(n * dim);
        for _ in 0..n {
            let c = &centres[rng.gen_range(0..centres.len())];
            let v: Vec<f32> = c.iter().map(|x| (x + rng.gen_range(-0.5f32..0.5)).max(0.0)).collect();
            let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            out.extend(v.iter().map(|x| x / norm));
        }
        out
    }

    #[test]
    fn exhaustive_budget_is_exact_and_small_budget_finds_true_neighbours() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let dim = 64;
        let train = clustered(&mut rng, 4000, dim);
        let tree = KdTree::build(&train, dim).unwrap();
        assert_eq!(tree.len(), 4000);
        // Queries: slightly perturbed copies of every 10th train row, whose source is nearest.
        let sources: Vec<usize> = (0..400).map(|i| 10 * i).collect();
        let query: Vec<f32> = sources
            .iter()
            .flat_map(|&s| {
                train[s * dim..(s + 1) * dim]
                    .iter()
                    .map(|v| v + 0.004 * (rng.gen::<f32>() - 0.5))
                    .collect::<Vec<_>>()
            })
            .collect();
        let exact = crate::match_float(
            &query,
            &train,
            dim,
            &crate::MatchParams { ratio: 1.0, mutual: false, ..Default::default() },
        )
        .unwrap();
        let full = match_approx(&query, &tree, 1.0, usize::MAX).unwrap();
        assert_eq!(
            full.iter().map(|m| m.train).collect::<Vec<_>>(),
            exact.iter().map(|m| m.train).collect::<Vec<_>>()
        );
        let fast = match_approx(&query, &tree, 1.0, 64).unwrap();
        let recall =
            fast.iter().zip(&sources).filter(|(m, &s)| m.train == s).count() as f64 / sources.len() as f64;
        assert!(recall >= 0.95, "recall {recall} at 64 checks");
    }

    #[test]
    fn empty_and_bad_input() {
        let tree = KdTree::build(&[], 4).unwrap();
        assert!(tree.is_empty() && tree.nearest2(&[0.0; 4], 10).is_none());
        assert!(KdTree::build(&[0.0; 5], 4).is_err());
        let t = [0.0f32; 8];
        let tree = KdTree::build(&t, 4).unwrap();
        assert!(matches!(
            match_approx(&[0.0; 3], &tree, 0.8, 10),
            Err(FeatureError::DescriptorLength { .. })
        ));
        // Identical points: one leaf, no split, still answered.
        assert_eq!(tree.nearest2(&[0.0; 4], 1).map(|r| r.1), Some(0.0));
    }
}
