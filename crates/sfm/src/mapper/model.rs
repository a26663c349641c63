//! One model under construction: its map, the initial pair that holds its gauge, growth by
//! registering views one at a time (each followed by triangulation and a local adjustment,
//! with periodic global ones), and merging with a second model grown elsewhere in the same
//! views when the two share a registered view.

use markerless_geom::robust::ImageUnits;
use markerless_geom::{umeyama, Se3, Sim3};
use nalgebra::Vector3;

use super::init::{find_initial_pair, InitialPair};
use super::order::{local_window, RegistrationOrder, Scheduler};
use super::register::register;
use super::state::Map;
use super::{bundle, MapError, MapperOptions};

/// A model: the map, the pair it started from (its gauge) and the adjustments run on it.
pub(super) struct Model {
    pub map: Map,
    pub pair: InitialPair,
    pub bundles: usize,
}

impl Model {
    /// Starts a model in `map` (no view registered) from the best initial pair of views not
    /// `taken`: their poses, points and one adjustment.
    pub fn start(
        mut map: Map,
        order: RegistrationOrder,
        opts: &MapperOptions,
        taken: &[bool],
    ) -> Result<Model, MapError> {
        let pair = find_initial_pair(&map, order, opts, taken).map_err(MapError::NoInitialPair)?;
        map.views[pair.first].pose = Some(Se3::identity());
        map.views[pair.second].pose = Some(pair.relative);
        triangulate_view(&mut map, pair.second, opts);
        let mut model = Model { map, pair, bundles: 0 };
        model.adjust(&[model.pair.first, model.pair.second], opts, false)?;
        Ok(model)
    }

    /// The views holding the gauge: the initial pair.
    pub fn gauge(&self) -> (usize, usize) {
        (self.pair.first, self.pair.second)
    }

    /// Bundle adjustment of the registered views among `views` (and of the intrinsics
    /// [`MapperOptions::refine_intrinsics`] names, with `intrinsics`), then outlier filtering.
    pub fn adjust(
        &mut self,
        views: &[usize],
        opts: &MapperOptions,
        intrinsics: bool,
    ) -> Result<(), MapError> {
        let gauge = self.gauge();
        bundle::adjust(&mut self.map, views, gauge, opts, intrinsics)?;
        self.bundles += 1;
        self.map.filter_outliers(opts.max_error_px, opts.min_triangulation_angle_deg.to_radians());
        Ok(())
    }

    /// Adjusts every registered view, and the intrinsics to refine.
    pub fn adjust_all(&mut self, opts: &MapperOptions) -> Result<(), MapError> {
        let all: Vec<usize> = self.map.registered().collect();
        self.adjust(&all, opts, true)
    }

    /// Registers views in `order` until none is left to try; returns the scheduler, which
    /// knows why the others failed.
    pub fn grow(
        &mut self,
        order: RegistrationOrder,
        opts: &MapperOptions,
        units: ImageUnits,
    ) -> Result<Scheduler, MapError> {
        let (first, second) = self.gauge();
        let mut scheduler = Scheduler::new(order, &self.map, first, second);
        let mut recent: Vec<usize> = vec![first, second];
        let mut step = 0;
        while let Some(v) = scheduler.next(&self.map, opts) {
            step += 1;
            if let Err(reason) = register(&mut self.map, v, opts, units) {
                scheduler.failed(&self.map, v, reason.to_string());
                continue;
            }
            scheduler.registered(v);
            self.map.extend_landmarks(v as u32, opts.max_error_px);
            triangulate_view(&mut self.map, v, opts);
            recent.push(v);
            let window = local_window(order, &self.map, &recent, v, opts);
            self.adjust(&window, opts, false)?;
            if step % opts.global_every == 0 {
                self.adjust_all(opts)?;
            }
        }
        Ok(scheduler)
    }

    /// Merges `other`, a model of the same views started elsewhere, when both registered at
    /// least one common view and together with the tracks both triangulated that gives three
    /// or more correspondences: `other`'s views are mapped by the Sim(3) of the common camera
    /// centres and points, its new views' tracks triangulated, and the whole adjusted. The
    /// merge is kept only if every view it adds still sees `opts.min_registration_inliers`
    /// landmarks (or [`MapperOptions::min_points_with_rays`]) within the error bound; returns
    /// whether it was.
    pub fn merge(&mut self, other: &Model, opts: &MapperOptions) -> Result<bool, MapError> {
        let n = self.map.views.len();
        let both = |v: &usize| self.map.views[*v].pose.is_some() && other.map.views[*v].pose.is_some();
        let common: Vec<usize> = (0..n).filter(both).collect();
        let added: Vec<usize> = (0..n)
            .filter(|&v| self.map.views[v].pose.is_none() && other.map.views[v].pose.is_some())
            .collect();
        if common.is_empty() || added.is_empty() {
            return Ok(false);
        }
        let Some(sim) = similarity(&other.map, &self.map, &common) else { return Ok(false) };
        let bundles = self.bundles + other.bundles;
        let mut merged = Model { map: self.map.clone(), pair: self.pair.clone(), bundles };
        for &v in &added {
            let pose = other.map.views[v].pose.expect("registered in the other model");
            merged.map.views[v].pose = Some(sim.transform_pose(&pose));
        }
        for &v in &added {
            merged.map.extend_landmarks(v as u32, opts.max_error_px);
            triangulate_view(&mut merged.map, v, opts);
        }
        merged.adjust_all(opts)?;
        let min_seen = opts.min_visible();
        let seen = |v: usize| merged.map.views[v].obs.iter().filter(|o| o.landmark.is_some()).count();
        if added.iter().any(|&v| seen(v) < min_seen) {
            return Ok(false);
        }
        *self = merged;
        Ok(true)
    }
}

/// The Sim(3) taking `from`'s world to `to`'s: Umeyama on the centres of the `common` views
/// and the points of tracks both triangulated, refitted once without the correspondences
/// farther than three times the median residual; `None` with fewer than three.
fn similarity(from: &Map, to: &Map, common: &[usize]) -> Option<Sim3> {
    let centre = |m: &Map, v: usize| m.views[v].pose.expect("common view is registered").centre();
    let live = |m: &Map, t: usize| Some(m.landmarks[m.live_landmark(t as u32)? as usize].xyz);
    let (mut src, mut dst): (Vec<Vector3<f64>>, Vec<Vector3<f64>>) =
        common.iter().map(|&v| (centre(from, v), centre(to, v))).unzip();
    for t in 0..from.track_landmark.len() {
        if let (Some(a), Some(b)) = (live(from, t), live(to, t)) {
            src.push(a);
            dst.push(b);
        }
    }
    let sim = umeyama(&src, &dst, true).ok()?;
    let residuals: Vec<f64> = src.iter().zip(&dst).map(|(a, b)| (sim.act(a) - b).norm()).collect();
    let mut sorted = residuals.clone();
    sorted.sort_by(f64::total_cmp);
    let bound = 3.0 * sorted[sorted.len() / 2];
    let keep: Vec<usize> = (0..src.len()).filter(|&i| residuals[i] <= bound).collect();
    if keep.len() == src.len() {
        return Some(sim);
    }
    let pick = |v: &[Vector3<f64>]| keep.iter().map(|&i| v[i]).collect::<Vec<_>>();
    umeyama(&pick(&src), &pick(&dst), true).ok()
}

/// Triangulates every track seen in view `v` that has no landmark yet; returns how many.
pub(super) fn triangulate_view(map: &mut Map, v: usize, opts: &MapperOptions) -> usize {
    let tracks: Vec<u32> = map.views[v]
        .obs
        .iter()
        .filter(|o| map.track_landmark[o.track as usize].is_none())
        .map(|o| o.track)
        .collect();
    tracks.into_iter().filter(|&t| map.triangulate_track(t, opts)).count()
}
