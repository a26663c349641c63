//! Robust estimation: one [`Estimator`] trait (minimal solver + residual + optional
//! non-minimal refit) driven by seeded RANSAC/MSAC with adaptive stopping and local
//! optimization, or by AC-RANSAC (a contrario, NFA-based, adaptive threshold).

mod acransac;
mod estimators;
mod ransac;

pub use acransac::{ac_ransac, AcRansacOptions};
pub use estimators::{
    AbsolutePoseEstimator, EssentialPose, FundamentalEstimator, HomographyEstimator, ImageUnits,
    PlaneEstimator, RelativePoseEstimator, TriangulationEstimator,
};
pub use ransac::{ransac, RansacOptions, Scoring};

/// A model family for robust estimation over `num_data()` correspondences.
pub trait Estimator {
    /// The estimated model.
    type Model: Clone;
    /// Size of a minimal sample.
    fn sample_size(&self) -> usize;
    /// Number of data (correspondences).
    fn num_data(&self) -> usize;
    /// Data drawn into minimal samples: indices `0..sample_pool()` (all by default); the rest
    /// only score and refine models.
    fn sample_pool(&self) -> usize {
        self.num_data()
    }
    /// Appends every model consistent with the minimal `sample` (indices into the data).
    fn solve_minimal(&self, sample: &[usize], models: &mut Vec<Self::Model>);
    /// Squared residual of datum `i` under `model`, in the squared units of the threshold.
    fn residual(&self, model: &Self::Model, i: usize) -> f64;
    /// [`Estimator::residual`] when it is at most `th2`, else `None`: what scoring asks, so an
    /// estimator can skip a test that only inliers need (e.g. cheirality).
    fn residual_within(&self, model: &Self::Model, i: usize, th2: f64) -> Option<f64> {
        let r = self.residual(model, i);
        (r <= th2).then_some(r)
    }
    /// Non-minimal refit on `inliers` starting from `model` (local optimization and final
    /// polish); `None` when the estimator has none or the fit fails.
    fn refine(&self, _model: &Self::Model, _inliers: &[usize]) -> Option<Self::Model> {
        None
    }
    /// Robust refit for local optimization: minimizes `Σ min(r², th2)` over `candidates` (the
    /// data within a relaxed threshold of `model`), so data join and leave the inlier set as the
    /// model moves. Defaults to [`Estimator::refine`] on the candidates within `th2`.
    fn refine_truncated(&self, model: &Self::Model, candidates: &[usize], th2: f64) -> Option<Self::Model> {
        let inliers: Vec<usize> =
            candidates.iter().copied().filter(|&i| self.residual_within(model, i, th2).is_some()).collect();
        self.refine(model, &inliers)
    }
    /// A contrario background model of the residuals (needed by [`ac_ransac`]).
    fn background(&self) -> Option<Background> {
        None
    }
}

/// Probability law of a random (outlier) residual for AC-RANSAC: a datum falls within squared
/// residual `e²` with probability `alpha0 · (e²)^exponent` (e.g. `π/area` and 1 for a point
/// transfer error in an image, `2·diagonal/area` and 0.5 for a point-to-line error).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Background {
    /// log10 of the probability at unit squared residual.
    pub log10_alpha0: f64,
    /// Exponent of the squared residual.
    pub exponent: f64,
    /// Largest number of models one minimal sample can produce.
    pub models_per_sample: usize,
}

/// Outcome of a robust estimation.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustResult<M> {
    /// Best model.
    pub model: M,
    /// Indices of its inliers, ascending.
    pub inliers: Vec<usize>,
    /// Inlier threshold used, in residual units (not squared).
    pub threshold: f64,
    /// Run statistics.
    pub stats: RobustStats,
}

/// Statistics of a robust estimation run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RobustStats {
    /// Hypothesis iterations (minimal samples drawn).
    pub iterations: usize,
    /// Models scored.
    pub models: usize,
    /// Local optimizations that improved the best model.
    pub local_optimizations: usize,
    /// Inlier ratio of the result.
    pub inlier_ratio: f64,
    /// Final score: MSAC cost, inlier count (RANSAC) or log10 NFA (AC-RANSAC).
    pub score: f64,
}

/// Draws `size` distinct indices uniformly from `0..n` into `out` (rejection sampling).
pub(crate) fn draw_sample(rng: &mut impl rand::Rng, n: usize, size: usize, out: &mut Vec<usize>) {
    out.clear();
    while out.len() < size {
        let i = rng.gen_range(0..n);
        if !out.contains(&i) {
            out.push(i);
        }
    }
}
