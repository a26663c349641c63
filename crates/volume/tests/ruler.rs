//! Ruler scale on simulated recordings with exact poses expressed in an arbitrary similarity
//! frame (as an up-to-scale reconstruction would give them): the scale and the triangulated tips
//! against the simulator's ruler.

use markerless_geom::Se3;
use markerless_sim::{Config, PileSim};
use markerless_volume::{ruler_scale, RulerError, RulerParams, View};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Model units per metre of the fake reconstruction, and its rotation and offset.
const UNITS_PER_METRE: f64 = 0.37;

fn model_from_world() -> (UnitQuaternion<f64>, Vector3<f64>) {
    (UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0), Vector3::new(4.0, -2.0, 7.5))
}

/// Frame `i`'s pose in the model frame: X_model = s·R·X_world + t.
fn model_pose(world: &Isometry3<f64>) -> Se3 {
    let (r, t) = model_from_world();
    // x_cam = Rc X + tc, X = Rᵀ(X_m − t)/s  =>  x_cam·s = Rc Rᵀ X_m + s tc − Rc Rᵀ t.
    let rot = world.rotation * r.inverse();
    let trans = world.translation.vector * UNITS_PER_METRE - rot * t;
    Se3::new(rot, trans)
}

fn to_world(x: &Vector3<f64>) -> Vector3<f64> {
    let (r, t) = model_from_world();
    r.inverse() * (x - t) / UNITS_PER_METRE
}

fn small(seed: u64) -> Config {
    Config { seed, width: 480, height: 270, seconds: 20.0, fps: 2.0, ..Config::default() }
}

fn render(sim: &PileSim, frames: Vec<usize>) -> Vec<View> {
    frames
        .into_par_iter()
        .map(|i| View {
            image: sim.render_frame(i).unwrap(),
            cam_from_world: model_pose(&sim.cam_from_world(i)),
        })
        .collect()
}

/// Rendered keyframes (model-frame poses) where both ruler tips project into the image.
fn views_of_the_ruler(sim: &PileSim) -> Vec<View> {
    let ends = sim.site().ruler.ends;
    let camera = sim.camera();
    let frames: Vec<usize> = (0..sim.frame_count())
        .filter(|&i| {
            let pose = sim.cam_from_world(i);
            ends.iter().all(|p: &Point3<f64>| {
                let x = (pose * p).coords;
                x.z > 0.0 && camera.project(&x).is_some_and(|q| camera.contains(&q))
            })
        })
        .collect();
    render(sim, frames)
}

fn check(seed: u64, max_rel_err: f64) {
    let sim = PileSim::new(&small(seed)).unwrap();
    let input = views_of_the_ruler(&sim);
    assert!(input.len() >= 4, "seed {seed}: only {} frames see the ruler", input.len());
    let truth = sim.ground_truth().ruler;
    let r = ruler_scale(sim.camera(), &input, truth.length_m, &RulerParams::default()).unwrap();
    let rel = r.metres_per_unit * UNITS_PER_METRE - 1.0;
    eprintln!(
        "seed {seed}: {} keyframes, views per end {:?} (tips from {:?}), scale error {:+.3}% (σ {:.3}%), rmse {:.2} px",
        input.len(),
        r.views_per_end,
        r.tip_views,
        100.0 * rel,
        100.0 * r.std / r.metres_per_unit,
        r.rmse_px
    );
    assert!(rel.abs() < max_rel_err, "seed {seed}: scale off by {:.3}%", 100.0 * rel);
    assert!(r.std > 0.0 && r.std < 0.02 * r.metres_per_unit, "seed {seed}: σ {}", r.std);
    // Tips against the truth (either order), within 3 cm.
    let tips = r.ends.map(|e| to_world(&e));
    let gt = truth.ends.map(Vector3::from);
    let err = ((tips[0] - gt[0]).norm().max((tips[1] - gt[1]).norm()))
        .min((tips[0] - gt[1]).norm().max((tips[1] - gt[0]).norm()));
    assert!(err < 0.03, "seed {seed}: tips {tips:?} vs truth {gt:?} ({err:.3} m)");
}

#[test]
fn ruler_scale_matches_the_simulated_ruler() {
    check(5, 0.015);
}

#[test]
fn ruler_scale_matches_on_a_second_site() {
    check(9, 0.015);
}

#[test]
fn keyframes_without_the_ruler_give_a_clear_error() {
    let sim = PileSim::new(&Config { width: 240, height: 135, ..small(5) }).unwrap();
    // The keyframes farthest from the ruler, across the pile, which hides it.
    let mid = sim.site().ruler.ends[0].coords.lerp(&sim.site().ruler.ends[1].coords, 0.5);
    let distance = |i: usize| ((sim.cam_from_world(i).inverse() * Point3::origin()).coords - mid).norm();
    let mut frames: Vec<usize> = (0..sim.frame_count()).collect();
    frames.sort_by(|&a, &b| distance(b).total_cmp(&distance(a)));
    frames.truncate(5);
    let input = render(&sim, frames);
    let err = ruler_scale(sim.camera(), &input, 1.0, &RulerParams::default()).unwrap_err();
    assert_eq!(err, RulerError::NoMarks { keyframes: input.len() });
    assert!(err.to_string().contains("no red end marks found"), "{err}");
}

#[test]
fn a_non_positive_ruler_length_is_rejected() {
    let sim = PileSim::new(&Config { width: 64, height: 36, ..small(5) }).unwrap();
    let err = ruler_scale(sim.camera(), &[], -1.0, &RulerParams::default()).unwrap_err();
    assert_eq!(err, RulerError::BadLength(-1.0));
}
