//! Checks of the simulated recordings' ground truth against the data it describes.

use markerless_sim::{write_dataset, Config, PileSim, SimError};
use nalgebra::{Point3, Vector2, Vector3};

fn small(seed: u64) -> Config {
    Config { seed, width: 480, height: 270, seconds: 20.0, fps: 2.0, ..Config::default() }
}

/// True when the straight line from the camera centre to `p` stays above the pile surface.
fn pile_does_not_hide(sim: &PileSim, centre: &Point3<f64>, p: &Point3<f64>) -> bool {
    let pile = &sim.site().pile;
    (1..200).all(|k| {
        let q = centre + (p - centre) * (k as f64 / 200.0);
        q.z > pile.height(q.x, q.y) + 0.01
    })
}

/// True when no distractor stands within 1.5 m of the line of sight (ground projection).
fn distractors_do_not_hide(sim: &PileSim, centre: &Point3<f64>, p: &Point3<f64>) -> bool {
    sim.site().distractors.iter().all(|d| {
        let n = d.mesh.positions().len() as f64;
        let m =
            d.mesh.positions().iter().fold(Vector2::zeros(), |s, q| s + Vector2::new(q.x as f64, q.y as f64))
                / n;
        let (a, b) = (centre.xy().coords, p.xy().coords);
        let s = ((m - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
        (a + (b - a) * s - m).norm() > 1.5
    })
}

/// Frames whose camera is on the ruler's side of the pile with a clear view of `p`.
fn frames_seeing(sim: &PileSim, p: &Point3<f64>) -> Vec<usize> {
    let [cx, cy] = sim.site().pile.centroid();
    let bearing = |q: &Point3<f64>| (q.y - cy).atan2(q.x - cx);
    (0..sim.frame_count())
        .filter(|&i| {
            let centre = sim.cam_from_world(i).inverse() * Point3::origin();
            let diff = (bearing(&centre) - bearing(p) + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            diff.abs() < 1.3
                && pile_does_not_hide(sim, &centre, p)
                && distractors_do_not_hide(sim, &centre, p)
        })
        .collect()
}

fn check_ruler_colours(config: &Config) {
    let sim = PileSim::new(config).unwrap();
    let [a, b] = sim.site().ruler.ends;
    let along = (b - a).normalize();
    let inside_end = [a + along * 0.04, b - along * 0.04];
    let white = a + along * 0.45;
    let frames = frames_seeing(&sim, &white);
    assert!(!frames.is_empty(), "no frame sees the ruler");
    let (w, h) = (config.width as f64, config.height as f64);
    let side = Vector3::new(-along.y, along.x, 0.0) * 0.06;
    let mut checked = 0;
    for &i in &frames {
        let pose = sim.cam_from_world(i);
        let project = |p: &Point3<f64>| -> Option<Vector2<f64>> {
            let q = sim.camera().project(&(pose * p).coords)?;
            (q.x >= 0.0 && q.y >= 0.0 && q.x < w - 0.5 && q.y < h - 0.5).then_some(q)
        };
        let extent = |p: &Point3<f64>, d: &Vector3<f64>| {
            project(p).zip(project(&(p + d))).map_or(0.0, |(u, v)| (u - v).norm())
        };
        // Check ends whose red part images at least 4 px long and 2 px wide.
        let visible: Vec<Vector2<f64>> = inside_end
            .iter()
            .filter(|e| extent(e, &(along * 0.1)) >= 4.0 && extent(e, &side) >= 2.0)
            .filter_map(project)
            .collect();
        if visible.is_empty() || checked >= 6 {
            continue;
        }
        let img = sim.render_frame(i).unwrap();
        let at = |q: &Vector2<f64>| img.get(q.x.round() as usize, q.y.round() as usize);
        for q in &visible {
            let [r, g, bl] = at(q).map(i32::from);
            assert!(
                r > 90 && r > 2 * g && r > 2 * bl,
                "frame {i}: ruler end at {q:?} is {:?}, not red",
                [r, g, bl]
            );
            checked += 1;
        }
        if let Some(q) = project(&white) {
            let px = at(&q);
            assert!(px.iter().all(|&c| c > 110), "frame {i}: ruler body at {q:?} is {px:?}, not white");
        }
    }
    assert!(checked >= 2, "only {checked} ruler ends were in view");
}

#[test]
fn projected_ruler_ends_land_on_red_pixels() {
    check_ruler_colours(&small(5));
}

#[test]
fn projected_ruler_ends_land_on_red_pixels_through_a_distorting_lens() {
    check_ruler_colours(&Config { distortion: Some([-0.12, 0.03]), ..small(6) });
}

#[test]
fn volumes_and_shapes_vary_by_seed_within_range() {
    let mut volumes = Vec::new();
    for seed in 0..12 {
        let sim = PileSim::new(&Config { width: 64, height: 36, ..small(seed) }).unwrap();
        let pile = &sim.site().pile;
        let v = pile.volume();
        assert!((5.0..=40.0).contains(&v), "seed {seed}: volume {v} m³");
        let aspect = pile.max_height() / pile.radius();
        assert!(
            (0.25..1.0).contains(&aspect),
            "seed {seed}: height {} m over radius {} m",
            pile.max_height(),
            pile.radius()
        );
        let walk = sim.walk().radius() / pile.radius();
        assert!((2.0..3.0).contains(&walk), "seed {seed}: walk radius ratio {walk}");
        volumes.push(v);
    }
    volumes.sort_by(f64::total_cmp);
    assert!(volumes[11] / volumes[0] > 2.0, "volumes barely vary: {volumes:?}");
}

#[test]
fn same_seed_writes_identical_bytes_and_another_seed_differs() {
    let config = Config { width: 96, height: 54, seconds: 0.5, fps: 8.0, ..small(11) };
    let dirs: Vec<_> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    write_dataset(dirs[0].path(), &config).unwrap();
    write_dataset(dirs[1].path(), &config).unwrap();
    write_dataset(dirs[2].path(), &Config { seed: 12, ..config.clone() }).unwrap();
    let files = ["frames.csv", "imu.csv", "camera.json", "gt.json", "frames/000000.png", "frames/000003.png"];
    for f in files {
        let read = |k: usize| std::fs::read(dirs[k].path().join(f)).unwrap();
        assert_eq!(read(0), read(1), "{f} differs between runs of one seed");
        if f != "camera.json" {
            assert_ne!(read(0), read(2), "{f} is the same for two seeds");
        }
    }
}

#[test]
fn written_files_follow_the_contract_formats() {
    let dir = tempfile::tempdir().unwrap();
    let config = Config { width: 64, height: 36, seconds: 1.0, fps: 10.0, ..small(3) };
    let gt = write_dataset(dir.path(), &config).unwrap();
    let camera = markerless_geom::Camera::from_json_file(&dir.path().join("camera.json")).unwrap();
    assert_eq!((camera.width(), camera.height()), (64, 36));
    let frames = std::fs::read_to_string(dir.path().join("frames.csv")).unwrap();
    let lines: Vec<&str> = frames.lines().collect();
    assert_eq!(lines[0], "frame,t");
    assert_eq!(lines.len(), 11);
    let t0: f64 = lines[1].split(',').nth(1).unwrap().parse().unwrap();
    assert!((t0 - gt.time_offset_s).abs() < 1e-12 && (0.3..1.0).contains(&t0));
    let imu = std::fs::read_to_string(dir.path().join("imu.csv")).unwrap();
    let rows: Vec<Vec<f64>> =
        imu.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(imu.lines().next(), Some("t,gx,gy,gz,ax,ay,az"));
    assert!(rows.iter().all(|r| r.len() == 7));
    assert_eq!(rows[0][0], 0.0);
    let last_frame_t = t0 + 0.9;
    assert!(rows.last().unwrap()[0] > last_frame_t, "IMU ends before the last frame");
    assert!((rows[1][0] - rows[0][0] - 0.01).abs() < 1e-12);
    let text = std::fs::read_to_string(dir.path().join("gt.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["R_cam_imu"][1][1], -1.0);
    assert_eq!(json["frames"].as_array().unwrap().len(), 10);
    assert!(dir.path().join("frames/000009.png").exists());
}

#[test]
fn bad_settings_are_rejected_by_name() {
    let err = PileSim::new(&Config { width: 4, ..Config::default() }).err().unwrap();
    assert!(matches!(err, SimError::Config { field: "width", .. }), "{err}");
    let err = PileSim::new(&Config { fps: f64::NAN, ..Config::default() }).err().unwrap();
    assert!(err.to_string().contains("fps"), "{err}");
    // Barrel distortion this strong folds back before the image corners: not a usable lens.
    let err = PileSim::new(&Config { distortion: Some([-0.5, 0.0]), ..Config::default() }).err().unwrap();
    assert!(matches!(err, SimError::Config { field: "distortion", .. }), "{err}");
    let sim =
        PileSim::new(&Config { seconds: 0.5, fps: 4.0, width: 32, height: 18, ..Config::default() }).unwrap();
    assert!(matches!(sim.render_frame(2), Err(SimError::Frame { index: 2, count: 2 })));
    let frames: Vec<_> = sim.frames().collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[1], sim.render_frame(1).unwrap());
}
