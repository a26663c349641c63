//! The walking person: a blocky figure 1.75 m tall with swinging legs and arms.

use std::f64::consts::TAU;

use markerless_render::{Material, Mesh, Object};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Steps per second (each leg swings at half this rate).
const STEP_HZ: f64 = 1.8;
/// Largest leg swing from vertical (rad).
const SWING: f64 = 0.38;
/// Hip height (m).
const HIP: f32 = 0.9;
/// Shoulder height (m).
const SHOULDER: f32 = 1.45;

/// A box hanging from a pivot: `size` (x, y, z) m, swung by `angle` (rad) about local y at the
/// pivot `(x, y, z)` in the figure frame.
fn limb(pivot: [f32; 3], size: [f32; 3], angle: f64) -> Mesh {
    let [sx, sy, sz] = size;
    let hang = Mesh::cuboid(Point3::new(0.0, 0.0, -sz), Vector3::new(sx, sy, sz), 0.0);
    let swing = Isometry3::from_parts(
        Translation3::new(pivot[0], pivot[1], pivot[2]),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle as f32),
    );
    hang.transformed(&swing)
}

/// The figure's render objects (trousers, shirt, head) standing at floor point `at` facing
/// `heading` (rad about world +z from +x), at walking time `t` (s).
pub fn figure_objects(at: &Point3<f64>, heading: f64, t: f64) -> Vec<Object> {
    let phase = (TAU * STEP_HZ / 2.0 * t).sin();
    let swing = SWING * phase;
    let mut legs = limb([0.0, 0.1, HIP], [0.14, 0.15, HIP], swing);
    legs.append(&limb([0.0, -0.1, HIP], [0.14, 0.15, HIP], -swing));
    let mut shirt =
        Mesh::cuboid(Point3::new(0.0, 0.0, HIP - 0.04), Vector3::new(0.24, 0.42, SHOULDER - HIP + 0.08), 0.0);
    shirt.append(&limb([0.0, 0.26, SHOULDER], [0.09, 0.09, 0.62], -0.7 * swing));
    shirt.append(&limb([0.0, -0.26, SHOULDER], [0.09, 0.09, 0.62], 0.7 * swing));
    let head = Mesh::sphere(Point3::new(0.0, 0.0, 1.63), 0.115, 10);
    // Slight bob: highest at mid-stance.
    let bob = 0.015 * (2.0 * phase * phase - 1.0) as f32;
    let place = Isometry3::from_parts(
        Translation3::new(at.x as f32, at.y as f32, bob.min(0.0)),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading as f32),
    );
    vec![
        Object { mesh: legs.transformed(&place), material: Material::Solid([0.05, 0.06, 0.12]) },
        Object { mesh: shirt.transformed(&place), material: Material::Cloth { size: 0.05, seed: 77 } },
        Object { mesh: head.transformed(&place), material: Material::Solid([0.55, 0.36, 0.26]) },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_figure_is_person_sized_and_stands_on_the_floor() {
        for t in [0.0, 0.37, 1.1] {
            let objects = figure_objects(&Point3::new(1.0, 1.2, 0.0), 0.5, t);
            let z: Vec<f32> = objects.iter().flat_map(|o| o.mesh.positions().iter().map(|p| p.z)).collect();
            let (lo, hi) = z.iter().fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
            assert!(lo > -0.02 && lo < 0.05, "feet at {lo}");
            assert!((1.7..1.8).contains(&hi), "top at {hi}");
        }
    }
}
