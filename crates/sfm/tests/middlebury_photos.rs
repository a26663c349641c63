//! The photo-set pipeline on the real Middlebury temple and dino rings (16 photos of 640×480
//! each, published K, R, t per photo): every photo registered, and each pose against the
//! published one after a Sim(3) alignment of the camera centres (rotation error in degrees,
//! centre error as a fraction of the ring's diameter).

use std::path::{Path, PathBuf};

use markerless_geom::{rotation_distance, umeyama, Camera, Se3};
use markerless_sfm::photoset::{list_photos, reconstruct, PhotoSetError, PhotoSetOptions, PhotoSetReport};
use markerless_sfm::{MapError, RefineIntrinsics, Scene};
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

const TEMPLE: &str = "../../../shared/data/middlebury_mview/templeSparseRing";
const DINO: &str = "../../../shared/data/middlebury_mview/dinoSparseRing";

/// The camera and the published `cam_from_world` of each photo of `*_par.txt`, by file name.
fn ground_truth(par: &Path) -> (Camera, Vec<(String, Se3)>) {
    let text = std::fs::read_to_string(par).unwrap();
    let mut camera = None;
    let poses = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let mut fields = line.split_whitespace();
            let name = fields.next().unwrap().to_string();
            let v: Vec<f64> = fields.map(|s| s.parse().unwrap()).collect();
            camera.get_or_insert_with(|| Camera::pinhole(640, 480, v[0], v[4], v[2], v[5]).unwrap());
            let r = Matrix3::from_row_slice(&v[9..18]);
            let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            (name, Se3::new(rotation, Vector3::new(v[18], v[19], v[20])))
        })
        .collect();
    (camera.unwrap(), poses)
}

/// Per registered photo: name, rotation error (°), centre error (fraction of the ring diameter).
type PoseErrors = Vec<(String, f64, f64)>;

/// The [`PoseErrors`] of the registered photos of `scene`.
fn pose_errors(scene: &Scene, truth: &[(String, Se3)]) -> PoseErrors {
    let pose_of = |name: &str| truth.iter().find(|(n, _)| n == name).map(|(_, p)| *p).unwrap();
    let reg: Vec<_> = scene.frames.iter().filter(|f| f.registered).collect();
    let est: Vec<Vector3<f64>> = reg.iter().map(|f| f.cam_from_world.centre()).collect();
    let gt: Vec<Vector3<f64>> = reg.iter().map(|f| pose_of(&f.name).centre()).collect();
    let s = umeyama(&est, &gt, true).unwrap();
    let all: Vec<Vector3<f64>> = truth.iter().map(|(_, p)| p.centre()).collect();
    let diameter = all.iter().flat_map(|a| all.iter().map(move |b| (a - b).norm())).fold(0.0, f64::max);
    reg.iter()
        .zip(&est)
        .map(|(f, c)| {
            let aligned = s.transform_pose(&f.cam_from_world);
            let truth = pose_of(&f.name);
            let rot = rotation_distance(&aligned.rotation, &truth.rotation).to_degrees();
            (f.name.clone(), rot, (s.act(c) - truth.centre()).norm() / diameter)
        })
        .collect()
}

/// Reconstructs the ring in `dir` (published cameras in `par`) with the default options;
/// prints what happened and returns the report and each registered photo's errors, or `None`
/// when the shared data is absent.
fn reconstruct_ring(dir: &str, par: &str) -> Option<(PhotoSetReport, PoseErrors)> {
    reconstruct_ring_with(dir, par, |camera| camera.clone(), &PhotoSetOptions::default())
}

/// [`reconstruct_ring`] with the camera `given` makes of the published one, and `opts`.
fn reconstruct_ring_with(
    dir: &str,
    par: &str,
    given: impl Fn(&Camera) -> Camera,
    opts: &PhotoSetOptions,
) -> Option<(PhotoSetReport, PoseErrors)> {
    let dir = Path::new(dir);
    if !dir.exists() {
        eprintln!("skipping: {} not found (shared/data is not present)", dir.display());
        return None;
    }
    let (camera, truth) = ground_truth(&dir.join(par));
    let photos = list_photos(dir).unwrap();
    assert_eq!(photos.len(), 16);
    let (scene, report) = reconstruct(&photos, &given(&camera), opts).unwrap();
    eprintln!(
        "{} keypoints, {}/{} pairs verified, {} tracks ({} ambiguous), {} points, mean track {:.2}, RMSE {:.3} px, {:?}",
        report.keypoints,
        report.pairs_verified,
        report.pairs_matched,
        report.tracks,
        report.ambiguous_tracks,
        report.map.points,
        report.map.mean_track_length,
        report.map.reprojection_rmse_px,
        report.timings_s
    );
    eprintln!("initial pair {:?}", report.map.initial_pair);
    for f in &report.map.failures {
        eprintln!("not registered: {} ({})", report.images[f.frame as usize], f.reason);
    }
    let errors = pose_errors(&scene, &truth);
    for (name, rot, centre) in &errors {
        eprintln!(
            "{name}: rotation error {rot:.3}°, centre error {:.3}% of the ring diameter",
            100.0 * centre
        );
    }
    Some((report, errors))
}

/// Worst rotation error (°) and centre error (fraction of the ring) of `errors`.
fn worst(errors: &PoseErrors) -> (f64, f64) {
    errors.iter().fold((0.0, 0.0), |(r, c), e| (e.1.max(r), e.2.max(c)))
}

#[test]
fn temple_ring_registers_every_photo_close_to_the_published_poses() {
    let Some((report, errors)) = reconstruct_ring(TEMPLE, "templeSR_par.txt") else { return };
    assert_eq!(report.map.registered, 16, "failures: {:?}", report.map.failures);
    let (worst_rot, worst_centre) = worst(&errors);
    // Measured: worst 0.47°, 0.42 %.
    assert!(worst_rot < 1.0, "worst rotation error {worst_rot:.3}°");
    assert!(worst_centre < 0.01, "worst centre error {:.3}% of the ring diameter", 100.0 * worst_centre);
    assert!(report.map.reprojection_rmse_px < 1.0);
    assert!(report.map.mean_track_length > 2.3, "mean track length {}", report.map.mean_track_length);
}

/// The textureless dino falls apart into two groups of photos joined only through photos 5/6
/// and 13, which share few three-view tracks with either side: its photos need the lower
/// SIFT threshold, registration on rays, and the merge of a second model.
#[test]
fn dino_ring_registers_every_photo_close_to_the_published_poses() {
    let Some((report, errors)) = reconstruct_ring(DINO, "dinoSR_par.txt") else { return };
    assert_eq!(report.map.registered, 16, "failures: {:?}", report.map.failures);
    let (worst_rot, worst_centre) = worst(&errors);
    // Measured: worst 0.93°, 0.76 % (dinoSR0005, next to the weakest link).
    assert!(worst_rot < 1.5, "worst rotation error {worst_rot:.3}°");
    assert!(worst_centre < 0.012, "worst centre error {:.3}% of the ring diameter", 100.0 * worst_centre);
    assert!(report.map.reprojection_rmse_px < 1.0);
}

fn camera_640x480() -> Camera {
    Camera::pinhole(640, 480, 1520.4, 1525.9, 302.32, 246.87).unwrap()
}

fn copy_photos(names: &[&str]) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    for name in names {
        std::fs::copy(Path::new(TEMPLE).join(name), tmp.path().join(name)).unwrap();
    }
    tmp
}

#[test]
fn bad_photo_sets_are_clear_errors_naming_the_file() {
    if !Path::new(TEMPLE).exists() {
        eprintln!("skipping: {TEMPLE} not found (shared/data is not present)");
        return;
    }
    let empty = tempfile::tempdir().unwrap();
    std::fs::write(empty.path().join("notes.txt"), "not an image").unwrap();
    let err = list_photos(empty.path()).unwrap_err();
    assert!(matches!(err, PhotoSetError::NoImages { .. }), "{err}");
    assert!(err.to_string().contains(&empty.path().display().to_string()), "{err}");

    let one = copy_photos(&["templeSR0001.png"]);
    let err = list_photos(one.path()).unwrap_err();
    assert!(
        matches!(err, PhotoSetError::OneImage { .. }) && err.to_string().contains("templeSR0001.png"),
        "{err}"
    );

    // A camera of another size than the photos.
    let two = copy_photos(&["templeSR0001.png", "templeSR0002.png"]);
    let photos: Vec<PathBuf> = list_photos(two.path()).unwrap();
    let small = Camera::pinhole(320, 240, 760.0, 763.0, 151.0, 123.0).unwrap();
    let err = reconstruct(&photos, &small, &PhotoSetOptions::default()).unwrap_err();
    assert!(matches!(err, PhotoSetError::Size { width: 640, height: 480, .. }), "{err}");
    assert!(err.to_string().contains("templeSR0001.png") && err.to_string().contains("320x240"), "{err}");

    // A corrupt file among good ones.
    std::fs::write(two.path().join("templeSR0003.png"), b"not a png").unwrap();
    let photos = list_photos(two.path()).unwrap();
    let err = reconstruct(&photos, &camera_640x480(), &PhotoSetOptions::default()).unwrap_err();
    assert!(err.to_string().contains("templeSR0003.png"), "{err}");

    // Two photos from opposite sides of the temple share no verified geometry.
    let apart = copy_photos(&["templeSR0001.png", "templeSR0009.png"]);
    let photos = list_photos(apart.path()).unwrap();
    let err = reconstruct(&photos, &camera_640x480(), &PhotoSetOptions::default()).unwrap_err();
    assert!(matches!(err, PhotoSetError::Map(MapError::NoInitialPair(_))), "{err}");
}

#[test]
fn temple_ring_refines_a_focal_length_3_percent_off() {
    let wrong = |c: &Camera| {
        let ((fx, fy), (cx, cy)) = (c.focal(), c.principal_point());
        Camera::pinhole(c.width(), c.height(), 1.03 * fx, 1.03 * fy, cx, cy).unwrap()
    };
    let mut opts = PhotoSetOptions::default();
    opts.mapper.refine_intrinsics = RefineIntrinsics { focal: true, ..RefineIntrinsics::default() };
    let Some((report, errors)) = reconstruct_ring_with(TEMPLE, "templeSR_par.txt", wrong, &opts) else {
        return;
    };
    let fx = report.map.intrinsics[0];
    eprintln!("refined fx {fx:.2} (published 1520.40)");
    assert_eq!(report.map.registered, 16);
    // Measured: 1526.28 px (+0.39 %), worst rotation 0.47°, worst centre 0.42 %.
    assert!((fx / 1520.4 - 1.0).abs() < 0.01, "fx {fx}");
    let (worst_rot, worst_centre) = worst(&errors);
    assert!(worst_rot < 1.0 && worst_centre < 0.01, "{worst_rot}°, {worst_centre}");
}
