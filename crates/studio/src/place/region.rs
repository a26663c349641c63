//! Binary masks on a pixel grid and the region `place` keeps: morphology with square windows,
//! the connected component under the user's rectangle with its holes filled, and its outer
//! outline traced and simplified into a polygon (pixel coordinates).

/// A binary mask, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// One flag per pixel.
    pub on: Vec<bool>,
}

impl Mask {
    /// A mask of `width × height` set by `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> bool) -> Self {
        let on = (0..width * height).map(|k| f(k % width, k / width)).collect();
        Self { width, height, on }
    }

    /// Whether pixel (x, y) is set (false outside).
    pub fn get(&self, x: isize, y: isize) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.on[y as usize * self.width + x as usize]
    }

    /// Pixels set.
    pub fn count(&self) -> usize {
        self.on.iter().filter(|&&v| v).count()
    }

    /// Each pixel set when `any` (dilation) or `all` (erosion) of the `(2r+1)²` window is set;
    /// outside the image counts as unset for dilation and set for erosion.
    fn filter(&self, r: usize, dilate: bool) -> Self {
        let (w, h) = (self.width, self.height);
        let target = dilate;
        // Separable: rows, then columns, by the distance to the nearest pixel equal to `target`.
        let pass = |src: &[bool], len: usize, lines: usize, at: &dyn Fn(usize, usize) -> usize| {
            let mut out = vec![!target; src.len()];
            for line in 0..lines {
                let mut last: Option<usize> = None;
                let mut near = vec![usize::MAX; len];
                for i in 0..len {
                    if src[at(line, i)] == target {
                        last = Some(i);
                    }
                    near[i] = last.map_or(usize::MAX, |l| i - l);
                }
                last = None;
                for i in (0..len).rev() {
                    if src[at(line, i)] == target {
                        last = Some(i);
                    }
                    let d = near[i].min(last.map_or(usize::MAX, |l| l - i));
                    if d <= r {
                        out[at(line, i)] = target;
                    }
                }
            }
            out
        };
        let rows = pass(&self.on, w, h, &|y, x| y * w + x);
        let on = pass(&rows, h, w, &|x, y| y * w + x);
        Self { width: w, height: h, on }
    }

    /// Morphological closing (dilate, then erode) with a `(2r+1)²` square: fills gaps narrower
    /// than the square.
    pub fn closed(&self, r: usize) -> Self {
        self.filter(r, true).filter(r, false)
    }

    /// Morphological opening (erode, then dilate): removes parts narrower than the square.
    pub fn opened(&self, r: usize) -> Self {
        self.filter(r, false).filter(r, true)
    }

    /// 4-connected components: a label per pixel (0 = unset, components from 1) and their count.
    fn components(&self) -> (Vec<u32>, u32) {
        let (w, h) = (self.width, self.height);
        let mut label = vec![0u32; w * h];
        let mut next = 0;
        let mut stack = Vec::new();
        for start in 0..w * h {
            if !self.on[start] || label[start] != 0 {
                continue;
            }
            next += 1;
            label[start] = next;
            stack.push(start);
            while let Some(k) = stack.pop() {
                let (x, y) = (k % w, k / w);
                let mut visit = |n: usize| {
                    if self.on[n] && label[n] == 0 {
                        label[n] = next;
                        stack.push(n);
                    }
                };
                if x > 0 {
                    visit(k - 1);
                }
                if x + 1 < w {
                    visit(k + 1);
                }
                if y > 0 {
                    visit(k - w);
                }
                if y + 1 < h {
                    visit(k + w);
                }
            }
        }
        (label, next)
    }

    /// The component with the most pixels inside `rect` (`x0, y0, x1, y1`, inclusive pixel
    /// bounds), `None` when no set pixel is inside.
    pub fn component_in(&self, rect: [usize; 4]) -> Option<Self> {
        let (label, count) = self.components();
        let mut votes = vec![0usize; count as usize + 1];
        for y in rect[1]..=rect[3].min(self.height - 1) {
            for x in rect[0]..=rect[2].min(self.width - 1) {
                votes[label[y * self.width + x] as usize] += 1;
            }
        }
        let best = (1..votes.len()).max_by_key(|&l| (votes[l], std::cmp::Reverse(l)))?;
        (votes[best] > 0).then(|| Self {
            width: self.width,
            height: self.height,
            on: label.iter().map(|&l| l as usize == best).collect(),
        })
    }

    /// The mask with every hole (unset region not connected to the border) set.
    pub fn filled(&self) -> Self {
        let outside =
            Self { width: self.width, height: self.height, on: self.on.iter().map(|v| !v).collect() };
        let (label, count) = outside.components();
        let mut touches = vec![false; count as usize + 1];
        let (w, h) = (self.width, self.height);
        for x in 0..w {
            touches[label[x] as usize] = true;
            touches[label[(h - 1) * w + x] as usize] = true;
        }
        for y in 0..h {
            touches[label[y * w] as usize] = true;
            touches[label[y * w + w - 1] as usize] = true;
        }
        let on = self.on.iter().zip(&label).map(|(&v, &l)| v || !touches[l as usize]).collect();
        Self { width: w, height: h, on }
    }

    /// The outer boundary of the region holding the first set pixel (raster order) as the
    /// centres of its boundary pixels in order, clockwise on screen (radial sweep over the
    /// 8 neighbours, stopped by Jacob's criterion); empty for an empty mask.
    pub fn outline(&self) -> Vec<[f64; 2]> {
        // Neighbours clockwise on screen (y down) from west: W, NW, N, NE, E, SE, S, SW.
        const DIRS: [(isize, isize); 8] =
            [(-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1)];
        let Some(k) = self.on.iter().position(|&v| v) else { return Vec::new() };
        let start = ((k % self.width) as isize, (k / self.width) as isize);
        let (mut p, mut back, mut first) = (start, 0, None);
        let mut out = Vec::new();
        // The topmost-leftmost pixel is entered from the west, which is unset.
        for _ in 0..=4 * self.on.len() {
            let Some(d) =
                (1..=8).map(|i| (back + i) % 8).find(|&d| self.get(p.0 + DIRS[d].0, p.1 + DIRS[d].1))
            else {
                break; // a single pixel
            };
            if p == start {
                if first == Some(d) {
                    break;
                }
                first.get_or_insert(d);
            }
            out.push([p.0 as f64, p.1 as f64]);
            p = (p.0 + DIRS[d].0, p.1 + DIRS[d].1);
            back = (d + 4) % 8;
        }
        if out.is_empty() {
            out.push([start.0 as f64, start.1 as f64]);
        }
        out
    }
}

/// A closed polygon simplified by Douglas–Peucker: no dropped vertex is farther than `tolerance`
/// from the simplified outline.
pub fn simplify(polygon: &[[f64; 2]], tolerance: f64) -> Vec<[f64; 2]> {
    if polygon.len() < 4 {
        return polygon.to_vec();
    }
    // Split the ring at its first vertex and the vertex farthest from it.
    let d2 = |a: &[f64; 2], b: &[f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let far = (1..polygon.len())
        .max_by(|&i, &j| d2(&polygon[0], &polygon[i]).total_cmp(&d2(&polygon[0], &polygon[j])))
        .unwrap_or(1);
    let mut keep = vec![false; polygon.len()];
    keep[0] = true;
    keep[far] = true;
    let ring: Vec<[f64; 2]> = polygon.iter().chain(std::iter::once(&polygon[0])).copied().collect();
    let mut stack = vec![(0, far), (far, polygon.len())];
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (ring[a], ring[b]);
        let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
        let len = dx.hypot(dy);
        let dist = |p: &[f64; 2]| {
            if len < 1e-12 {
                d2(p, &pa).sqrt()
            } else {
                ((p[0] - pa[0]) * dy - (p[1] - pa[1]) * dx).abs() / len
            }
        };
        if let Some((i, d)) = (a + 1..b).map(|i| (i, dist(&ring[i]))).max_by(|x, y| x.1.total_cmp(&y.1)) {
            if d > tolerance {
                keep[i] = true;
                stack.push((a, i));
                stack.push((i, b));
            }
        }
    }
    polygon.iter().zip(&keep).filter(|(_, &k)| k).map(|(p, _)| *p).collect()
}

/// Area of a simple polygon (shoelace; positive when counter-clockwise in a y-up frame).
pub fn signed_area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect_mask(w: usize, h: usize, r: [usize; 4]) -> Mask {
        Mask::from_fn(w, h, |x, y| x >= r[0] && x <= r[2] && y >= r[1] && y <= r[3])
    }

    #[test]
    fn closing_fills_gaps_and_opening_removes_specks() {
        let mut m = rect_mask(40, 30, [5, 5, 30, 20]);
        m.on[12 * 40 + 12] = false; // a one-pixel hole
        m.on[2 * 40 + 36] = true; // a speck
        let cleaned = m.closed(1).opened(1);
        assert_eq!(cleaned, rect_mask(40, 30, [5, 5, 30, 20]));
    }

    #[test]
    fn the_component_under_the_rectangle_wins_and_holes_are_filled() {
        let mut m = rect_mask(50, 40, [2, 2, 10, 10]);
        let big = rect_mask(50, 40, [20, 5, 45, 35]);
        for (a, b) in m.on.iter_mut().zip(&big.on) {
            *a |= b;
        }
        m.on[20 * 50 + 30] = false;
        let c = m.component_in([25, 10, 30, 15]).unwrap().filled();
        assert_eq!(c, big);
        assert!(Mask::from_fn(5, 5, |_, _| false).component_in([0, 0, 4, 4]).is_none());
    }

    #[test]
    fn a_rectangles_outline_simplifies_to_its_four_corners() {
        let m = rect_mask(30, 20, [3, 4, 25, 15]);
        let outline = m.outline();
        assert_eq!(outline.len(), 2 * (22 + 11));
        let corners = simplify(&outline, 0.5);
        let mut sorted = corners.clone();
        sorted.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(sorted, vec![[3.0, 4.0], [3.0, 15.0], [25.0, 4.0], [25.0, 15.0]]);
        assert!((signed_area(&corners).abs() - 22.0 * 11.0).abs() < 1e-9);
    }

    #[test]
    fn a_tilted_square_outline_stays_within_the_tolerance() {
        let (c, half) = (30.0f64, 15.0f64);
        let a = 0.3f64;
        let inside = |x: usize, y: usize| {
            let (dx, dy) = (x as f64 - c, y as f64 - c);
            let (u, v) = (a.cos() * dx + a.sin() * dy, -a.sin() * dx + a.cos() * dy);
            u.abs() <= half && v.abs() <= half
        };
        let m = Mask::from_fn(60, 60, inside);
        let poly = simplify(&m.outline(), 1.5);
        assert!(poly.len() >= 4 && poly.len() <= 8, "{} vertices", poly.len());
        assert!((signed_area(&poly).abs() - 4.0 * half * half).abs() < 0.08 * 4.0 * half * half);
    }
}
