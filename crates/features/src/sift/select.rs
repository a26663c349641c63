//! Capping a keypoint set spread over the image: the image is cut into a grid of cells, each
//! keypoint ranked among those of its cell by response, and keypoints kept in order of that
//! rank (every cell's strongest first, then every cell's second, …), ties by response. A
//! textured half of the photo thus cannot take the whole budget, and within each cell the
//! strongest survive.

use crate::Keypoint;

/// Grid cells aimed for per kept keypoint (about 8 keypoints per cell at the cap).
const KEYPOINTS_PER_CELL: usize = 8;

/// Indices (increasing) of at most `max` of `keypoints` in a `width` × `height` image, spread
/// over the image as the module says. All of them when there are no more than `max`.
pub fn spread_strongest(keypoints: &[Keypoint], max: usize, width: usize, height: usize) -> Vec<usize> {
    if keypoints.len() <= max {
        return (0..keypoints.len()).collect();
    }
    // Square cells, about max / KEYPOINTS_PER_CELL of them over the image.
    let cells_wanted = (max / KEYPOINTS_PER_CELL).max(1) as f64;
    let side = ((width as f64 * height as f64) / cells_wanted).sqrt().max(1.0);
    let cols = ((width as f64 / side).ceil() as usize).max(1);
    let rows = ((height as f64 / side).ceil() as usize).max(1);
    let cell_of = |k: &Keypoint| {
        let cx = ((k.x.max(0.0) as f64 / side) as usize).min(cols - 1);
        let cy = ((k.y.max(0.0) as f64 / side) as usize).min(rows - 1);
        cy * cols + cx
    };
    let mut by_cell: Vec<usize> = (0..keypoints.len()).collect();
    let cell: Vec<usize> = keypoints.iter().map(cell_of).collect();
    by_cell.sort_by(|&a, &b| {
        cell[a].cmp(&cell[b]).then(keypoints[b].response.total_cmp(&keypoints[a].response)).then(a.cmp(&b))
    });
    let mut rank = vec![0u32; keypoints.len()];
    for (pos, &i) in by_cell.iter().enumerate() {
        if pos > 0 && cell[by_cell[pos - 1]] == cell[i] {
            rank[i] = rank[by_cell[pos - 1]] + 1;
        }
    }
    let mut order: Vec<usize> = (0..keypoints.len()).collect();
    order.sort_by(|&a, &b| {
        rank[a].cmp(&rank[b]).then(keypoints[b].response.total_cmp(&keypoints[a].response)).then(a.cmp(&b))
    });
    order.truncate(max);
    order.sort_unstable();
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kp(x: f32, y: f32, response: f32) -> Keypoint {
        Keypoint { x, y, size: 2.0, angle: 0.0, response, octave: 0 }
    }

    #[test]
    fn cap_spreads_over_the_image_and_keeps_each_cells_strongest() {
        // 640 x 480: a dense strong cluster in the top-left 100 x 100 px, and a weak keypoint
        // on a 20 px lattice everywhere else.
        let mut kps = Vec::new();
        for i in 0..2000 {
            kps.push(kp((i % 50) as f32 * 2.0, (i / 50) as f32 * 2.5, 0.5 + (i % 7) as f32 * 0.01));
        }
        for y in (0..480).step_by(20) {
            for x in (0..640).step_by(20) {
                if x >= 100 || y >= 100 {
                    kps.push(kp(x as f32 + 3.0, y as f32 + 3.0, 0.01 + ((x + y) % 11) as f32 * 1e-4));
                }
            }
        }
        let max = 800;
        let kept = spread_strongest(&kps, max, 640, 480);
        assert_eq!(kept.len(), max);
        assert!(kept.windows(2).all(|w| w[0] < w[1]), "increasing indices");
        // By response alone every kept keypoint would be in the cluster; spread, every weak
        // lattice keypoint of a cell without cluster points (fewer than a cell's share) is kept.
        let side = ((640.0f64 * 480.0) / (max / KEYPOINTS_PER_CELL) as f64).sqrt();
        let cell = |k: &Keypoint| ((k.x as f64 / side) as usize, (k.y as f64 / side) as usize);
        let cluster_cell = |k: &Keypoint| {
            cell(k).0 <= cell(&kp(99.0, 0.0, 0.0)).0 && cell(k).1 <= cell(&kp(0.0, 99.0, 0.0)).1
        };
        let far_weak: Vec<usize> =
            (0..kps.len()).filter(|&i| kps[i].response < 0.1 && !cluster_cell(&kps[i])).collect();
        assert!(far_weak.len() > 600);
        assert!(far_weak.iter().all(|i| kept.contains(i)));
        // The cluster fills the rest with its strongest: no dropped cluster keypoint is
        // stronger than a kept one of the same cell.
        for (i, k) in kps.iter().enumerate().filter(|(i, _)| !kept.contains(i)) {
            let weakest_kept = kept
                .iter()
                .filter(|&&j| cell(&kps[j]) == cell(k))
                .map(|&j| kps[j].response)
                .fold(f32::INFINITY, f32::min);
            assert!(k.response <= weakest_kept, "dropped {i} ({}) over a weaker one", k.response);
        }
        assert_eq!(spread_strongest(&kps[..10], max, 640, 480), (0..10).collect::<Vec<_>>());
    }
}
