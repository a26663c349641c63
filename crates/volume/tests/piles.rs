//! Volume of rendered piles with true poses against their exact mesh volumes.

mod common;

use common::{scene, Pile, Walk};
use markerless_volume::{estimate_volume, VolumeParams};

fn params() -> VolumeParams {
    let mut p = VolumeParams::default();
    p.stereo.planes = 48;
    p
}

fn check(pile: Pile, walk_radius: f64, seed: u64) -> f64 {
    let walk = Walk {
        centre: pile.centre,
        radius: walk_radius,
        look_height: pile.height / 3.0,
        frac: 1.0,
        keyframes: 18,
    };
    let (views, truth) = scene(&[pile], &walk, seed);
    let est = estimate_volume(&views, &params()).unwrap();
    let err = (est.volume_m3 - truth[0]) / truth[0];
    eprintln!(
        "seed {seed}: volume {:.3} m³ (ci {:.3}..{:.3}) truth {:.3} m³ error {:+.2}% seen {:.2} dense {} warnings {:?}",
        est.volume_m3, est.ci95_m3[0], est.ci95_m3[1], truth[0], err * 100.0, est.seen_fraction, est.dense.len(), est.warnings
    );
    assert!(err.abs() < 0.03, "volume error {:.2}%", err * 100.0);
    assert!(est.ci95_m3[0] < truth[0] && truth[0] < est.ci95_m3[1], "truth outside the interval");
    err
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
        1,
    );
}
