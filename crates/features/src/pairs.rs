//! Which image pairs to match: temporal neighbours of a video, every pair of a small unordered
//! set, and loop-closure candidates ranked by global-vector similarity.

use crate::error::{check_param, FeatureError};
use rayon::prelude::*;

/// Each image with the next `overlap` images: `(i, j)` with `i < j ≤ i + overlap`, sorted.
pub fn sequential_pairs(n: usize, overlap: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|i| (i + 1..n.min(i.saturating_add(overlap).saturating_add(1))).map(move |j| (i, j)))
        .collect()
}

/// Every unordered pair `(i, j)`, `i < j < n`, sorted: `n (n − 1) / 2` pairs.
pub fn exhaustive_pairs(n: usize) -> Vec<(usize, usize)> {
    sequential_pairs(n, n)
}

/// Settings of [`loop_candidates`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoopParams {
    /// Candidates kept per image.
    pub top_k: usize,
    /// Images `j` with `|i − j| ≤ exclude_window` are temporal neighbours of `i`, matched by
    /// [`sequential_pairs`] already, and never candidates (0 excludes only `i` itself).
    pub exclude_window: usize,
    /// Candidates scoring below this similarity (`[-1, 1]`) are dropped.
    pub min_score: f32,
}

impl Default for LoopParams {
    fn default() -> Self {
        Self { top_k: 5, exclude_window: 0, min_score: -1.0 }
    }
}

/// A retrieved image and its similarity to the query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Index of the retrieved image.
    pub image: usize,
    /// Dot product of the two unit global vectors, in `[-1, 1]`.
    pub score: f32,
}

/// For each image, up to `top_k` other images most similar to it by the dot product of their
/// global vectors (e.g. [`Codebook::vlad_vectors`](crate::Codebook::vlad_vectors)), best first,
/// ties broken by the lower index; temporal neighbours within `exclude_window` are skipped.
pub fn loop_candidates(
    globals: &[Vec<f32>],
    params: &LoopParams,
) -> Result<Vec<Vec<Candidate>>, FeatureError> {
    check_param("top_k", params.top_k as f64, params.top_k > 0, "at least 1 candidate per image")?;
    check_param("min_score", params.min_score as f64, params.min_score <= 1.0, "a similarity of at most 1")?;
    let Some(first) = globals.first() else { return Ok(Vec::new()) };
    for (image, g) in globals.iter().enumerate() {
        if g.len() != first.len() {
            return Err(FeatureError::GlobalLength { image, len: g.len(), expected: first.len() });
        }
        if let Some(i) = g.iter().position(|v| !v.is_finite()) {
            return Err(FeatureError::NonFiniteDescriptor { image: Some(image), index: i });
        }
    }
    Ok((0..globals.len())
        .into_par_iter()
        .map(|i| {
            let mut scored: Vec<Candidate> = (0..globals.len())
                .filter(|&j| i.abs_diff(j) > params.exclude_window && j != i)
                .map(|j| Candidate { image: j, score: dot(&globals[i], &globals[j]) })
                .filter(|c| c.score >= params.min_score)
                .collect();
            scored.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.image.cmp(&b.image)));
            scored.truncate(params.top_k);
            scored
        })
        .collect())
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequential_pairs_link_each_frame_to_its_next_ones() {
        assert_eq!(sequential_pairs(4, 2), vec![(0, 1), (0, 2), (1, 2), (1, 3), (2, 3)]);
        assert_eq!(sequential_pairs(3, 0), vec![]);
        assert_eq!(sequential_pairs(0, 5), vec![]);
        assert_eq!(sequential_pairs(3, usize::MAX), vec![(0, 1), (0, 2), (1, 2)]);
    }

    #[test]
    fn exhaustive_pairs_count_n_choose_2_distinct_pairs() {
        for n in 0..9 {
            let p = exhaustive_pairs(n);
            assert_eq!(p.len(), n * n.saturating_sub(1) / 2);
            assert!(p.iter().all(|&(i, j)| i < j && j < n));
            assert!(p.windows(2).all(|w| w[0] < w[1]));
        }
    }

    #[test]
    fn loop_candidates_rank_by_similarity_and_skip_neighbours() {
        // Unit vectors at angles 0°, 10°, 80°, 5°: image 0 is closest to 3, then 1, then 2.
        let v = |deg: f32| vec![deg.to_radians().cos(), deg.to_radians().sin()];
        let g = vec![v(0.0), v(10.0), v(80.0), v(5.0)];
        let all = loop_candidates(&g, &LoopParams { top_k: 3, ..Default::default() }).unwrap();
        assert_eq!(all[0].iter().map(|c| c.image).collect::<Vec<_>>(), vec![3, 1, 2]);
        assert!((all[0][0].score - 5f32.to_radians().cos()).abs() < 1e-6);
        let windowed =
            loop_candidates(&g, &LoopParams { top_k: 3, exclude_window: 1, min_score: 0.5 }).unwrap();
        assert_eq!(windowed[0].iter().map(|c| c.image).collect::<Vec<_>>(), vec![3]);
        assert_eq!(windowed[1].iter().map(|c| c.image).collect::<Vec<_>>(), vec![3]);
    }

    #[test]
    fn loop_candidates_reject_malformed_input() {
        let g = vec![vec![1.0, 0.0], vec![1.0]];
        assert_eq!(
            loop_candidates(&g, &LoopParams::default()),
            Err(FeatureError::GlobalLength { image: 1, len: 1, expected: 2 })
        );
        let bad = LoopParams { top_k: 0, ..Default::default() };
        assert!(matches!(loop_candidates(&g, &bad), Err(FeatureError::BadParameter { name: "top_k", .. })));
        let nan = vec![vec![1.0, 0.0], vec![f32::NAN, 0.0]];
        assert_eq!(
            loop_candidates(&nan, &LoopParams::default()),
            Err(FeatureError::NonFiniteDescriptor { image: Some(1), index: 0 })
        );
    }
}
