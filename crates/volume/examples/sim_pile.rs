//! Measures a `markerless-sim` pile with its exact poses at the demo's resolution and keyframe
//! rate, and splits the volume error by where it comes from (seen cells, unseen cells, true pile
//! outside the footprint). Rendered frames are cached as PNG under `--cache`.
//!
//! `cargo run --release -p markerless-volume --example sim_pile -- [seed] [keyframes_per_s]
//! [refs=N] [planes=N] [angle=DEG] [width=PX] [dome=M] [floor=M] [hull=VIEWS] [votes=K]`
//! (settings default to `VolumeParams::default()`; `hull=0` disables the visual hull).

use std::path::PathBuf;
use std::time::Instant;

use markerless_image::{load_rgb, save_rgb};
use markerless_sim::{Config, PileSim};
use markerless_volume::{estimate_volume, View, Views, VolumeParams};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(Ok(1), |s| s.parse())?;
    let fps: f64 = args.get(2).map_or(Ok(10.0), |s| s.parse())?;
    let config = Config { seed, fps, ..Config::default() };
    let sim = PileSim::new(&config)?;
    let gt = sim.ground_truth();
    let cache = PathBuf::from(format!("/tmp/markerless-sim-pile-{seed}-{fps}"));
    std::fs::create_dir_all(&cache)?;
    let t0 = Instant::now();
    let views = (0..sim.frame_count())
        .into_par_iter()
        .map(|i| {
            let path = cache.join(format!("{i:04}.png"));
            let image = match load_rgb(&path) {
                Ok(img) => img,
                Err(_) => {
                    let img = sim.render_frame(i)?;
                    save_rgb(&img, &path)?;
                    img
                }
            };
            Ok(View { image, cam_from_world: sim.cam_from_world(i).into() })
        })
        .collect::<Result<Vec<View>, Box<dyn std::error::Error + Send + Sync>>>()
        .map_err(|e| e.to_string())?;
    let t_render = t0.elapsed().as_secs_f64();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let [cx, cy] = gt.pile.centroid;
    let reach = gt.walk_radius_m + 2.0;
    let pile = &sim.site().pile;
    let points = (0..1500)
        .map(|_| {
            let (r, t) = (reach * rng.gen::<f64>().sqrt(), rng.gen_range(0.0..std::f64::consts::TAU));
            let (x, y) = (cx + r * t.cos(), cy + r * t.sin());
            Vector3::new(x, y, pile.height(x, y) + 0.005 * (rng.gen::<f64>() - 0.5) * 3.46)
        })
        .collect();
    let input = Views {
        camera: sim.camera().clone(),
        views,
        points,
        gravity_up: Vector3::z(),
        scale_rel_sigma: 0.003,
    };
    let mut params = VolumeParams::default();
    for kv in args.iter().skip(3) {
        let (k, v) = kv.split_once('=').ok_or_else(|| format!("expected key=value, got {kv}"))?;
        match k {
            "refs" => params.stereo.references = v.parse()?,
            "planes" => params.stereo.planes = v.parse()?,
            "angle" => params.stereo.partner_angle_deg = v.parse()?,
            "width" => params.stereo.max_width = v.parse()?,
            "dome" => params.dome_band_m = v.parse()?,
            "floor" => params.toe.floor_m = v.parse()?,
            "hull" => params.hull.views = v.parse()?,
            "votes" => params.hull.votes = v.parse()?,
            other => return Err(format!("unknown setting {other}").into()),
        }
    }
    let t1 = Instant::now();
    let est = estimate_volume(&input, &params)?;
    let t_volume = t1.elapsed().as_secs_f64();

    // Error split: per footprint cell (seen / unseen) against the true mean height of the cell,
    // and the true volume outside the footprint.
    let f = &est.field;
    let area = f.cell_m * f.cell_m;
    let truth_cell = |k: usize| {
        let [a, b] = f.centre(k);
        let n = 4;
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let (da, db) = ((i as f64 + 0.5) / n as f64 - 0.5, (j as f64 + 0.5) / n as f64 - 0.5);
                let p = est.frame.to_world(a + da * f.cell_m, b + db * f.cell_m, 0.0);
                s += pile.height(p.x, p.y);
            }
        }
        s / (n * n) as f64
    };
    let (mut seen_err, mut unseen_err, mut outside) = (0.0, 0.0, 0.0);
    // Hull columns below the true surface by more than a voxel, and the worst shortfall (m).
    let (mut bounded, mut below, mut worst) = (0, 0, 0.0f64);
    for k in 0..f.height.len() {
        let t = truth_cell(k) * area;
        if est.hull_top[k].is_finite() {
            let short = truth_cell(k) - est.hull_top[k];
            bounded += 1;
            below += usize::from(short > params.hull.voxel_m);
            worst = worst.max(short);
        }
        if est.region.mask[k] {
            let e = (est.surface[k] - est.base_height[k]) * area - t;
            if f.height[k].is_finite() {
                seen_err += e;
            } else {
                unseen_err += e;
            }
        } else {
            outside += t;
        }
    }
    let err = (est.volume_m3 - gt.volume_m3) / gt.volume_m3;
    println!(
        "seed {seed}: {} keyframes, truth {:.3} m³, estimate {:.3} m³ ({:.3}..{:.3}), error {:+.2}%, area {:.2} m², seen {:.2}, max height {:.3} (truth {:.3})",
        input.views.len(),
        gt.volume_m3,
        est.volume_m3,
        est.ci95_m3[0],
        est.ci95_m3[1],
        err * 100.0,
        est.area_m2,
        est.seen_fraction,
        est.max_height_m,
        gt.pile.max_height_m
    );
    println!(
        "error split (m³): seen cells {seen_err:+.3}, unseen cells {unseen_err:+.3}, pile outside footprint {:+.3}; by base {:?}; plane {:?}",
        -outside, est.volume_by_base_m3, est.plane.coeffs
    );
    // The unseen cells under each rule (harmonic fill L, dome fill D, hull top U).
    let lower = f.filled(&est.region.mask);
    let dome = f.dome_filled(&est.region.mask, params.dome_band_m, 0.5);
    type Rule = fn(f64, f64, f64) -> f64;
    let rules: [(&str, Rule); 6] = [
        ("harmonic", |l, _, _| l),
        ("dome", |_, d, _| d),
        ("min(dome,hull)", |_, d, u| if u.is_finite() { d.min(u) } else { d }),
        ("hull", |l, d, u| if u.is_finite() { u.max(l) } else { d }),
        ("mid(harmonic,hull)", |l, d, u| if u.is_finite() { 0.5 * (l + u.max(l)) } else { d }),
        // The dome fill's full quadratic (2D − L where it raised the cell), capped by the hull.
        (
            "min(quadratic,hull)",
            |l, d, u| if u.is_finite() && d > l { (2.0 * d - l).min(u).max(l) } else { d },
        ),
    ];
    let mut line = String::from("unseen-cell rules:");
    for (name, rule) in rules {
        let (mut v, mut unseen) = (0.0, 0.0);
        for k in (0..f.height.len()).filter(|&k| est.region.mask[k]) {
            if f.height[k].is_finite() {
                v += (f.height[k] - est.base_height[k]) * area;
            } else {
                let d = (rule(lower[k], dome[k], est.hull_top[k]) - est.base_height[k]) * area;
                v += d;
                unseen += d - truth_cell(k) * area;
            }
        }
        line += &format!(" {name} {v:.3} ({:+.2}%, unseen {unseen:+.3})", (v / gt.volume_m3 - 1.0) * 100.0);
    }
    println!("{line}");
    println!("hull: {bounded} columns bounded, {below} below the true surface by more than a voxel (worst {worst:.3} m)");
    println!(
        "time: frames {t_render:.1} s, volume stage {t_volume:.1} s ({:?}); warnings {:?}",
        est.timings_s, est.warnings
    );
    Ok(())
}
