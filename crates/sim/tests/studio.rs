//! Ground-truth checks of `simulate studio`: the written `gt.json`, `tv.json` and `fisheye.json`
//! against the rendered frames of a small recording (frames kept in memory instead of MP4).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use markerless_geom::Camera;
use markerless_image::{load_gray, RgbImage};
use markerless_sim::studio::{
    write_recording, FisheyeModel, PoseTruth, Studio, StudioConfig, StudioTruth, VideoSink, MASK_OBJECT,
    MASK_SHADOW, TABLE_TOP_OBJECT,
};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector2, Vector3};

type Frames = Arc<Mutex<HashMap<PathBuf, Vec<RgbImage>>>>;

struct MemorySink {
    path: PathBuf,
    frames: Vec<RgbImage>,
    store: Frames,
}

impl VideoSink for MemorySink {
    fn write_frame(&mut self, image: &RgbImage) -> Result<(), String> {
        self.frames.push(image.clone());
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), String> {
        self.store.lock().unwrap().insert(self.path, self.frames);
        Ok(())
    }
}

/// A small recording: 192×108 TV, 192×192 fisheye, 2.4 s per sequence.
fn small_config(seed: u64, model: FisheyeModel) -> StudioConfig {
    StudioConfig {
        seed,
        tv_width: 192,
        tv_height: 108,
        fisheye_size: 192,
        fisheye_model: model,
        learn_seconds: 2.4,
        show_seconds: 2.4,
        shadow_resolution: 256,
    }
}

struct Recording {
    _dir: tempfile::TempDir,
    root: PathBuf,
    truth: StudioTruth,
    videos: HashMap<PathBuf, Vec<RgbImage>>,
}

impl Recording {
    fn write(config: &StudioConfig) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().to_path_buf();
        let store: Frames = Arc::default();
        let open = |path: &Path, _w: usize, _h: usize, _fps: f64| -> Result<Box<dyn VideoSink>, String> {
            Ok(Box::new(MemorySink { path: path.to_path_buf(), frames: Vec::new(), store: store.clone() }))
        };
        let truth = write_recording(config, &root, &open, &|_, _| {}).unwrap();
        let videos = store.lock().unwrap().clone();
        Self { _dir: dir, root, truth, videos }
    }

    fn video(&self, seq: &str, name: &str) -> &[RgbImage] {
        &self.videos[&self.root.join(seq).join(name)]
    }

    fn camera(&self, name: &str) -> Camera {
        Camera::from_json_file(&self.root.join(name)).unwrap()
    }
}

fn recording() -> &'static Recording {
    static REC: OnceLock<Recording> = OnceLock::new();
    REC.get_or_init(|| Recording::write(&small_config(4, FisheyeModel::Equidistant)))
}

fn pose(p: &PoseTruth) -> Isometry3<f64> {
    let [w, x, y, z] = p.q_world_from_camera;
    let [tx, ty, tz] = p.t_world_from_camera;
    Isometry3::from_parts(
        Translation3::new(tx, ty, tz),
        UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
    )
}

fn project(camera: &Camera, world_from_camera: &Isometry3<f64>, x: &[f64; 3]) -> Option<Vector2<f64>> {
    let p = world_from_camera.inverse() * Point3::from(*x);
    camera.project(&p.coords)
}

/// True when some pixel of the 3×3 around `q` is saturated in every channel.
fn saturated_near(img: &RgbImage, q: &Vector2<f64>) -> bool {
    let (x, y) = (q.x.round() as i64, q.y.round() as i64);
    (-1..=1).any(|dy| {
        (-1..=1).any(|dx| {
            img.try_get((x + dx) as usize, (y + dy) as usize).is_some_and(|p| p.iter().all(|&c| c >= 250))
        })
    })
}

#[test]
fn lamp_centres_project_onto_saturated_pixels_in_both_cameras() {
    let rec = recording();
    let mut checked = [0usize; 2];
    for (k, (video, camera_file)) in
        [("tv.mp4", "tv.json"), ("fisheye.mp4", "fisheye.json")].iter().enumerate()
    {
        let camera = rec.camera(camera_file);
        let (w, h) = (camera.width() as f64, camera.height() as f64);
        for seq in [&rec.truth.learn, &rec.truth.show] {
            let frames = rec.video(&seq.name, video);
            let poses = if k == 0 { &seq.tv_frames } else { &seq.fisheye_frames };
            assert_eq!(frames.len(), poses.len());
            for (img, p) in frames.iter().zip(poses) {
                for lamp in &rec.truth.lamps {
                    let Some(q) = project(&camera, &pose(p), &lamp.position) else { continue };
                    if q.x < 1.0 || q.y < 1.0 || q.x > w - 2.0 || q.y > h - 2.0 {
                        continue;
                    }
                    assert!(
                        saturated_near(img, &q),
                        "{} {video} frame {}: lamp at {q:?} not saturated",
                        seq.name,
                        p.frame
                    );
                    checked[k] += 1;
                }
            }
        }
    }
    assert!(checked[0] > 10 && checked[1] > 10, "too few lamp sightings: {checked:?}");
}

#[test]
fn projected_table_corners_land_on_the_table_top_edges() {
    let rec = recording();
    let studio = Studio::new(&small_config(4, FisheyeModel::Equidistant)).unwrap();
    let camera = rec.camera("tv.json");
    let (w, h) = (camera.width() as usize, camera.height() as usize);
    let polygon = &rec.truth.table.polygon;
    let mut checked = 0;
    for (i, p) in rec.truth.learn.tv_frames.iter().enumerate().step_by(6) {
        let labels = studio.tv_labels(studio.learn(), i);
        let label = |q: Vector2<f64>| {
            let (x, y) = (q.x.round(), q.y.round());
            (x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h)
                .then(|| labels[y as usize * w + x as usize])
        };
        let corners: Vec<Option<Vector2<f64>>> =
            polygon.iter().map(|c| project(&camera, &pose(p), c)).collect();
        let Some(corners) = corners.into_iter().collect::<Option<Vec<_>>>() else { continue };
        // Points just inside and just outside each edge's middle half, across the edge.
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let centre = corners.iter().sum::<Vector2<f64>>() / 4.0;
            let along = b - a;
            let mut normal = Vector2::new(-along.y, along.x).normalize();
            if normal.dot(&(centre - a)) < 0.0 {
                normal = -normal;
            }
            for s in [0.3, 0.5, 0.7] {
                let e = a + along * s;
                if let (Some(inside), Some(outside)) = (label(e + normal * 2.0), label(e - normal * 2.0)) {
                    assert_eq!(inside, TABLE_TOP_OBJECT as u32, "frame {i} edge {k}: inside is {inside}");
                    assert_ne!(outside, TABLE_TOP_OBJECT as u32, "frame {i} edge {k}: outside is top");
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 20, "only {checked} edge points checked");
}

#[test]
fn the_rig_relation_holds_at_every_shared_tick() {
    let rec = recording();
    let [qw, qx, qy, qz] = rec.truth.rig.q_tv_fish;
    let tv_from_fish = Isometry3::from_parts(
        Translation3::from(Vector3::from(rec.truth.rig.t_tv_fish)),
        UnitQuaternion::from_quaternion(Quaternion::new(qw, qx, qy, qz)),
    );
    let mut shared = 0;
    for seq in [&rec.truth.learn, &rec.truth.show] {
        let tv: HashMap<u64, &PoseTruth> = seq.tv_frames.iter().map(|p| (p.tick, p)).collect();
        for f in &seq.fisheye_frames {
            // Each stream's clock starts at its first frame: t_tv = t_fisheye + offset.
            assert!((f.tick as f64 / 100.0 - (f.t + seq.fisheye_time_offset_s)).abs() < 1e-9);
            if let Some(t) = tv.get(&f.tick) {
                let predicted = pose(t) * tv_from_fish;
                let actual = pose(f);
                assert!((predicted.translation.vector - actual.translation.vector).norm() < 1e-9);
                assert!(predicted.rotation.angle_to(&actual.rotation) < 1e-9);
                shared += 1;
            }
        }
        assert!((0.5..=2.0).contains(&seq.fisheye_time_offset_s));
    }
    assert!(shared >= 2, "only {shared} shared ticks");
}

#[test]
fn frame_csvs_run_on_their_own_clocks_from_zero() {
    let rec = recording();
    for seq in [&rec.truth.learn, &rec.truth.show] {
        for (name, poses, fps) in
            [("tv_frames.csv", &seq.tv_frames, 25.0), ("fisheye_frames.csv", &seq.fisheye_frames, 10.0)]
        {
            let text = std::fs::read_to_string(rec.root.join(&seq.name).join(name)).unwrap();
            let mut lines = text.lines();
            assert_eq!(lines.next(), Some("frame,t"));
            let rows: Vec<(usize, f64)> = lines
                .map(|l| {
                    let (f, t) = l.split_once(',').unwrap();
                    (f.parse().unwrap(), t.parse().unwrap())
                })
                .collect();
            assert_eq!(rows.len(), poses.len());
            for ((f, t), p) in rows.iter().zip(poses.iter()) {
                assert_eq!(*f, p.frame);
                assert!((t - p.frame as f64 / fps).abs() < 1e-9 && (t - p.t).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn the_plain_frame_of_an_augmented_render_is_the_full_plain_render() {
    // render_tv_augmented shades again only the masked pixels of the plain frame.
    let studio = Studio::new(&small_config(4, FisheyeModel::Equidistant)).unwrap();
    let seq = studio.show();
    let mut masked = 0;
    for frame in [0, seq.timeline.tv_ticks.len() / 2, seq.timeline.tv_ticks.len() - 1] {
        let (plain, aug) = studio.render_tv_augmented(seq, frame);
        assert!(plain == studio.render_tv(seq, frame), "show frame {frame}");
        masked += aug.mask.as_slice().iter().filter(|&&m| m != 0).count();
    }
    assert!(masked > 0, "the object is in view");
}

#[test]
fn augmented_frames_differ_from_plain_ones_exactly_inside_the_mask() {
    let rec = recording();
    let plain = rec.video("show", "tv.mp4");
    let aug = rec.video("show", "tv_augmented.mp4");
    assert_eq!(plain.len(), aug.len());
    let (mut object, mut shadow, mut masked_same) = (0usize, 0usize, 0usize);
    for (i, (a, b)) in plain.iter().zip(aug).enumerate() {
        let mask = load_gray(&rec.root.join(format!("show/aug_mask/{i:06}.png"))).unwrap();
        for y in 0..a.height() {
            for x in 0..a.width() {
                let differs = a.get(x, y) != b.get(x, y);
                match mask.get(x, y) {
                    0 => assert!(!differs, "frame {i} pixel ({x}, {y}) changed outside the mask"),
                    MASK_OBJECT => object += 1,
                    MASK_SHADOW => shadow += 1,
                    v => panic!("mask value {v}"),
                }
                masked_same += usize::from(mask.get(x, y) != 0 && !differs);
            }
        }
    }
    assert!(object > 100 && shadow > 20, "object {object} shadow {shadow} pixels");
    // Nearly every masked pixel changed (a faint shadow edge may round to the same 8-bit value).
    assert!(masked_same * 20 < object + shadow, "{masked_same} masked pixels unchanged");
}

#[test]
fn the_same_seed_gives_the_same_recording_and_another_seed_another() {
    let config = small_config(4, FisheyeModel::KannalaBrandt);
    let a = Studio::new(&config).unwrap();
    let b = Studio::new(&config).unwrap();
    assert_eq!(a.truth(), b.truth());
    assert_eq!(a.render_tv(a.show(), 5), b.render_tv(b.show(), 5));
    assert_eq!(a.render_fisheye(a.learn(), 1), b.render_fisheye(b.learn(), 1));
    let c = Studio::new(&StudioConfig { seed: 5, ..config }).unwrap();
    assert_ne!(a.truth().lamps, c.truth().lamps);
    // The Kannala–Brandt fisheye.json carries the lens coefficients, and its lamps are saturated.
    let fish = a.fisheye_camera();
    assert_eq!(fish.model().name(), "kannala_brandt");
    let img = a.render_fisheye(a.learn(), 1);
    let p = &a.truth().learn.fisheye_frames[1];
    let lamps_seen = a
        .truth()
        .lamps
        .iter()
        .filter_map(|l| project(fish, &pose(p), &l.position))
        .filter(|q| q.x > 1.0 && q.y > 1.0 && q.x < 190.0 && q.y < 190.0)
        .inspect(|q| assert!(saturated_near(&img, q), "KB lamp at {q:?}"))
        .count();
    assert!(lamps_seen >= 2);
}

/// Writes a few full-size frames as PNGs for a look (not a check):
/// `STUDIO_LOOK=/tmp/look cargo test --release -p markerless-sim --test studio look -- --ignored`.
#[test]
#[ignore]
fn look() {
    let Some(dir) = std::env::var_os("STUDIO_LOOK") else { return };
    let dir = PathBuf::from(dir);
    std::fs::create_dir_all(&dir).unwrap();
    let studio = Studio::new(&StudioConfig::default()).unwrap();
    for i in [0, 150, 300] {
        markerless_image::save_rgb(
            &studio.render_tv(studio.learn(), i),
            &dir.join(format!("learn_tv_{i}.png")),
        )
        .unwrap();
    }
    for j in [0, 60] {
        markerless_image::save_rgb(
            &studio.render_fisheye(studio.learn(), j),
            &dir.join(format!("learn_fish_{j}.png")),
        )
        .unwrap();
    }
    let (plain, aug) = studio.render_tv_augmented(studio.show(), 120);
    markerless_image::save_rgb(&plain, &dir.join("show_tv_120.png")).unwrap();
    markerless_image::save_rgb(&aug.image, &dir.join("show_aug_120.png")).unwrap();
    markerless_image::save_gray(&aug.mask, &dir.join("show_mask_120.png")).unwrap();
}
