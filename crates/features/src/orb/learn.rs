//! Learning ORB's 256 binary tests from training images by greedy decorrelation (Rublee et al.
//! 2011, §4.3): every pair of points of a 27×27 grid in the 31-pixel patch whose 5×5 windows do
//! not overlap is a candidate; candidates are run on the steered, blurred patches of the
//! training keypoints, ordered by how far their mean is from ½, and taken greedily when their
//! correlation with every test taken so far is below a threshold, raised until 256 are found.

use super::{blur_kernel, levels, oriented_corners, steered_samples, BinaryTest, OrbParams, Points};
use crate::blur::blur_u8;
use crate::error::check_param;
use crate::FeatureError;
use markerless_image::GrayF32Image;
use rayon::prelude::*;

/// Half-side of the grid of test points, patch pixels (5×5 windows inside the 31-pixel patch).
const REACH: i32 = 13;
/// Side of the grid.
const SIDE: usize = 2 * REACH as usize + 1;
/// Two points' 5×5 windows overlap when both coordinate differences are below this.
const WINDOW: i32 = 5;
/// Tests in a pattern.
const TESTS: usize = 256;
/// Candidates checked against the selected tests together (in parallel), then taken in order.
const BATCH: usize = 256;

/// Settings of [`learn_orb_pattern`].
#[derive(Clone, Debug, PartialEq)]
pub struct PatternLearning {
    /// ORB keypoints taken per training image (all pyramid levels).
    pub keypoints_per_image: usize,
    /// First bound on the absolute correlation between two selected tests.
    pub first_threshold: f64,
    /// Increase of the bound when a pass over all candidates finds fewer than 256 tests.
    pub threshold_step: f64,
}

impl Default for PatternLearning {
    fn default() -> Self {
        Self { keypoints_per_image: 1000, first_threshold: 0.2, threshold_step: 0.025 }
    }
}

/// A learned pattern and how it was reached.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedPattern {
    /// The tests, most balanced first, in 31-pixel patch coordinates.
    pub tests: Vec<BinaryTest>,
    /// Training patches the tests were run on.
    pub patches: usize,
    /// Correlation bound at which 256 tests were found.
    pub threshold: f64,
    /// Mean absolute correlation between two of the selected tests on the training patches.
    pub mean_abs_correlation: f64,
}

/// The grid point of index `i`.
fn point(i: usize) -> (i32, i32) {
    ((i % SIDE) as i32 - REACH, (i / SIDE) as i32 - REACH)
}

/// Candidate tests: point pairs `(a, b)`, `a < b`, whose 5×5 windows do not overlap.
fn candidates() -> Vec<(u16, u16)> {
    let n = SIDE * SIDE;
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            let ((ua, va), (ub, vb)) = (point(a), point(b));
            if (ua - ub).abs() >= WINDOW || (va - vb).abs() >= WINDOW {
                out.push((a as u16, b as u16));
            }
        }
    }
    out
}

/// Steered, blurred grid values of the training keypoints of every image, point-major:
/// `values[i][k]` is grid point `i` of patch `k` (rotated by the keypoint's orientation and
/// sampled bilinearly, as the descriptor samples it).
fn training_values(images: &[GrayF32Image], p: &OrbParams) -> Vec<Vec<f32>> {
    let grid = Points {
        x: (0..SIDE * SIDE).map(|i| point(i).0 as f32).collect(),
        y: (0..SIDE * SIDE).map(|i| point(i).1 as f32).collect(),
    };
    let patches: Vec<Vec<f32>> = images
        .par_iter()
        .flat_map_iter(|img| {
            let levels = levels(img, p);
            let budget = super::budgets(p, levels.len().max(1));
            let mut out = Vec::new();
            for (l, level) in levels.iter().enumerate() {
                let corners = oriented_corners(level, budget[l], p);
                let blurred = blur_u8(level, &blur_kernel());
                for (x, y, _, angle) in corners {
                    let mut v = vec![0f32; SIDE * SIDE];
                    steered_samples(&blurred, x, y, angle, &grid, &mut v);
                    out.push(v);
                }
            }
            out
        })
        .collect();
    (0..SIDE * SIDE).map(|i| patches.iter().map(|patch| patch[i]).collect()).collect()
}

/// A test's outcomes on every training patch as bits, and how many are set.
type Outcomes = (Vec<u64>, u32);

/// Outcomes of test `(a, b)`.
fn outcomes(values: &[Vec<f32>], (a, b): (u16, u16)) -> Outcomes {
    let (va, vb) = (&values[a as usize], &values[b as usize]);
    let bits: Vec<u64> = va
        .chunks(64)
        .zip(vb.chunks(64))
        .map(|(x, y)| x.iter().zip(y).enumerate().fold(0u64, |w, (k, (p, q))| w | (u64::from(p < q) << k)))
        .collect();
    let ones = bits.iter().map(|w| w.count_ones()).sum();
    (bits, ones)
}

/// Pearson correlation of two binary outcome vectors over `n` patches.
fn correlation(a: &Outcomes, b: &Outcomes, n: f64) -> f64 {
    let both: u32 = a.0.iter().zip(&b.0).map(|(x, y)| (x & y).count_ones()).sum();
    let (pa, pb, pab) = (f64::from(a.1) / n, f64::from(b.1) / n, f64::from(both) / n);
    let var = pa * (1.0 - pa) * pb * (1.0 - pb);
    if var <= 0.0 {
        return 1.0;
    }
    (pab - pa * pb) / var.sqrt()
}

/// Greedy selection over `order` at correlation bound `threshold`: up to 256 tests (indices
/// into `cands`) with their outcomes.
fn select(
    values: &[Vec<f32>],
    cands: &[(u16, u16)],
    order: &[usize],
    threshold: f64,
) -> Vec<(usize, Outcomes)> {
    let n = values[0].len() as f64;
    let mut chosen: Vec<(usize, Outcomes)> = Vec::with_capacity(TESTS);
    for batch in order.chunks(BATCH) {
        // Against the tests chosen before this batch, in parallel.
        let passed: Vec<Option<(usize, Outcomes)>> = batch
            .par_iter()
            .map(|&c| {
                let o = outcomes(values, cands[c]);
                chosen.iter().all(|(_, s)| correlation(&o, s, n).abs() < threshold).then_some((c, o))
            })
            .collect();
        // Then against those chosen earlier in the batch, in order.
        let before = chosen.len();
        for (c, o) in passed.into_iter().flatten() {
            if chosen[before..].iter().all(|(_, s)| correlation(&o, s, n).abs() < threshold) {
                chosen.push((c, o));
                if chosen.len() == TESTS {
                    return chosen;
                }
            }
        }
    }
    chosen
}

/// Learns 256 decorrelated binary tests for a 31-pixel patch from the ORB keypoints (default
/// detector settings, `keypoints_per_image` each) of `images` (grey, 0–255).
pub fn learn_orb_pattern(
    images: &[GrayF32Image],
    learning: &PatternLearning,
) -> Result<LearnedPattern, FeatureError> {
    let l = learning;
    check_param("keypoints_per_image", l.keypoints_per_image as f64, l.keypoints_per_image > 0, "> 0")?;
    check_param(
        "first_threshold",
        l.first_threshold,
        l.first_threshold > 0.0 && l.first_threshold < 1.0,
        "in (0, 1)",
    )?;
    check_param("threshold_step", l.threshold_step, l.threshold_step > 0.0, "> 0")?;
    for img in images {
        crate::error::check_finite(img)?;
    }
    let p = OrbParams { max_features: l.keypoints_per_image, ..OrbParams::default() };
    let values = training_values(images, &p);
    let n = values[0].len();
    check_param("training keypoints", n as f64, n >= 64, ">= 64: give more or more textured images")?;
    let cands = candidates();
    // Most balanced first (distance of the mean from ½; ties by candidate index).
    let ones: Vec<u32> = cands.par_iter().map(|&c| outcomes(&values, c).1).collect();
    let mut order: Vec<usize> = (0..cands.len()).collect();
    order.sort_by_key(|&c| ((2 * i64::from(ones[c]) - n as i64).abs(), c));
    let mut threshold = l.first_threshold;
    let chosen = loop {
        let chosen = select(&values, &cands, &order, threshold);
        if chosen.len() == TESTS {
            break chosen;
        }
        threshold += l.threshold_step;
        if threshold >= 1.0 {
            return Err(FeatureError::BadParameter {
                name: "training keypoints",
                value: n as f64,
                requirement: "256 tests with correlation below 1: give more varied images",
            });
        }
    };
    let mut sum = 0.0;
    for (i, a) in chosen.iter().enumerate() {
        for b in &chosen[..i] {
            sum += correlation(&a.1, &b.1, n as f64).abs();
        }
    }
    let tests = chosen
        .iter()
        .map(|&(c, _)| {
            let ((ua, va), (ub, vb)) = (point(cands[c].0 as usize), point(cands[c].1 as usize));
            [ua as i8, va as i8, ub as i8, vb as i8]
        })
        .collect();
    Ok(LearnedPattern {
        tests,
        patches: n,
        threshold,
        mean_abs_correlation: sum / (TESTS * (TESTS - 1) / 2) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Grid index of the point `(u, v)` (patch pixels, |u|, |v| ≤ [`REACH`]).
    fn index(u: i32, v: i32) -> usize {
        (v + REACH) as usize * SIDE + (u + REACH) as usize
    }

    #[test]
    fn candidates_are_the_non_overlapping_window_pairs() {
        let c = candidates();
        // All pairs of the 729 grid points minus those within a 9×9 neighbourhood.
        let n = SIDE * SIDE;
        let near: usize = (0..n)
            .map(|a| {
                let (u, v) = point(a);
                (0..n)
                    .filter(|&b| b != a && (point(b).0 - u).abs() < WINDOW && (point(b).1 - v).abs() < WINDOW)
                    .count()
            })
            .sum();
        assert_eq!(c.len(), n * (n - 1) / 2 - near / 2);
        assert!(c
            .iter()
            .all(|&(a, b)| index(point(a as usize).0, point(a as usize).1) == a as usize && a < b));
    }

    #[test]
    fn correlation_of_bit_vectors() {
        let n = 128.0;
        let a = (vec![u64::MAX, 0], 64);
        let b = (vec![0, u64::MAX], 64);
        let half = (vec![0xffff_ffff, 0xffff_ffff], 64);
        assert!((correlation(&a, &a, n) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &b, n) + 1.0).abs() < 1e-12);
        assert!(correlation(&a, &half, n).abs() < 1e-12);
    }

    #[test]
    fn learned_tests_are_more_balanced_and_less_correlated_than_random_ones() {
        use rand::{Rng, SeedableRng};
        let dir =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/middlebury_stereo");
        let images: Vec<_> = ["teddy/im2.png", "cones/im2.png"]
            .iter()
            .map(|f| {
                let path = dir.join(f);
                markerless_image::load_gray(&path).map(|i| i.to_f32()).unwrap_or_else(|e| {
                    panic!("{}: {e}: the tests need the project's shared data folder beside the repo (CI has it)", path.display())
                })
            })
            .collect();
        let learning = PatternLearning { keypoints_per_image: 300, ..PatternLearning::default() };
        let learned = learn_orb_pattern(&images, &learning).unwrap();
        assert_eq!(learned.tests.len(), 256);
        assert_eq!(learned, learn_orb_pattern(&images, &learning).unwrap(), "deterministic");
        // Re-measure on the same patches: every pair below the bound reached; against 256 random
        // candidate tests, means nearer ½ and weaker correlation.
        let p = OrbParams { max_features: 300, ..OrbParams::default() };
        let values = training_values(&images, &p);
        let n = values[0].len() as f64;
        assert_eq!(n as usize, learned.patches);
        let run = |t: &[(u16, u16)]| t.iter().map(|&c| outcomes(&values, c)).collect::<Vec<_>>();
        let mean_abs = |o: &[Outcomes]| {
            let (mut sum, mut max) = (0.0, 0.0f64);
            for (i, a) in o.iter().enumerate() {
                for b in &o[..i] {
                    let r = correlation(a, b, n).abs();
                    sum += r;
                    max = max.max(r);
                }
            }
            (sum / (o.len() * (o.len() - 1) / 2) as f64, max)
        };
        let ours: Vec<(u16, u16)> = learned
            .tests
            .iter()
            .map(|t| {
                let (a, b) =
                    (index(i32::from(t[0]), i32::from(t[1])), index(i32::from(t[2]), i32::from(t[3])));
                (a as u16, b as u16)
            })
            .collect();
        let (ours_mean, ours_max) = mean_abs(&run(&ours));
        assert!((ours_mean - learned.mean_abs_correlation).abs() < 1e-9);
        assert!(ours_max < learned.threshold, "{ours_max} vs bound {}", learned.threshold);
        let cands = candidates();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let random: Vec<(u16, u16)> = (0..256).map(|_| cands[rng.gen_range(0..cands.len())]).collect();
        let (random_mean, random_max) = mean_abs(&run(&random));
        let balance =
            |o: &[Outcomes]| o.iter().map(|t| (f64::from(t.1) / n - 0.5).abs()).sum::<f64>() / 256.0;
        let (ours_balance, random_balance) = (balance(&run(&ours)), balance(&run(&random)));
        eprintln!(
            "|correlation| mean / max: learned {ours_mean:.3} / {ours_max:.3}, random {random_mean:.3} / {random_max:.3}; \
             |mean − ½|: learned {ours_balance:.3}, random {random_balance:.3}"
        );
        assert!(
            ours_mean < random_mean && ours_max < 0.7 * random_max,
            "learned {ours_max} vs random {random_max}"
        );
        assert!(ours_balance < 0.8 * random_balance, "learned {ours_balance} vs random {random_balance}");
    }
}
