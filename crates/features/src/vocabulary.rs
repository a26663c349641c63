//! A visual codebook trained by k-means (k-means++ seeding, Lloyd iterations) and VLAD global
//! image vectors aggregated from local descriptors against it.
//!
//! VLAD (Jégou et al. 2010) sums, per codeword, the residuals of the descriptors assigned to it;
//! the vector is then power-normalised (signed square root), intra-normalised per codeword
//! (Arandjelović & Zisserman 2013) and L2-normalised, so the dot product of two vectors is a
//! similarity in `[-1, 1]`.

use crate::error::{check_param, FeatureError};
use rand::seq::index::sample;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// k-means settings of [`Codebook::train`].
#[derive(Clone, Debug, PartialEq)]
pub struct CodebookParams {
    /// Number of codewords k.
    pub clusters: usize,
    /// Maximum Lloyd iterations (training stops earlier once no assignment changes).
    pub iterations: usize,
    /// Train on a seeded random subset of at most this many descriptors.
    pub max_training: usize,
    /// Seed of the subset and of the k-means++ draws.
    pub seed: u64,
}

impl Default for CodebookParams {
    fn default() -> Self {
        Self { clusters: 32, iterations: 25, max_training: 20_000, seed: 1 }
    }
}

/// `clusters × dim` codeword centres in descriptor space.
#[derive(Clone, Debug, PartialEq)]
pub struct Codebook {
    centres: Vec<f32>,
    dim: usize,
}

fn squared_distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl Codebook {
    /// Trains `params.clusters` codewords on `descriptors` (`dim` contiguous values each).
    /// Deterministic for a given seed, whatever the thread count.
    pub fn train(descriptors: &[f32], dim: usize, params: &CodebookParams) -> Result<Self, FeatureError> {
        check_param("dim", dim as f64, dim > 0, "at least 1 value per descriptor")?;
        check_param("clusters", params.clusters as f64, params.clusters > 0, "at least 1 codeword")?;
        check_param("iterations", params.iterations as f64, params.iterations > 0, "at least 1 iteration")?;
        if !descriptors.len().is_multiple_of(dim) {
            return Err(FeatureError::DescriptorLength { which: "training", len: descriptors.len(), dim });
        }
        let available = descriptors.len() / dim;
        check_param(
            "max_training",
            params.max_training as f64,
            params.max_training >= params.clusters,
            "at least as many training descriptors as clusters",
        )?;
        if available < params.clusters {
            return Err(FeatureError::TooFewDescriptors { have: available, clusters: params.clusters });
        }
        if let Some(i) = descriptors.iter().position(|v| !v.is_finite()) {
            return Err(FeatureError::NonFiniteDescriptor { image: None, index: i / dim });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        let data: Vec<f32> = if available > params.max_training {
            let mut picked = sample(&mut rng, available, params.max_training).into_vec();
            picked.sort_unstable();
            picked.iter().flat_map(|&i| &descriptors[i * dim..(i + 1) * dim]).copied().collect()
        } else {
            descriptors.to_vec()
        };
        let mut book = Self { centres: seed_plus_plus(&data, dim, params.clusters, &mut rng), dim };
        book.lloyd(&data, params.iterations);
        Ok(book)
    }

    /// Number of codewords.
    pub fn clusters(&self) -> usize {
        self.centres.len() / self.dim
    }

    /// Values per descriptor.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Row-major centres, `clusters() × dim()`.
    pub fn centres(&self) -> &[f32] {
        &self.centres
    }

    /// Index of the codeword nearest to `descriptor` (Euclidean; lowest index on ties).
    pub fn nearest(&self, descriptor: &[f32]) -> usize {
        let mut best = (0, f32::INFINITY);
        for (c, centre) in self.centres.chunks_exact(self.dim).enumerate() {
            let d = squared_distance(descriptor, centre);
            if d < best.1 {
                best = (c, d);
            }
        }
        best.0
    }

    fn lloyd(&mut self, data: &[f32], iterations: usize) {
        let (dim, k) = (self.dim, self.clusters());
        let mut assignment: Vec<usize> = vec![usize::MAX; data.len() / dim];
        for _ in 0..iterations {
            let next: Vec<usize> = data.par_chunks_exact(dim).map(|d| self.nearest(d)).collect();
            if next == assignment {
                break;
            }
            assignment = next;
            let mut sums = vec![0.0f64; k * dim];
            let mut counts = vec![0usize; k];
            for (d, &c) in data.chunks_exact(dim).zip(&assignment) {
                counts[c] += 1;
                sums[c * dim..(c + 1) * dim].iter_mut().zip(d).for_each(|(s, &v)| *s += v as f64);
            }
            for c in 0..k {
                if counts[c] == 0 {
                    // An empty codeword restarts at the descriptor worst served by its own.
                    let worst = data
                        .chunks_exact(dim)
                        .zip(&assignment)
                        .map(|(d, &a)| squared_distance(d, &self.centres[a * dim..(a + 1) * dim]))
                        .enumerate()
                        .fold((0, -1.0f32), |b, (i, e)| if e > b.1 { (i, e) } else { b })
                        .0;
                    self.centres[c * dim..(c + 1) * dim]
                        .copy_from_slice(&data[worst * dim..(worst + 1) * dim]);
                } else {
                    let n = counts[c] as f64;
                    for (o, s) in
                        self.centres[c * dim..(c + 1) * dim].iter_mut().zip(&sums[c * dim..(c + 1) * dim])
                    {
                        *o = (s / n) as f32;
                    }
                }
            }
        }
    }

    /// The VLAD vector (`clusters() × dim()` values, unit L2 norm) of each image's descriptors.
    /// Errors name the first image with no descriptors or a malformed buffer.
    pub fn vlad_vectors(&self, images: &[&[f32]]) -> Result<Vec<Vec<f32>>, FeatureError> {
        for (image, d) in images.iter().enumerate() {
            if d.is_empty() {
                return Err(FeatureError::NoDescriptors { image });
            }
            if !d.len().is_multiple_of(self.dim) {
                return Err(FeatureError::ImageDescriptorLength { image, len: d.len(), dim: self.dim });
            }
            if let Some(i) = d.iter().position(|v| !v.is_finite()) {
                return Err(FeatureError::NonFiniteDescriptor { image: Some(image), index: i / self.dim });
            }
        }
        Ok(images.par_iter().map(|d| self.vlad(d)).collect())
    }

    fn vlad(&self, descriptors: &[f32]) -> Vec<f32> {
        let dim = self.dim;
        let mut v = vec![0.0f32; self.centres.len()];
        for d in descriptors.chunks_exact(dim) {
            let c = self.nearest(d);
            let centre = &self.centres[c * dim..(c + 1) * dim];
            v[c * dim..(c + 1) * dim]
                .iter_mut()
                .zip(d.iter().zip(centre))
                .for_each(|(o, (x, m))| *o += x - m);
        }
        v.iter_mut().for_each(|x| *x = x.signum() * x.abs().sqrt());
        for block in v.chunks_exact_mut(dim) {
            normalise(block);
        }
        normalise(&mut v);
        v
    }
}

/// Scales `v` to unit L2 norm (left at zero when it is zero).
fn normalise(v: &mut [f32]) {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        v.iter_mut().for_each(|x| *x /= n);
    }
}

/// k-means++ seeding (Arthur & Vassilvitskii 2007): each new centre is drawn with probability
/// proportional to its squared distance from the nearest centre chosen so far.
fn seed_plus_plus(data: &[f32], dim: usize, k: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let n = data.len() / dim;
    let mut centres = Vec::with_capacity(k * dim);
    let first = rng.gen_range(0..n);
    centres.extend_from_slice(&data[first * dim..(first + 1) * dim]);
    let mut closest: Vec<f32> =
        data.par_chunks_exact(dim).map(|d| squared_distance(d, &centres[..dim])).collect();
    for _ in 1..k {
        let total: f64 = closest.iter().map(|&d| d as f64).sum();
        let pick = if total > 0.0 {
            let mut target = rng.gen::<f64>() * total;
            closest
                .iter()
                .position(|&d| {
                    target -= d as f64;
                    target < 0.0
                })
                .unwrap_or(n - 1)
        } else {
            rng.gen_range(0..n) // every point coincides with a centre: any choice is as good
        };
        let centre = data[pick * dim..(pick + 1) * dim].to_vec();
        closest
            .par_iter_mut()
            .zip(data.par_chunks_exact(dim))
            .for_each(|(c, d)| *c = c.min(squared_distance(d, &centre)));
        centres.extend_from_slice(&centre);
    }
    centres
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `per` points around each of `centres` (uniform noise of ±`spread`), interleaved.
    fn blobs(centres: &[[f32; 3]], per: usize, spread: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..per)
            .flat_map(|_| {
                centres.iter().map(|c| c.map(|v| v + rng.gen_range(-spread..spread))).collect::<Vec<_>>()
            })
            .flatten()
            .collect()
    }

    const CENTRES: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]];

    #[test]
    fn kmeans_recovers_well_separated_centres_deterministically() {
        let data = blobs(&CENTRES, 200, 0.5, &mut ChaCha8Rng::seed_from_u64(3));
        let params = CodebookParams { clusters: 4, ..Default::default() };
        let book = Codebook::train(&data, 3, &params).unwrap();
        for c in CENTRES {
            let found = &book.centres()[book.nearest(&c) * 3..][..3];
            assert!(squared_distance(found, &c).sqrt() < 0.1, "centre {c:?} found at {found:?}");
        }
        assert_eq!(book, Codebook::train(&data, 3, &params).unwrap());
        let other_seed = Codebook::train(&data, 3, &CodebookParams { seed: 9, ..params }).unwrap();
        assert_eq!(other_seed.clusters(), 4);
    }

    #[test]
    fn vlad_is_unit_and_ranks_a_noisy_copy_above_unrelated_sets() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let data = blobs(&CENTRES, 100, 1.0, &mut rng);
        let book = Codebook::train(&data, 3, &CodebookParams { clusters: 4, ..Default::default() }).unwrap();
        // Image a is 60 points of the blobs, a' the same points moved by up to 0.05, b other points.
        let a = blobs(&CENTRES, 15, 1.0, &mut rng);
        let a_moved: Vec<f32> = a.iter().map(|v| v + rng.gen_range(-0.05..0.05)).collect();
        let b = blobs(&CENTRES, 15, 1.0, &mut rng);
        let v = book.vlad_vectors(&[&a, &a_moved, &b]).unwrap();
        let dot = |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f32>();
        assert!(v.iter().all(|g| (dot(g, g) - 1.0).abs() < 1e-5));
        let (same, other) = (dot(&v[0], &v[1]), dot(&v[0], &v[2]));
        assert!(same > 0.9 && other < 0.5, "copy {same}, unrelated {other}");
    }

    #[test]
    fn bad_training_and_image_input_give_typed_errors() {
        let data = vec![0.0f32; 3 * 5];
        let p = |k| CodebookParams { clusters: k, ..Default::default() };
        assert_eq!(
            Codebook::train(&data, 3, &p(6)),
            Err(FeatureError::TooFewDescriptors { have: 5, clusters: 6 })
        );
        assert_eq!(
            Codebook::train(&[], 3, &p(1)),
            Err(FeatureError::TooFewDescriptors { have: 0, clusters: 1 })
        );
        assert!(matches!(Codebook::train(&data[..4], 3, &p(1)), Err(FeatureError::DescriptorLength { .. })));
        let mut nan = data.clone();
        nan[7] = f32::NAN;
        assert_eq!(
            Codebook::train(&nan, 3, &p(2)),
            Err(FeatureError::NonFiniteDescriptor { image: None, index: 2 })
        );
        // Identical points: k-means++ still returns k centres.
        let book = Codebook::train(&data, 3, &p(2)).unwrap();
        assert_eq!(book.clusters(), 2);
        assert_eq!(book.vlad_vectors(&[&data, &[]]), Err(FeatureError::NoDescriptors { image: 1 }));
        assert_eq!(
            book.vlad_vectors(&[&data, &data[..4]]),
            Err(FeatureError::ImageDescriptorLength { image: 1, len: 4, dim: 3 })
        );
    }
}
