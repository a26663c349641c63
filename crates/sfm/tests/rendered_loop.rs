//! Loop closure on pixels: a rendered walk all the way around a synthetic pile (crates/sim),
//! tracked with KLT, mapped without and with the keyframe images, and both models compared
//! with the simulator's exact poses.

mod common;

use markerless_geom::Se3;
use markerless_sfm::{map_tracks, MapperOptions};
use markerless_sim::{Config, PileSim};
use markerless_track::{Tracker, TrackerConfig};

#[test]
fn closing_the_loop_removes_most_of_the_drift() {
    // The whole walk (0.95–1 of a circle) in 16 s at 10 fps.
    let config = Config { width: 480, height: 270, seconds: 16.0, fps: 10.0, ..Config::default() };
    let sim = PileSim::new(&config).unwrap();
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let (mut truth, mut keyframe_images) = (Vec::new(), Vec::new());
    for i in 0..sim.frame_count() {
        let img = sim.render_frame(i).unwrap().to_gray();
        if tracker.push(&img.to_f32(), sim.frame_time(i)).unwrap().keyframe {
            keyframe_images.push(img);
        }
        let iso = sim.cam_from_world(i);
        truth.push(Se3::new(iso.rotation, iso.translation.vector));
    }
    let tracks = tracker.into_tracks();
    let opts = MapperOptions::default();
    let (open, open_report) = map_tracks(&tracks, sim.camera(), None, &opts).unwrap();
    let (closed, report) = map_tracks(&tracks, sim.camera(), Some(&keyframe_images), &opts).unwrap();
    let (open_centre, open_rotation) = common::pose_errors(&open, &truth);
    let (centre, rotation) = common::pose_errors(&closed, &truth);
    eprintln!(
        "open: centre {open_centre:.5} of the trajectory, rotation {open_rotation:.3}°, RMSE {:.3} px\n\
         closed: centre {centre:.5}, rotation {rotation:.3}°, RMSE {:.3} px, {:?}",
        open_report.reprojection_rmse_px, report.reprojection_rmse_px, report.loop_closure
    );
    assert_eq!(report.registered, tracks.keyframes.len(), "failures: {:?}", report.failures);
    assert!(!report.loop_closure.pairs.is_empty(), "no loop found");
    // Every loop pair joins the end of the walk to its start.
    let last = *tracks.keyframes.last().unwrap();
    for p in &report.loop_closure.pairs {
        assert!(p.earlier < last / 4 && p.later > 3 * last / 4, "{p:?}");
    }
    // Measured: open 0.217 % / 0.691°, closed 0.086 % / 0.369°, RMSE 0.203 px (before the
    // tracker's anchored affine refinement: open 1.30 % / 4.46°, closed 0.34 % / 1.67°; with less
    // drift left, closing the loop removes a smaller share of the rotation error).
    assert!(
        rotation <= 0.6 * open_rotation && rotation <= 0.5,
        "rotation error {rotation}° vs {open_rotation}° open"
    );
    assert!(centre <= 0.5 * open_centre && centre <= 0.0015, "centre error {centre} vs {open_centre} open");
    assert!(report.reprojection_rmse_px <= 0.3, "{report:?}");
}
