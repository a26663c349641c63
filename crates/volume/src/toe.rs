//! The pile's footprint: cells standing above the base, the component the walk circles, its toe
//! ring (the cells just outside the foot) and a toe outline for display.

use serde::Serialize;

use crate::error::VolumeError;
use crate::heightfield::HeightField;

/// The selected pile's footprint on a [`HeightField`] grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PileRegion {
    /// Per cell: inside the pile's toe line.
    pub mask: Vec<bool>,
    /// Cells just outside the mask (4-neighbours), i.e. along the toe line.
    pub toe_ring: Vec<usize>,
    /// Toe outline `(a, b)` (m): the convex hull of the footprint, counter-clockwise.
    pub toe_polygon: Vec<[f64; 2]>,
    /// How many times the camera path winds around the footprint's centroid (1 = full circle).
    pub winding: f64,
    /// Other candidate piles found (count), not measured.
    pub other_piles: usize,
}

/// 8-connected components of the true cells of a row-major `nx`-wide grid, as index lists.
pub(crate) fn components(nx: usize, cells: &[bool]) -> Vec<Vec<usize>> {
    connected(nx, cells, true)
}

/// 4-connected components of the true cells of a row-major `nx`-wide grid, as index lists.
pub(crate) fn components4(nx: usize, cells: &[bool]) -> Vec<Vec<usize>> {
    connected(nx, cells, false)
}

fn connected(nx: usize, cells: &[bool], diagonal: bool) -> Vec<Vec<usize>> {
    let ny = (cells.len() / nx.max(1)) as isize;
    let nx = nx as isize;
    let mut label = vec![false; cells.len()];
    let mut out = Vec::new();
    for s in 0..cells.len() {
        if !cells[s] || label[s] {
            continue;
        }
        let mut comp = vec![s];
        label[s] = true;
        let mut q = 0;
        while q < comp.len() {
            let k = comp[q];
            q += 1;
            let (i, j) = (k as isize % nx, k as isize / nx);
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (x, y) = (i + di, j + dj);
                    if x < 0 || y < 0 || x >= nx || y >= ny || (!diagonal && di != 0 && dj != 0) {
                        continue;
                    }
                    let n = (y * nx + x) as usize;
                    if cells[n] && !label[n] {
                        label[n] = true;
                        comp.push(n);
                    }
                }
            }
        }
        out.push(comp);
    }
    out
}

/// One 8-neighbour dilation (`grow`) or erosion of `mask`; outside the grid counts as empty.
fn step(field: &HeightField, mask: &[bool], grow: bool) -> Vec<bool> {
    let (nx, ny) = (field.nx as isize, field.ny as isize);
    (0..mask.len())
        .map(|k| {
            let (i, j) = ((k % field.nx) as isize, (k / field.nx) as isize);
            let mut any = false;
            let mut all = true;
            for dj in -1..=1 {
                for di in -1..=1 {
                    let (x, y) = (i + di, j + dj);
                    let v = x >= 0 && y >= 0 && x < nx && y < ny && mask[(y * nx + x) as usize];
                    any |= v;
                    all &= v;
                }
            }
            if grow {
                any
            } else {
                all
            }
        })
        .collect()
}

/// Grows `mask` by up to `steps` 8-neighbour rings into seen cells standing more than `floor_m`
/// above the base, i.e. down the pile's flanks to its toe.
fn follow_flanks(field: &HeightField, above: &[f64], floor_m: f64, steps: usize, mask: &mut [bool]) {
    for _ in 0..steps {
        let grown = step(field, mask, true);
        let mut changed = false;
        for k in 0..mask.len() {
            if grown[k] && !mask[k] && above[k] > floor_m {
                mask[k] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Signed turns (1 = one full circle) the path `(a, b)` makes around `c`.
fn winding(path: &[[f64; 2]], c: [f64; 2]) -> f64 {
    let ang: Vec<f64> = path.iter().map(|p| (p[1] - c[1]).atan2(p[0] - c[0])).collect();
    let mut total = 0.0;
    for w in ang.windows(2) {
        let mut d = w[1] - w[0];
        while d > std::f64::consts::PI {
            d -= std::f64::consts::TAU;
        }
        while d < -std::f64::consts::PI {
            d += std::f64::consts::TAU;
        }
        total += d;
    }
    total / std::f64::consts::TAU
}

/// Counter-clockwise convex hull (monotone chain) of points.
fn convex_hull(mut p: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross =
        |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0 {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// Where the pile's foot is searched for, around the cells clearly above the base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToeParams {
    /// Height above the base (m) from which a cell is certainly pile.
    pub threshold_m: f64,
    /// Height above the base (m) down to which the flanks are followed outwards to the toe.
    pub floor_m: f64,
    /// Farthest the toe is followed outwards from the certain pile (m).
    pub search_m: f64,
    /// Smallest footprint (m²) accepted as a pile.
    pub min_area_m2: f64,
    /// Horizontal `(a, b)` (m) of a point on the pile to measure (`--region`); `None` picks the
    /// pile the walk circles.
    pub at: Option<[f64; 2]>,
}

/// Picks the pile: cells whose height above the base (`above`, NaN unseen) exceeds
/// `threshold_m`, grouped into 8-connected components of at least `min_area_m2`; the component
/// the camera path (`path`, horizontal `(a, b)` of the keyframe centres in walk order) winds
/// around most is chosen (ties: the larger), or with `at` the one nearest that point. Its footprint follows the flanks outwards through
/// seen cells above `floor_m` (at most `search_m`), is morphologically closed, grown by one cell
/// and filled (enclosed unseen or low cells belong to the pile).
pub fn select_pile(
    field: &HeightField,
    above: &[f64],
    toe: &ToeParams,
    path: &[[f64; 2]],
) -> Result<PileRegion, VolumeError> {
    let ToeParams { threshold_m, floor_m, search_m, min_area_m2, at } = *toe;
    let cells: Vec<bool> = above.iter().map(|h| *h > threshold_m).collect();
    let area = field.cell_m * field.cell_m;
    let comps: Vec<Vec<usize>> =
        components(field.nx, &cells).into_iter().filter(|c| c.len() as f64 * area >= min_area_m2).collect();
    let scored: Vec<(f64, usize)> = comps
        .iter()
        .map(|c| {
            let (sa, sb) = c.iter().fold((0.0, 0.0), |(sa, sb), &k| {
                let p = field.centre(k);
                (sa + p[0], sb + p[1])
            });
            let n = c.len() as f64;
            (winding(path, [sa / n, sb / n]).abs(), c.len())
        })
        .collect();
    let best = match at {
        Some(p) => (0..comps.len()).min_by(|&i, &j| {
            let d = |c: &Vec<usize>| {
                c.iter()
                    .map(|&k| {
                        let q = field.centre(k);
                        (q[0] - p[0]).hypot(q[1] - p[1])
                    })
                    .fold(f64::INFINITY, f64::min)
            };
            d(&comps[i]).total_cmp(&d(&comps[j]))
        }),
        None => (0..comps.len()).max_by(|&i, &j| {
            let (wi, ni) = scored[i];
            let (wj, nj) = scored[j];
            if (wi - wj).abs() > 0.25 {
                wi.total_cmp(&wj)
            } else {
                ni.cmp(&nj)
            }
        }),
    };
    let Some(best) = best else {
        return Err(VolumeError::NoPile(format!(
            "no area of at least {min_area_m2} m² stands more than {threshold_m} m above the base"
        )));
    };
    let mut mask = vec![false; cells.len()];
    for &k in &comps[best] {
        mask[k] = true;
    }
    follow_flanks(field, above, floor_m, (search_m / field.cell_m).round() as usize, &mut mask);
    // Morphological closing (bridges unseen gaps of up to 2·CLOSE cells in the footprint's
    // outline), then one more cell of growth so the toe wedge below the threshold is included.
    const CLOSE: usize = 3;
    for _ in 0..CLOSE + 1 {
        mask = step(field, &mask, true);
    }
    for _ in 0..CLOSE {
        mask = step(field, &mask, false);
    }
    // Close: every cell not reachable from the grid border without crossing the mask is inside.
    let mut outside = vec![false; mask.len()];
    let mut stack: Vec<usize> = (0..mask.len())
        .filter(|&k| {
            let (i, j) = (k % field.nx, k / field.nx);
            (i == 0 || j == 0 || i + 1 == field.nx || j + 1 == field.ny) && !mask[k]
        })
        .collect();
    for &k in &stack {
        outside[k] = true;
    }
    while let Some(k) = stack.pop() {
        for q in field.neighbours4(k) {
            if !mask[q] && !outside[q] {
                outside[q] = true;
                stack.push(q);
            }
        }
    }
    for k in 0..mask.len() {
        mask[k] = !outside[k];
    }
    let toe_ring: Vec<usize> =
        (0..mask.len()).filter(|&k| !mask[k] && field.neighbours4(k).any(|q| mask[q])).collect();
    let half = 0.5 * field.cell_m;
    let corners: Vec<[f64; 2]> = (0..mask.len())
        .filter(|&k| mask[k])
        .flat_map(|k| {
            let [a, b] = field.centre(k);
            [[a - half, b - half], [a + half, b - half], [a + half, b + half], [a - half, b + half]]
        })
        .collect();
    Ok(PileRegion {
        mask,
        toe_ring,
        toe_polygon: convex_hull(corners),
        winding: scored[best].0,
        other_piles: comps.len() - 1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_piles() -> (HeightField, Vec<f64>) {
        let mut pts = Vec::new();
        for i in 0..200 {
            for j in 0..100 {
                let (a, b) = (i as f64 * 0.1 - 10.0, j as f64 * 0.1 - 5.0);
                let p1 = 1.0 - ((a + 5.0).powi(2) + b * b).sqrt() / 2.0;
                let p2 = 1.0 - ((a - 5.0).powi(2) + b * b).sqrt() / 1.5;
                pts.push([a, b, p1.max(p2).max(0.0)]);
            }
        }
        let f = HeightField::from_points(&pts, [-10.05, 9.95, -5.05, 4.95], 0.1, 1);
        let above = f.height.clone();
        (f, above)
    }

    /// A closed walk of 36 steps around `(cx, 0)` at `radius`, metres.
    fn circle(cx: f64, radius: f64) -> Vec<[f64; 2]> {
        (0..=36)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 36.0;
                [cx + radius * t.cos(), radius * t.sin()]
            })
            .collect()
    }

    #[test]
    fn picks_the_pile_the_walk_circles() {
        let (f, above) = two_piles();
        for (centre, radius) in [(-5.0, 2.0), (5.0, 1.5)] {
            let path = circle(centre, 4.0);
            let toe =
                ToeParams { threshold_m: 0.2, floor_m: 0.05, search_m: 1.0, min_area_m2: 0.5, at: None };
            let r = select_pile(&f, &above, &toe, &path).unwrap();
            assert!((r.winding - 1.0).abs() < 0.05, "{}", r.winding);
            assert_eq!(r.other_piles, 1);
            let area = r.mask.iter().filter(|m| **m).count() as f64 * 0.01;
            let truth = std::f64::consts::PI * radius * radius;
            assert!((area - truth).abs() / truth < 0.1, "area {area} vs {truth}");
            let inside = r.mask[f.index(centre, 0.0).unwrap()];
            assert!(inside);
        }
    }

    #[test]
    fn region_point_picks_the_other_pile() {
        let (f, above) = two_piles();
        // The walk circles the left pile; the point asks for the right one.
        let path = circle(-5.0, 4.0);
        let toe = ToeParams {
            threshold_m: 0.2,
            floor_m: 0.02,
            search_m: 1.0,
            min_area_m2: 0.5,
            at: Some([4.0, 0.5]),
        };
        let r = select_pile(&f, &above, &toe, &path).unwrap();
        assert!(r.mask[f.index(5.0, 0.0).unwrap()] && !r.mask[f.index(-5.0, 0.0).unwrap()]);
    }

    #[test]
    fn flanks_are_followed_down_to_the_floor() {
        let (f, above) = two_piles();
        let path = circle(-5.0, 4.0);
        let area = |floor_m: f64, search_m: f64| {
            let toe = ToeParams { threshold_m: 0.5, floor_m, search_m, min_area_m2: 0.5, at: None };
            select_pile(&f, &above, &toe, &path).unwrap().mask.iter().filter(|m| **m).count() as f64 * 0.01
        };
        // Cone of radius 2 m and height 1 m: above 0.5 m it has radius 1 m.
        let truth = std::f64::consts::PI * 4.0;
        let (near, followed) = (area(0.02, 0.0), area(0.02, 1.5));
        assert!(near < 0.5 * truth, "without following {near} m²");
        assert!((followed - truth).abs() / truth < 0.1, "followed {followed} vs {truth} m²");
    }

    #[test]
    fn flat_ground_has_no_pile() {
        let (f, above) = two_piles();
        let flat: Vec<f64> = above.iter().map(|_| 0.0).collect();
        assert!(matches!(
            select_pile(
                &f,
                &flat,
                &ToeParams { threshold_m: 0.05, floor_m: 0.02, search_m: 1.0, min_area_m2: 0.5, at: None },
                &[[0.0, 0.0], [1.0, 1.0]]
            ),
            Err(VolumeError::NoPile(_))
        ));
    }
}
