//! Registration order: sequential for video keyframes (outwards from the initial pair), or the
//! next-best-view rule for unordered photos (COLMAP's: the unregistered view seeing the most
//! triangulated points, spread over the image, scored by a visibility pyramid), and the views
//! each local bundle adjustment refines.

use super::state::Map;
use super::{MapperOptions, RegistrationFailure};

/// How the mapper picks the next view to register.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RegistrationOrder {
    /// Video order: the views between the initial pair, the later ones, then the earlier ones
    /// backwards; each is tried once. Local adjustment refines the newest views.
    Sequential,
    /// Unordered photos: always the best-scoring unregistered view; a view that failed is
    /// retried after another one registers. Local adjustment refines the new view and the
    /// views sharing the most points with it.
    NextBestView,
}

/// Levels of the visibility pyramid (cells 2×2 up to 2^L × 2^L).
const PYRAMID_LEVELS: u32 = 6;
/// Attempts per view under [`RegistrationOrder::NextBestView`].
const MAX_ATTEMPTS: u32 = 3;

/// Hands out the views to register and collects the failures.
pub(super) struct Scheduler {
    order: RegistrationOrder,
    /// Sequential: the views still to try, next last.
    queue: Vec<usize>,
    /// Per view: the last failure, if any.
    failure: Vec<Option<String>>,
    /// Per view: attempts so far.
    attempts: Vec<u32>,
    /// Per view: failed since the last successful registration.
    blocked: Vec<bool>,
    /// Sequential: failures in the order they happened.
    failures: Vec<RegistrationFailure>,
}

impl Scheduler {
    /// A scheduler for `map` whose initial pair `(first, second)` is registered.
    pub fn new(order: RegistrationOrder, map: &Map, first: usize, second: usize) -> Self {
        let n = map.views.len();
        let mut queue: Vec<usize> =
            (first + 1..second).chain(second + 1..n).chain((0..first).rev()).collect();
        queue.reverse();
        Self {
            order,
            queue,
            failure: vec![None; n],
            attempts: vec![0; n],
            blocked: vec![false; n],
            failures: Vec::new(),
        }
    }

    /// The next view to try, or `None` when none is left.
    pub fn next(&mut self, map: &Map, opts: &MapperOptions) -> Option<usize> {
        let v = match self.order {
            RegistrationOrder::Sequential => self.queue.pop()?,
            RegistrationOrder::NextBestView => {
                let candidates = (0..map.views.len()).filter(|&v| {
                    map.views[v].pose.is_none() && !self.blocked[v] && self.attempts[v] < MAX_ATTEMPTS
                });
                let scored = candidates.filter_map(|v| {
                    let (visible, score) = visibility_score(map, v);
                    (visible >= opts.min_visible()).then_some((score, v))
                });
                // Highest score, ties to the lower index.
                scored.max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))?.1
            }
        };
        self.attempts[v] += 1;
        Some(v)
    }

    /// View `v` could not be registered.
    pub fn failed(&mut self, map: &Map, v: usize, reason: String) {
        if self.order == RegistrationOrder::Sequential {
            self.failures.push(RegistrationFailure { frame: map.views[v].frame, reason: reason.clone() });
        }
        self.blocked[v] = true;
        self.failure[v] = Some(reason);
    }

    /// View `v` was registered: the views that failed get another chance.
    pub fn registered(&mut self, v: usize) {
        self.blocked.iter_mut().for_each(|b| *b = false);
        self.failure[v] = None;
    }

    /// The views left unregistered and why: sequential failures in the order they happened,
    /// next-best-view ones in view order (with the last failure, or how few points they saw).
    pub fn into_failures(self, map: &Map, opts: &MapperOptions) -> Vec<RegistrationFailure> {
        if self.order == RegistrationOrder::Sequential {
            return self.failures;
        }
        let unregistered = (0..map.views.len()).filter(|&v| map.views[v].pose.is_none());
        unregistered
            .map(|v| {
                let reason = self.failure[v].clone().unwrap_or_else(|| {
                    format!(
                        "it sees only {} triangulated points (need {}): too little overlap with the registered photos",
                        visibility_score(map, v).0,
                        opts.min_visible()
                    )
                });
                RegistrationFailure { frame: map.views[v].frame, reason }
            })
            .collect()
    }
}

/// Observations of view `v` whose track has a live landmark, and their visibility-pyramid
/// score: at level `l` the image is cut into `2^l × 2^l` cells and each occupied cell adds
/// `2^l`, so points spread over the image outscore as many points in one corner.
fn visibility_score(map: &Map, v: usize) -> (usize, u64) {
    let (w, h) = (map.camera.width() as f64, map.camera.height() as f64);
    let side = 1usize << PYRAMID_LEVELS;
    let mut occupied = vec![false; side * side];
    let mut visible = 0;
    for o in &map.views[v].obs {
        if map.live_landmark(o.track).is_none() {
            continue;
        }
        visible += 1;
        let cell =
            |p: f64, size: f64| ((p + 0.5) / size * side as f64).clamp(0.0, side as f64 - 1.0) as usize;
        occupied[cell(o.px.y, h) * side + cell(o.px.x, w)] = true;
    }
    let mut score = 0;
    for level in 1..=PYRAMID_LEVELS {
        let cells = 1usize << level;
        let shift = PYRAMID_LEVELS - level;
        let mut seen = vec![false; cells * cells];
        for (i, _) in occupied.iter().enumerate().filter(|(_, &o)| o) {
            let (y, x) = (i / side, i % side);
            seen[(y >> shift) * cells + (x >> shift)] = true;
        }
        score += seen.iter().filter(|&&s| s).count() as u64 * (1 << level);
    }
    (visible, score)
}

/// The views the local adjustment after registering `v` refines: sequentially the newest
/// `local_window` registered views (`recent`, oldest first, ends with `v`); for unordered
/// photos `v` and the registered views sharing the most live landmarks with it.
pub(super) fn local_window(
    order: RegistrationOrder,
    map: &Map,
    recent: &[usize],
    v: usize,
    opts: &MapperOptions,
) -> Vec<usize> {
    match order {
        RegistrationOrder::Sequential => recent.iter().rev().take(opts.local_window).copied().collect(),
        RegistrationOrder::NextBestView => {
            let mut shared = vec![0usize; map.views.len()];
            for o in &map.views[v].obs {
                let Some(l) = o.landmark else { continue };
                for &(u, _) in &map.landmarks[l as usize].obs {
                    shared[u as usize] += 1;
                }
            }
            shared[v] = 0;
            let mut others: Vec<usize> = (0..map.views.len()).filter(|&u| shared[u] > 0).collect();
            others.sort_by(|&a, &b| shared[b].cmp(&shared[a]).then(a.cmp(&b)));
            std::iter::once(v).chain(others.into_iter().take(opts.local_window.saturating_sub(1))).collect()
        }
    }
}
