//! The stockpile: an irregular height field of several lobes with noise, standing on z = 0.
//!
//! World frame: metres, +z up, the ground is the plane z = 0. The height field is
//! `h(x, y) = s · g(x, y)` with `g ≥ 0` of compact support, so the volume is linear in the
//! scale `s`, which is chosen to give the seed's target volume.

use markerless_render::{value_noise, Mesh};
use nalgebra::{Point3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One elliptical lobe of the pile.
#[derive(Debug, Clone, PartialEq)]
struct Lobe {
    centre: [f64; 2],
    /// Semi-axes (m).
    axes: [f64; 2],
    /// Direction of the first axis (rad from world x).
    angle: f64,
    /// Relative peak height.
    peak: f64,
}

impl Lobe {
    /// Profile of the lobe at a point: 1 − r^1.6 inside its ellipse (a rounded cone), 0 outside.
    fn at(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (s, c) = self.angle.sin_cos();
        let (u, v) = ((c * dx + s * dy) / self.axes[0], (-s * dx + c * dy) / self.axes[1]);
        let r2 = u * u + v * v;
        if r2 >= 1.0 {
            0.0
        } else {
            self.peak * (1.0 - r2.powf(0.8))
        }
    }

    /// Farthest distance of the lobe's ellipse from the origin (m).
    fn reach(&self) -> f64 {
        self.centre[0].hypot(self.centre[1]) + self.axes[0].max(self.axes[1])
    }
}

/// The height function: lobes, noise and scale.
#[derive(Debug, Clone)]
struct Shape {
    lobes: Vec<Lobe>,
    noise_seed: u32,
    scale: f64,
    /// Half side (m) of the square grid domain centred on the origin; h = 0 on its border.
    half_extent: f64,
    /// Grid cells per side.
    cells: usize,
}

/// A pile shape with its meshes and measurements.
#[derive(Debug, Clone)]
pub struct Pile {
    shape: Shape,
    closed: Mesh,
    surface: Mesh,
    volume: f64,
    centroid: [f64; 2],
    radius: f64,
    max_height: f64,
}

/// Grid spacing the pile mesh aims for (m).
const TARGET_SPACING: f64 = 0.05;

impl Pile {
    /// A random pile of `target_volume` m³ drawn from `rng`: 2–5 lobes around the origin.
    pub fn random(rng: &mut ChaCha8Rng, target_volume: f64) -> Self {
        // A cone of slope ~35° holding V has radius (V / 0.73)^(1/3); lobes spread it wider.
        let r0 = (target_volume / 0.73).cbrt() * 1.15;
        let n = rng.gen_range(2..=5);
        let lobes: Vec<Lobe> = (0..n)
            .map(|k| {
                let (dist, peak) = if k == 0 {
                    (0.0, 1.0)
                } else {
                    (rng.gen_range(0.2..0.5) * r0, rng.gen_range(0.6..0.95))
                };
                let dir: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let major = rng.gen_range(0.75..1.0) * r0;
                Lobe {
                    centre: [dist * dir.cos(), dist * dir.sin()],
                    axes: [major, major * rng.gen_range(0.6..1.0)],
                    angle: rng.gen_range(0.0..std::f64::consts::PI),
                    peak,
                }
            })
            .collect();
        let half_extent = lobes.iter().map(Lobe::reach).fold(0.0, f64::max) * 1.05 + 0.1;
        let cells = ((2.0 * half_extent / TARGET_SPACING).ceil() as usize).clamp(64, 256);
        let mut shape = Shape { lobes, noise_seed: rng.gen(), scale: 1.0, half_extent, cells };
        let unit_volume = Self::build(shape.clone()).volume;
        shape.scale = target_volume / unit_volume;
        Self::build(shape)
    }

    /// Height of the pile surface above the ground at world `(x, y)` (m); 0 off the pile.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.shape.height(x, y)
    }

    /// Meshes the shape: the closed mesh (surface grid + bottom fan at z = 0), the render surface
    /// (grid triangles above the ground) and the measurements.
    fn build(shape: Shape) -> Self {
        let n = shape.cells;
        let step = 2.0 * shape.half_extent / n as f64;
        let coord = |i: usize| -shape.half_extent + i as f64 * step;
        let heights: Vec<f64> = (0..=n)
            .flat_map(|j| (0..=n).map(move |i| (i, j)))
            .map(|(i, j)| shape.height(coord(i), coord(j)))
            .collect();
        let idx = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        let h = |i: usize, j: usize| heights[j * (n + 1) + i];
        let mut positions = Vec::with_capacity(heights.len() + 1);
        let mut normals = Vec::with_capacity(heights.len() + 1);
        for j in 0..=n {
            for i in 0..=n {
                positions.push(Point3::new(coord(i) as f32, coord(j) as f32, h(i, j) as f32));
                let dx = (h((i + 1).min(n), j) - h(i.saturating_sub(1), j)) / (2.0 * step);
                let dy = (h(i, (j + 1).min(n)) - h(i, j.saturating_sub(1))) / (2.0 * step);
                normals.push(Vector3::new(-dx as f32, -dy as f32, 1.0).normalize());
            }
        }
        let mut surface = Vec::with_capacity(2 * n * n);
        let mut all = Vec::with_capacity(2 * n * n + 4 * n);
        for j in 0..n {
            for i in 0..n {
                // Alternate diagonals so the facets show no global direction.
                let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
                let pair = if (i + j) % 2 == 0 { [[a, b, c], [a, c, d]] } else { [[a, b, d], [b, c, d]] };
                for t in pair {
                    all.push(t);
                    if t.iter().any(|&v| heights[v as usize] > 0.0) {
                        surface.push(t);
                    }
                }
            }
        }
        // Bottom: a fan from the domain centre to the border loop, facing down.
        let centre = positions.len() as u32;
        positions.push(Point3::origin());
        normals.push(-Vector3::z());
        let border: Vec<u32> = (0..n)
            .map(|i| idx(i, 0))
            .chain((0..n).map(|j| idx(n, j)))
            .chain((0..n).map(|i| idx(n - i, n)))
            .chain((0..n).map(|j| idx(0, n - j)))
            .collect();
        for k in 0..border.len() {
            all.push([centre, border[(k + 1) % border.len()], border[k]]);
        }
        let closed = Mesh::new(positions.clone(), normals.clone(), all).expect("grid indices are in range");
        // Footprint centroid and radius from the grid vertices standing above the ground.
        let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
        for (p, &z) in positions.iter().zip(&heights) {
            sx += p.x as f64 * z;
            sy += p.y as f64 * z;
            sw += z;
        }
        let centroid = [sx / sw, sy / sw];
        let radius = positions
            .iter()
            .zip(&heights)
            .filter(|(_, &z)| z > 0.0)
            .map(|(p, _)| (p.x as f64 - centroid[0]).hypot(p.y as f64 - centroid[1]))
            .fold(0.0, f64::max)
            + step;
        Self {
            shape,
            volume: closed.signed_volume(),
            closed,
            surface: Mesh::new(positions, normals, surface).expect("grid indices are in range"),
            centroid,
            radius,
            max_height: heights.iter().copied().fold(0.0, f64::max),
        }
    }

    /// Closed mesh of the pile volume (surface grid plus a bottom face at z = 0).
    pub fn closed_mesh(&self) -> &Mesh {
        &self.closed
    }

    /// The visible surface: grid triangles not lying flat on the ground.
    pub fn surface_mesh(&self) -> &Mesh {
        &self.surface
    }

    /// Volume above the ground (m³), exact for the mesh by the divergence theorem.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// Height-weighted centroid of the footprint, world `(x, y)` (m).
    pub fn centroid(&self) -> [f64; 2] {
        self.centroid
    }

    /// Largest distance from the centroid to pile ground contact (m).
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Highest point of the pile surface above the ground (m).
    pub fn max_height(&self) -> f64 {
        self.max_height
    }

    /// Half side (m) of the square, centred on the origin, outside which the height is 0.
    pub fn half_extent(&self) -> f64 {
        self.shape.half_extent
    }
}

impl Shape {
    /// Height above the ground at world `(x, y)` (m).
    fn height(&self, x: f64, y: f64) -> f64 {
        if x.abs() >= self.half_extent || y.abs() >= self.half_extent {
            return 0.0;
        }
        let base: f64 = self.lobes.iter().map(|l| l.at(x, y)).sum();
        if base <= 0.0 {
            return 0.0;
        }
        let noise = |wavelength: f64, k: u32| {
            value_noise(
                [(x / wavelength) as f32, (y / wavelength) as f32, 0.5],
                self.noise_seed.wrapping_add(k),
            ) as f64
                - 0.5
        };
        // Broad undulation scales the lobes; small lumps fade out where the pile is thin.
        let undulation = 1.0 + 0.3 * noise(1.3, 0);
        let lumps = 0.06 * noise(0.3, 1) * (base / 0.15).min(1.0);
        self.scale * (base * undulation + lumps).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mesh_volume_matches_numeric_integration_of_the_height_field() {
        for seed in [1, 2, 3] {
            let pile = Pile::random(&mut ChaCha8Rng::seed_from_u64(seed), 12.0);
            assert!(pile.closed_mesh().is_closed(), "seed {seed}: pile mesh is not closed");
            // Midpoint rule on a grid 3.3× finer than the mesh, independent of the triangulation.
            let m = 850;
            let l = pile.half_extent();
            let step = 2.0 * l / m as f64;
            let mut sum = 0.0;
            for j in 0..m {
                for i in 0..m {
                    sum += pile.height(-l + (i as f64 + 0.5) * step, -l + (j as f64 + 0.5) * step);
                }
            }
            let numeric = sum * step * step;
            let rel = (pile.volume() - numeric).abs() / numeric;
            assert!(rel < 1e-4, "seed {seed}: mesh {} vs numeric {numeric} m³ ({rel})", pile.volume());
            assert!((pile.volume() - 12.0).abs() < 1e-3, "target volume {}", pile.volume());
        }
    }
}
