//! Seeded RANSAC / MSAC with adaptive stopping and local optimization (LO-RANSAC).

use super::{draw_sample, Estimator, RobustResult, RobustStats};
use crate::GeomError;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How hypotheses are scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scoring {
    /// Count inliers (classic RANSAC); ties broken by MSAC cost.
    InlierCount,
    /// Truncated quadratic cost `Σ min(r², τ²)` (MSAC, Torr & Zisserman).
    Msac,
}

/// Options of [`ransac`].
#[derive(Clone, Debug, PartialEq)]
pub struct RansacOptions {
    /// Inlier threshold on the residual (not squared), in the estimator's units.
    pub threshold: f64,
    /// Desired probability of drawing at least one all-inlier sample, in (0, 1).
    pub confidence: f64,
    /// Fewest iterations.
    pub min_iterations: usize,
    /// Most iterations.
    pub max_iterations: usize,
    /// Fewest inliers of a model worth finding (0: any). The iteration budget is then the one
    /// that draws an all-inlier sample of such a model with `confidence`, so data without one
    /// stop early instead of running `max_iterations`.
    pub min_inliers: usize,
    /// Scoring rule.
    pub scoring: Scoring,
    /// Run local optimization (iterated refits on the inliers) whenever the best model improves,
    /// and an inner RANSAC on the result when `max_iterations` ends the search.
    pub local_optimization: bool,
    /// Seed of the ChaCha8 sampler.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            threshold: 1.0,
            confidence: 0.9999,
            min_iterations: 10,
            max_iterations: 10_000,
            min_inliers: 0,
            scoring: Scoring::Msac,
            local_optimization: true,
            seed: 0,
        }
    }
}

/// Score of a model: (primary, MSAC cost); lower is better for both.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
struct Score(f64, f64);

fn score<E: Estimator>(est: &E, model: &E::Model, th2: f64, scoring: Scoring) -> (Score, usize) {
    score_unless_worse(est, model, th2, scoring, None).expect("no bound to prune against")
}

/// [`score`], or `None` as soon as the model provably cannot beat `bound` (its MSAC cost already
/// reached the bound's, or too few data remain to exceed its inlier count). The count returned
/// is of the inliers in the sample pool (what the iteration budget needs).
fn score_unless_worse<E: Estimator>(
    est: &E,
    model: &E::Model,
    th2: f64,
    scoring: Scoring,
    bound: Option<Score>,
) -> Option<(Score, usize)> {
    let (n, pool) = (est.num_data(), est.sample_pool());
    let (mut cost, mut count, mut in_pool) = (0.0, 0, 0);
    for i in 0..n {
        if let Some(r) = est.residual_within(model, i, th2) {
            cost += r;
            count += 1;
            in_pool += usize::from(i < pool);
        } else {
            cost += th2;
        }
        if let Some(b) = bound {
            let hopeless = match scoring {
                Scoring::Msac => cost >= b.0,
                Scoring::InlierCount => ((count + n - 1 - i) as f64) < -b.0,
            };
            if hopeless {
                return None;
            }
        }
    }
    let primary = match scoring {
        Scoring::InlierCount => -(count as f64),
        Scoring::Msac => cost,
    };
    Some((Score(primary, cost), in_pool))
}

pub(crate) fn inliers_of<E: Estimator>(est: &E, model: &E::Model, th2: f64) -> Vec<usize> {
    (0..est.num_data()).filter(|&i| est.residual_within(model, i, th2).is_some()).collect()
}

/// Iterations needed so that an all-inlier sample is drawn with probability `confidence`.
fn required_iterations(inlier_ratio: f64, sample_size: usize, confidence: f64) -> usize {
    let p_good = inlier_ratio.powi(sample_size as i32);
    if p_good >= 1.0 {
        return 0;
    }
    if p_good <= 0.0 {
        return usize::MAX;
    }
    let n = (1.0 - confidence).ln() / (1.0 - p_good).ln();
    if n.is_finite() {
        n.ceil().max(0.0) as usize
    } else {
        usize::MAX
    }
}

/// RANSAC/MSAC over `est` with adaptive stopping and optional LO; fails on bad options, too few
/// data, or when no hypothesis has a full minimal set of inliers.
pub fn ransac<E: Estimator>(est: &E, options: &RansacOptions) -> Result<RobustResult<E::Model>, GeomError> {
    const METHOD: &str = "ransac";
    if !(options.threshold > 0.0 && options.threshold.is_finite()) {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "threshold",
            requirement: "positive and finite",
        });
    }
    if !(options.confidence > 0.0 && options.confidence < 1.0) {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "confidence",
            requirement: "in (0, 1)",
        });
    }
    let (n, s) = (est.sample_pool(), est.sample_size());
    if n < s {
        return Err(GeomError::TooFewPoints { method: METHOD, needed: s, got: n });
    }
    let th2 = options.threshold * options.threshold;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut sample = Vec::with_capacity(s);
    let mut models = Vec::new();
    let mut best: Option<(Score, usize, E::Model)> = None;
    let mut best_minimal: Option<Score> = None;
    let mut stats = RobustStats::default();
    // Iterations for the inlier ratio of the best model so far, or of the smallest model worth
    // finding while that is larger.
    let budget = |count: usize| {
        required_iterations(count.max(options.min_inliers) as f64 / n as f64, s, options.confidence)
    };
    let mut needed = if options.min_inliers > 0 { budget(0) } else { options.max_iterations };
    while stats.iterations < needed.max(options.min_iterations).min(options.max_iterations) {
        stats.iterations += 1;
        draw_sample(&mut rng, n, s, &mut sample);
        models.clear();
        est.solve_minimal(&sample, &mut models);
        for model in models.drain(..) {
            stats.models += 1;
            let Some((sc, count)) = score_unless_worse(est, &model, th2, options.scoring, best_minimal)
            else {
                continue;
            };
            // Local optimization starts from every minimal model that beats the best *minimal*
            // model so far (Chum et al. 2003). Comparing against the locally optimized best
            // instead would let one polished wrong model veto the rough all-inlier samples
            // that come later.
            if best_minimal.is_some_and(|b| sc >= b) {
                continue;
            }
            best_minimal = Some(sc);
            let mut candidate = (sc, count, model);
            if options.local_optimization {
                if let Some(improved) = local_optimization(est, &candidate, th2, options.scoring) {
                    candidate = improved;
                    stats.local_optimizations += 1;
                }
            }
            if best.as_ref().is_none_or(|(b, _, _)| candidate.0 < *b) {
                needed = budget(candidate.1);
                best = Some(candidate);
            }
        }
    }
    let Some(mut best) = best.filter(|(_, count, _)| *count >= s) else {
        return Err(GeomError::NoSolution { method: METHOD });
    };
    // Final polish: the same robust refits, kept when they score better.
    if let Some(refined) = local_optimization(est, &best, th2, options.scoring) {
        best = refined;
    }
    // When the iteration cap stopped the search short of the confidence, the few all-inlier
    // samples drawn are worth more work than the truncated refits alone: an inner RANSAC.
    if options.local_optimization && needed > options.max_iterations {
        if let Some(improved) = resampled_optimization(est, &best, th2, options.scoring, &mut rng) {
            best = improved;
        }
    }
    let model = best.2;
    let (final_score, _) = score(est, &model, th2, options.scoring);
    let inliers = inliers_of(est, &model, th2);
    stats.inlier_ratio = inliers.len() as f64 / est.num_data() as f64;
    stats.score = match options.scoring {
        Scoring::InlierCount => inliers.len() as f64,
        Scoring::Msac => final_score.1,
    };
    Ok(RobustResult { model, inliers, threshold: options.threshold, stats })
}

/// Squared-threshold factor of the candidate set handed to [`Estimator::refine_truncated`]: data
/// within `√5 τ` of the current model, so a rough minimal model still reaches inliers just
/// outside `τ` (the relaxation PoseLib's local optimization uses).
const RELAXED_TH2_FACTOR: f64 = 5.0;

/// Most refits of one local optimization.
const LO_ROUNDS: usize = 2;

/// Iterated robust refits while the score improves (at most [`LO_ROUNDS`]), each on the data within the
/// relaxed threshold of the current model; `None` when the first refit does not beat `start`.
fn local_optimization<E: Estimator>(
    est: &E,
    start: &(Score, usize, E::Model),
    th2: f64,
    scoring: Scoring,
) -> Option<(Score, usize, E::Model)> {
    let mut best: Option<(Score, usize, E::Model)> = None;
    for _ in 0..LO_ROUNDS {
        let current = best.as_ref().unwrap_or(start);
        let candidates = inliers_of(est, &current.2, RELAXED_TH2_FACTOR * th2);
        if candidates.len() < est.sample_size() {
            break;
        }
        let Some(model) = est.refine_truncated(&current.2, &candidates, th2) else { break };
        let (sc, count) = score(est, &model, th2, scoring);
        if sc >= current.0 {
            break;
        }
        best = Some((sc, count, model));
    }
    best
}

/// Inlier subsets refitted by one [`resampled_optimization`].
const INNER_SAMPLES: usize = 10;

/// Largest inlier subset of [`resampled_optimization`], in minimal samples.
const INNER_SAMPLE_FACTOR: usize = 7;

/// Inner RANSAC of LO-RANSAC (Chum et al. 2003, Lebeda et al. 2012): [`INNER_SAMPLES`] times,
/// refits the best model so far on a random half of its inliers (at most
/// [`INNER_SAMPLE_FACTOR`] minimal samples) and polishes the refit by [`local_optimization`];
/// the subsets move a rough model out of the local minimum where the truncated refits alone
/// stop. `None` when no refit beats `start`.
fn resampled_optimization<E: Estimator>(
    est: &E,
    start: &(Score, usize, E::Model),
    th2: f64,
    scoring: Scoring,
    rng: &mut ChaCha8Rng,
) -> Option<(Score, usize, E::Model)> {
    let s = est.sample_size();
    let mut best: Option<(Score, usize, E::Model)> = None;
    for _ in 0..INNER_SAMPLES {
        let current = best.as_ref().unwrap_or(start);
        let mut inliers = inliers_of(est, &current.2, th2);
        let k = (inliers.len() / 2).min(INNER_SAMPLE_FACTOR * s);
        if k <= s {
            break;
        }
        // Partial Fisher–Yates: the first k inliers become a uniform random subset.
        for j in 0..k {
            let pick = rng.gen_range(j..inliers.len());
            inliers.swap(j, pick);
        }
        let Some(model) = est.refine(&current.2, &inliers[..k]) else { continue };
        let (sc, count) = score(est, &model, th2, scoring);
        let refit = (sc, count, model);
        let candidate = local_optimization(est, &refit, th2, scoring).unwrap_or(refit);
        if candidate.0 < current.0 {
            best = Some(candidate);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::required_iterations;

    #[test]
    fn adaptive_iteration_count_matches_formula() {
        // 50% inliers, 4-point samples, 99%: log(0.01)/log(1 − 1/16) ≈ 71.4.
        assert_eq!(required_iterations(0.5, 4, 0.99), 72);
        assert_eq!(required_iterations(1.0, 4, 0.99), 0);
        assert_eq!(required_iterations(0.0, 4, 0.99), usize::MAX);
    }
}
