//! The carve-threshold baseline on a scene where its colour assumption holds (a dark pile on
//! bright ground): the carved volume is the pile's visual hull, at least the true volume and
//! not far above it.

mod common;

use common::{scene_with, Pile, Walk};
use markerless_render::Material;
use markerless_volume::{carve_threshold_volume, threshold_mask, CarveParams, GravityFrame, GroundPlane};
use nalgebra::Vector3;

#[test]
fn carving_a_dark_pile_on_bright_ground_gives_its_hull() {
    let pile = Pile {
        centre: [0.0, 0.0],
        height: 1.2,
        radii: [2.5, 2.5],
        yaw: 0.0,
        lobes: [(0.0, 0.0), (0.0, 0.0)],
    };
    let walk = Walk { centre: pile.centre, radius: 7.5, look_height: 0.4, frac: 1.0, keyframes: 18 };
    let (views, truth) = scene_with(&[pile], &walk, 9, Material::Solid([0.9, 0.9, 0.9]), |_| {
        Material::Solid([0.03, 0.03, 0.03])
    });
    let p = CarveParams { voxels: 300_000, ..CarveParams::default() };
    let mask = threshold_mask(&views.views[0].image, &p);
    let frac = mask.iter().filter(|m| **m).count() as f64 / mask.len() as f64;
    assert!(frac > 0.05 && frac < 0.6, "pile mask covers {frac:.2} of the image");
    let plane = GroundPlane { coeffs: [0.0; 3], rms_m: 0.0, inliers: 0, tilt_rad: 0.0 };
    let frame = GravityFrame::new(Vector3::z());
    let v = carve_threshold_volume(&views, &frame, &plane, [-4.0, 4.0, -4.0, 4.0], 2.0, &p).unwrap();
    let ratio = v / truth[0];
    eprintln!("carve-threshold on a dark pile: {v:.3} m³ vs truth {:.3} m³ (ratio {ratio:.3})", truth[0]);
    assert!(ratio > 0.98 && ratio < 1.35, "hull/truth {ratio:.3}");
}
