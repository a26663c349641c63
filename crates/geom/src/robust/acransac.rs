//! AC-RANSAC (Moisan & Stival 2004; Moulon et al. 2012, as in OpenMVG): each hypothesis is
//! scored by its best number of false alarms (NFA) over all inlier counts, which chooses the
//! inlier threshold adaptively.

use super::{draw_sample, Background, Estimator, RobustResult, RobustStats};
use crate::GeomError;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Options of [`ac_ransac`].
#[derive(Clone, Debug, PartialEq)]
pub struct AcRansacOptions {
    /// Most iterations; a tenth more are spent sampling from the inliers of the first
    /// meaningful model.
    pub max_iterations: usize,
    /// Largest admissible threshold (residual units, not squared); infinity for none.
    pub max_threshold: f64,
    /// Refit the best model on its inliers at the end, kept when its NFA is lower.
    pub refine: bool,
    /// Seed of the ChaCha8 sampler.
    pub seed: u64,
}

impl Default for AcRansacOptions {
    fn default() -> Self {
        Self { max_iterations: 1000, max_threshold: f64::INFINITY, refine: true, seed: 0 }
    }
}

/// A scored hypothesis: log10 NFA, squared threshold, model and inliers.
struct Candidate<M> {
    nfa: f64,
    th2: f64,
    model: M,
    inliers: Vec<usize>,
}

/// log10 of binomial coefficients for the NFA.
struct Binomials {
    /// `log10 C(n, k)` for `k = 0..=n`.
    n_choose: Vec<f64>,
    /// `log10 C(k, s)` for `k = 0..=n` (−∞ below `s`).
    choose_s: Vec<f64>,
}

impl Binomials {
    fn new(n: usize, s: usize) -> Self {
        let mut n_choose = vec![0.0; n + 1];
        for k in 1..=n {
            n_choose[k] = n_choose[k - 1] + ((n - k + 1) as f64 / k as f64).log10();
        }
        let mut choose_s = vec![f64::NEG_INFINITY; n + 1];
        if s <= n {
            choose_s[s] = 0.0;
            for k in s + 1..=n {
                choose_s[k] = choose_s[k - 1] + (k as f64 / (k - s) as f64).log10();
            }
        }
        Self { n_choose, choose_s }
    }
}

/// Best (log10 NFA, inlier count) over the sorted squared residuals.
fn best_nfa(
    sorted: &[(f64, usize)],
    s: usize,
    bg: &Background,
    bin: &Binomials,
    max_th2: f64,
) -> (f64, usize) {
    let n = sorted.len();
    let base = (bg.models_per_sample.max(1) as f64).log10() + ((n - s) as f64).log10();
    let mut best = (f64::INFINITY, 0);
    for k in s + 1..=n {
        let e2 = sorted[k - 1].0;
        if e2 > max_th2 {
            break;
        }
        let log_alpha = (bg.log10_alpha0 + bg.exponent * e2.max(1e-300).log10()).min(0.0);
        let nfa = base + bin.n_choose[k] + bin.choose_s[k] + (k - s) as f64 * log_alpha;
        if nfa < best.0 {
            best = (nfa, k);
        }
    }
    best
}

/// Squared residuals of all data under `model`, sorted ascending, into `buf`.
fn sorted_residuals<E: Estimator>(est: &E, model: &E::Model, buf: &mut Vec<(f64, usize)>) {
    buf.clear();
    buf.extend((0..est.num_data()).map(|i| {
        let r = est.residual(model, i);
        (if r.is_nan() { f64::INFINITY } else { r }, i)
    }));
    buf.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
}

/// A contrario RANSAC: returns the model with the lowest NFA, its inliers and the adaptive
/// threshold; fails when the estimator has no [`Background`], with too few data, or when no
/// model is meaningful (NFA ≥ 1).
pub fn ac_ransac<E: Estimator>(
    est: &E,
    options: &AcRansacOptions,
) -> Result<RobustResult<E::Model>, GeomError> {
    const METHOD: &str = "ac_ransac";
    let bg = est.background().ok_or(GeomError::InvalidParameter {
        method: METHOD,
        name: "estimator",
        requirement: "must provide an a contrario background model",
    })?;
    if options.max_threshold.is_nan() || options.max_threshold <= 0.0 || options.max_iterations == 0 {
        return Err(GeomError::InvalidParameter {
            method: METHOD,
            name: "options",
            requirement: "max_threshold > 0 and max_iterations ≥ 1",
        });
    }
    let (n, s) = (est.num_data(), est.sample_size());
    if n <= s {
        return Err(GeomError::TooFewPoints { method: METHOD, needed: s + 1, got: n });
    }
    let bin = Binomials::new(n, s);
    let max_th2 = options.max_threshold * options.max_threshold;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut pool: Vec<usize> = (0..est.sample_pool()).collect();
    let mut sample_pos = Vec::with_capacity(s);
    let mut sample = Vec::with_capacity(s);
    let mut models = Vec::new();
    let mut buf = Vec::with_capacity(n);
    let mut stats = RobustStats::default();
    let mut best: Option<Candidate<E::Model>> = None;
    let mut budget = options.max_iterations;
    let mut reserved = false;
    while stats.iterations < budget {
        stats.iterations += 1;
        if pool.len() < s {
            break;
        }
        draw_sample(&mut rng, pool.len(), s, &mut sample_pos);
        sample.clear();
        sample.extend(sample_pos.iter().map(|&p| pool[p]));
        models.clear();
        est.solve_minimal(&sample, &mut models);
        for model in models.drain(..) {
            stats.models += 1;
            sorted_residuals(est, &model, &mut buf);
            let (nfa, k) = best_nfa(&buf, s, &bg, &bin, max_th2);
            if k > 0 && best.as_ref().is_none_or(|b| nfa < b.nfa) {
                let inliers = buf[..k].iter().map(|&(_, i)| i).collect();
                best = Some(Candidate { nfa, th2: buf[k - 1].0, model, inliers });
            }
        }
        // Once a meaningful model exists, spend a reserve of iterations sampling its inliers.
        if let Some(b) = best.as_ref().filter(|b| b.nfa < 0.0 && !reserved) {
            reserved = true;
            pool = b.inliers.iter().copied().filter(|&i| i < est.sample_pool()).collect();
            budget = stats.iterations + (options.max_iterations / 10).max(1);
        }
    }
    let Some(Candidate { mut nfa, mut th2, mut model, mut inliers }) = best.filter(|b| b.nfa < 0.0) else {
        return Err(GeomError::NoSolution { method: METHOD });
    };
    if options.refine {
        if let Some(refined) = est.refine(&model, &inliers) {
            sorted_residuals(est, &refined, &mut buf);
            let (r_nfa, k) = best_nfa(&buf, s, &bg, &bin, max_th2);
            if k > 0 && r_nfa < nfa {
                stats.local_optimizations += 1;
                (nfa, th2, model) = (r_nfa, buf[k - 1].0, refined);
                inliers = buf[..k].iter().map(|&(_, i)| i).collect();
            }
        }
    }
    inliers.sort_unstable();
    stats.inlier_ratio = inliers.len() as f64 / n as f64;
    stats.score = nfa;
    Ok(RobustResult { model, inliers, threshold: th2.sqrt(), stats })
}
