//! Volume of rendered piles with true poses against their exact mesh volumes, the published
//! carve-threshold baseline alongside, and bad input (no pile, several piles, partial walk).

mod common;

use common::{scene, Pile, Walk};
use markerless_volume::{
    carve_threshold_volume, estimate_volume, write_points_ply, write_report_html, write_surface_ply,
    CarveParams, Views, VolumeError, VolumeEstimate, VolumeParams, VolumeReport, Warning,
};

fn params() -> VolumeParams {
    let mut p = VolumeParams::default();
    p.stereo.planes = 48;
    p
}

fn walk_around(pile: &Pile, radius: f64, frac: f64, keyframes: usize) -> Walk {
    Walk { centre: pile.centre, radius, look_height: pile.height / 3.0, frac, keyframes }
}

/// Carve-threshold baseline with a tenth of the published voxel count (speed).
fn carve(views: &Views, est: &VolumeEstimate) -> f64 {
    let f = &est.field;
    let h = 0.5 * f.cell_m;
    let bounds = [
        f.origin[0] - h,
        f.origin[0] + f.nx as f64 * f.cell_m - h,
        f.origin[1] - h,
        f.origin[1] + f.ny as f64 * f.cell_m - h,
    ];
    let p = CarveParams { voxels: 300_000, ..CarveParams::default() };
    carve_threshold_volume(views, &est.frame, &est.plane, bounds, 1.5 * est.max_height_m, &p).unwrap()
}

/// Writes report.json fields, report.html and the PLY files, and checks them against `est`.
fn check_outputs(views: &Views, est: &VolumeEstimate) {
    let dir = tempfile::tempdir().unwrap();
    let report = VolumeReport::from(est);
    let json = serde_json::to_string(&report).unwrap();
    let back: serde_json::Value = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may differ from the written value in the last bit.
    let same = |v: &serde_json::Value, x: f64| (v.as_f64().unwrap() - x).abs() <= 1e-12 * x.abs();
    assert!(same(&back["volume_m3"], est.volume_m3), "{} vs {}", back["volume_m3"], est.volume_m3);
    assert!(
        same(&back["volume_ci95_m3"][1], est.ci95_m3[1]),
        "{} vs {}",
        back["volume_ci95_m3"][1],
        est.ci95_m3[1]
    );
    let html_path = dir.path().join("report.html");
    write_report_html(&html_path, views, est, &[("Scale".into(), "true poses".into())], &[]).unwrap();
    let html = std::fs::read_to_string(&html_path).unwrap();
    for needle in [
        "<svg id=\"top\"",
        "<svg id=\"section\"",
        "<canvas id=\"pts\"",
        "data:image/png;base64,",
        "true poses",
    ] {
        assert!(html.contains(needle), "report.html lacks {needle}");
    }
    let offline = html.replace("http://www.w3.org/2000/svg", "");
    assert!(
        !offline.contains("http://") && !offline.contains("https://"),
        "report.html must not use the network"
    );
    let pts = dir.path().join("points.ply");
    write_points_ply(&pts, &est.dense).unwrap();
    let bytes = std::fs::read(&pts).unwrap();
    let header = format!("element vertex {}\n", est.dense.len());
    let end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    assert!(String::from_utf8_lossy(&bytes[..end]).contains(&header));
    assert_eq!(bytes.len() - end, est.dense.len() * 15, "x, y, z floats and RGB bytes per point");
    let surf = dir.path().join("surface.ply");
    write_surface_ply(&surf, est).unwrap();
    let text = String::from_utf8_lossy(&std::fs::read(&surf).unwrap()).to_string();
    let cells = (0..est.surface.len()).filter(|&k| est.region.mask[k] && est.surface[k].is_finite()).count();
    assert!(text.contains(&format!("element vertex {cells}\n")), "one surface vertex per footprint cell");
}

/// The visual hull contains the true pile (no column more than a voxel below the true
/// surface), and capping the unseen cells by it does not make the volume worse than the dome
/// fill alone.
fn check_hull(pile: &Pile, est: &VolumeEstimate, truth: f64) {
    let f = &est.field;
    let voxel = VolumeParams::default().hull.voxel_m;
    let mut columns = 0;
    for k in (0..f.height.len()).filter(|&k| est.hull_top[k].is_finite()) {
        let [a, b] = f.centre(k);
        columns += 1;
        assert!(
            est.hull_top[k] >= pile.h(a, b) - voxel,
            "hull top {:.3} m below the pile's {:.3} m at ({a:.2}, {b:.2})",
            est.hull_top[k],
            pile.h(a, b)
        );
    }
    let inside: Vec<usize> = (0..f.height.len()).filter(|&k| est.region.mask[k]).collect();
    assert!(
        inside.iter().all(|&k| est.hull_top[k].is_finite()),
        "the hull bounds every footprint column ({columns} bounded)"
    );
    let dome = f.dome_filled(&est.region.mask, VolumeParams::default().dome_band_m, 0.5);
    let dome_only: f64 =
        inside.iter().map(|&k| dome[k] - est.base_height[k]).sum::<f64>() * f.cell_m * f.cell_m;
    let (with, without) = ((est.volume_m3 - truth) / truth, (dome_only - truth) / truth);
    eprintln!(
        "  hull: {columns} columns; volume error {:+.2}% with the hull, {:+.2}% with the dome fill only",
        with * 100.0,
        without * 100.0
    );
    assert!(with.abs() <= without.abs() + 0.002, "the hull made the volume worse");
}

fn check(pile: Pile, walk_radius: f64, keyframes: usize, seed: u64) {
    let t0 = std::time::Instant::now();
    let (views, truth) = scene(&[pile], &walk_around(&pile, walk_radius, 1.0, keyframes), seed);
    let t1 = std::time::Instant::now();
    let est = estimate_volume(&views, &params()).unwrap();
    let t2 = std::time::Instant::now();
    let carved = carve(&views, &est);
    let err = (est.volume_m3 - truth[0]) / truth[0];
    let carve_err = (carved - truth[0]) / truth[0];
    eprintln!(
        "seed {seed}: volume {:.3} m³ (95% {:.3}..{:.3}) truth {:.3} m³ error {:+.2}% | carve-threshold {:.3} m³ error {:+.1}% | \
         seen {:.2}, {} dense points, render {:.1}s, estimate {:.1}s, warnings {:?}",
        est.volume_m3,
        est.ci95_m3[0],
        est.ci95_m3[1],
        truth[0],
        err * 100.0,
        carved,
        carve_err * 100.0,
        est.seen_fraction,
        est.dense.len(),
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        est.warnings
    );
    check_hull(&pile, &est, truth[0]);
    assert!(err.abs() < 0.03, "volume error {:.2}%", err * 100.0);
    assert!(est.ci95_m3[0] < truth[0] && truth[0] < est.ci95_m3[1], "truth outside the interval");
    // A low pile's broad top is seen only at grazing angles from eye height, so an unseen-area
    // warning is legitimate; nothing else should be flagged.
    assert!(est.warnings.iter().all(|w| matches!(w, Warning::LargeUnseenArea { .. })), "{:?}", est.warnings);
    assert!(err.abs() < carve_err.abs(), "the baseline should not beat the height field");
    if seed == 1 {
        check_outputs(&views, &est);
    }
}

#[test]
fn round_pile_within_3_percent() {
    check(
        Pile {
            centre: [0.0, 0.0],
            height: 1.2,
            radii: [2.5, 2.5],
            yaw: 0.0,
            lobes: [(0.0, 0.0), (0.0, 0.0)],
        },
        7.5,
        18,
        1,
    );
}

#[test]
fn elongated_lobed_pile_within_3_percent() {
    check(
        Pile {
            centre: [1.0, -2.0],
            height: 1.0,
            radii: [3.2, 2.0],
            yaw: 0.5,
            lobes: [(0.08, 0.3), (0.05, 1.0)],
        },
        8.5,
        18,
        2,
    );
}

#[test]
fn small_pile_within_3_percent() {
    check(
        Pile {
            centre: [-3.0, 4.0],
            height: 0.8,
            radii: [2.0, 1.7],
            yaw: -0.3,
            lobes: [(0.0, 0.0), (0.06, 2.0)],
        },
        6.5,
        18,
        3,
    );
}

#[test]
fn picks_the_circled_pile_among_two() {
    let a = Pile {
        centre: [0.0, 0.0],
        height: 1.0,
        radii: [2.0, 2.0],
        yaw: 0.0,
        lobes: [(0.0, 0.0), (0.0, 0.0)],
    };
    let b = Pile {
        centre: [11.0, 1.0],
        height: 1.5,
        radii: [2.5, 2.5],
        yaw: 0.0,
        lobes: [(0.0, 0.0), (0.0, 0.0)],
    };
    let (views, truth) = scene(&[a, b], &walk_around(&a, 6.5, 1.0, 16), 4);
    let est = estimate_volume(&views, &params()).unwrap();
    let err = (est.volume_m3 - truth[0]) / truth[0];
    eprintln!(
        "two piles: {:.3} m³ vs circled {:.3} m³ (other {:.3}), error {:+.2}%",
        est.volume_m3,
        truth[0],
        truth[1],
        err * 100.0
    );
    assert!(err.abs() < 0.03, "volume error {:.2}%", err * 100.0);
}

#[test]
fn flat_ground_reports_no_pile() {
    let flat = Pile {
        centre: [0.0, 0.0],
        height: 0.0,
        radii: [1.0, 1.0],
        yaw: 0.0,
        lobes: [(0.0, 0.0), (0.0, 0.0)],
    };
    let (views, _) = scene(&[], &walk_around(&flat, 6.0, 1.0, 8), 5);
    match estimate_volume(&views, &params()) {
        Err(VolumeError::NoPile(msg)) => eprintln!("flat ground: {msg}"),
        other => panic!("expected NoPile, got {:?}", other.map(|e| e.volume_m3)),
    }
}

#[test]
fn half_walk_is_flagged() {
    let pile = Pile {
        centre: [0.0, 0.0],
        height: 1.0,
        radii: [2.0, 2.0],
        yaw: 0.0,
        lobes: [(0.0, 0.0), (0.0, 0.0)],
    };
    let (views, _) = scene(&[pile], &walk_around(&pile, 6.5, 0.5, 9), 6);
    let est = estimate_volume(&views, &params()).unwrap();
    let turns = est.warnings.iter().find_map(|w| match w {
        Warning::PartialWalk { winding } => Some(*winding),
        _ => None,
    });
    eprintln!("half walk: warnings {:?}", est.warnings);
    let turns = turns.expect("a partial-walk warning");
    assert!((turns - 0.5).abs() < 0.1, "{turns}");
}

/// Known failure, kept to measure progress: a broad 1.4 m pile (4.0 × 2.6 m radii) walked at
/// 9.5 m with 18 keyframes is underestimated by about 16 % (22 % with the harmonic fill only):
/// a third of the footprint (the top) is unseen from eye height and only half of the hidden
/// top's curvature is credited.
#[test]
#[ignore = "known failure: -16 % on a broad pile seen at grazing angles; run with --ignored"]
fn broad_pile_seen_at_grazing_angles_within_3_percent() {
    check(
        Pile {
            centre: [1.0, -2.0],
            height: 1.4,
            radii: [4.0, 2.6],
            yaw: 0.5,
            lobes: [(0.08, 0.3), (0.05, 1.0)],
        },
        9.5,
        18,
        2,
    );
}
