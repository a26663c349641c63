//! The simulator's default pile (`markerless-sim`, seed 1) at low resolution with its exact
//! poses: volume against the simulator's mesh volume.
//!
//! Reproduce: `cargo test -p markerless-volume --test sim -- --ignored --nocapture`.

use markerless_sim::{Config, PileSim};
use markerless_volume::{estimate_volume, View, Views, VolumeParams};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Known failure, kept to measure progress: −15.6 % (harmonic fill alone) with 18 keyframes at
/// 320×180 (24 % of the footprint unseen). At the pipeline's density (200 keyframes at 960×540,
/// the `sim_pile` example) the same pile is +0.15 %, too slow to render for a unit test.
#[test]
#[ignore = "known failure: -15 % on the simulator's default pile; run with --ignored"]
fn simulated_default_pile_within_3_percent() {
    let config = Config { width: 320, height: 180, seconds: 20.0, fps: 0.9, ..Config::default() };
    let sim = PileSim::new(&config).unwrap();
    let gt = sim.ground_truth();
    let views: Vec<View> = (0..sim.frame_count())
        .into_par_iter()
        .map(|i| View { image: sim.render_frame(i).unwrap(), cam_from_world: sim.cam_from_world(i).into() })
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let [cx, cy] = gt.pile.centroid;
    let reach = gt.walk_radius_m + 2.0;
    let points = (0..1500)
        .map(|_| {
            let (r, t) = (reach * rng.gen::<f64>().sqrt(), rng.gen_range(0.0..std::f64::consts::TAU));
            let (x, y) = (cx + r * t.cos(), cy + r * t.sin());
            Vector3::new(x, y, sim.site().pile.height(x, y) + 0.005 * (rng.gen::<f64>() - 0.5) * 3.46)
        })
        .collect();
    let input = Views {
        camera: sim.camera().clone(),
        views,
        points,
        gravity_up: Vector3::z(),
        scale_rel_sigma: 0.003,
    };
    let mut p = VolumeParams::default();
    p.stereo.planes = 48;
    let est = estimate_volume(&input, &p).unwrap();
    let err = (est.volume_m3 - gt.volume_m3) / gt.volume_m3;
    eprintln!(
        "sim seed 1: {} keyframes, volume {:.3} m³ (95% {:.3}..{:.3}) truth {:.3} m³ error {:+.2}%, seen {:.2}, warnings {:?}",
        input.views.len(),
        est.volume_m3,
        est.ci95_m3[0],
        est.ci95_m3[1],
        gt.volume_m3,
        err * 100.0,
        est.seen_fraction,
        est.warnings
    );
    eprintln!(
        "by base {:?}, sigma scale {:.3} surface {:.3}, area {:.1} m², max height {:.2} (truth {:.2}), plane {:?}, other piles {}",
        est.volume_by_base_m3,
        est.sigma_scale_m3,
        est.sigma_surface_m3,
        est.area_m2,
        est.max_height_m,
        gt.pile.max_height_m,
        est.plane,
        est.region.other_piles
    );
    assert!(err.abs() < 0.03, "volume error {:.2}%", err * 100.0);
}
