//! The correspondence graph: verified matches of image pairs joined into tracks by union-find
//! over `(image, point)` nodes, where keypoints at one position of one image (SIFT's extra
//! orientations) are one point; a track seen at two points of one image is ambiguous and dropped.

/// Verified matches of one image pair: `(keypoint in a, keypoint in b)`.
#[derive(Clone, Debug, PartialEq)]
pub struct PairMatches {
    /// First image.
    pub a: usize,
    /// Second image.
    pub b: usize,
    /// Inlier correspondences.
    pub matches: Vec<(u32, u32)>,
}

/// Disjoint sets with path halving and union by size.
struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), size: vec![1; n] }
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
    }
}

/// What [`build_tracks`] kept and dropped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GraphTracks {
    /// Per track, its `(image, keypoint)` observations by increasing image.
    pub tracks: Vec<Vec<(u32, u32)>>,
    /// Connected components dropped for holding two keypoints of one image.
    pub ambiguous: usize,
}

/// Per keypoint of one image at `positions` (pixels), the first keypoint at exactly the same
/// position: SIFT describes a keypoint once per dominant orientation, and those are one point.
pub fn same_position(positions: &[(f32, f32)]) -> Vec<u32> {
    let mut order: Vec<u32> = (0..positions.len() as u32).collect();
    let key = |i: u32| (positions[i as usize].0.to_bits(), positions[i as usize].1.to_bits(), i);
    order.sort_unstable_by_key(|&i| key(i));
    let mut first = (0..positions.len() as u32).collect::<Vec<u32>>();
    for w in order.windows(2) {
        if positions[w[0] as usize] == positions[w[1] as usize] {
            first[w[1] as usize] = first[w[0] as usize];
        }
    }
    first
}

/// Tracks of the correspondence graph over images whose keypoint `k` of image `i` is the point
/// `point_of[i][k]` (a keypoint index, see [`same_position`]), in the order of their smallest
/// node (image-major); each observation names the point's keypoint. Deterministic for a given
/// input.
pub fn build_tracks(point_of: &[Vec<u32>], pairs: &[PairMatches]) -> GraphTracks {
    let mut offset = Vec::with_capacity(point_of.len() + 1);
    offset.push(0usize);
    for p in point_of {
        offset.push(offset.last().expect("starts with 0") + p.len());
    }
    let mut sets = UnionFind::new(offset[point_of.len()]);
    let mut linked = vec![false; offset[point_of.len()]];
    for p in pairs {
        for &(ka, kb) in &p.matches {
            let na = offset[p.a] + point_of[p.a][ka as usize] as usize;
            let nb = offset[p.b] + point_of[p.b][kb as usize] as usize;
            linked[na] = true;
            linked[nb] = true;
            sets.union(na as u32, nb as u32);
        }
    }
    let mut track_of_root = vec![u32::MAX; linked.len()];
    let mut tracks: Vec<Vec<(u32, u32)>> = Vec::new();
    for image in 0..point_of.len() {
        let nodes = offset[image]..offset[image + 1];
        for node in nodes.filter(|&n| linked[n]) {
            let root = sets.find(node as u32) as usize;
            if track_of_root[root] == u32::MAX {
                track_of_root[root] = tracks.len() as u32;
                tracks.push(Vec::new());
            }
            tracks[track_of_root[root] as usize].push((image as u32, (node - offset[image]) as u32));
        }
    }
    // Nodes were visited image by image, so each track is sorted by image already.
    let before = tracks.len();
    tracks.retain(|t| t.windows(2).all(|w| w[0].0 != w[1].0));
    GraphTracks { ambiguous: before - tracks.len(), tracks }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_chain_into_tracks_and_conflicts_are_dropped() {
        // 0:0-1:0-2:0 is one track; 0:1-1:1 another; 0:2-1:2 and 1:2-0:3 put two keypoints of
        // image 0 in one component, which is dropped.
        let pairs = vec![
            PairMatches { a: 0, b: 1, matches: vec![(0, 0), (1, 1), (2, 2), (3, 2)] },
            PairMatches { a: 1, b: 2, matches: vec![(0, 0)] },
        ];
        let g = build_tracks(&distinct(&[4, 3, 1]), &pairs);
        assert_eq!(g.tracks, vec![vec![(0, 0), (1, 0), (2, 0)], vec![(0, 1), (1, 1)]]);
        assert_eq!(g.ambiguous, 1);
    }

    #[test]
    fn a_closed_loop_is_one_track() {
        let pairs = vec![
            PairMatches { a: 0, b: 1, matches: vec![(5, 1)] },
            PairMatches { a: 1, b: 2, matches: vec![(1, 2)] },
            PairMatches { a: 0, b: 2, matches: vec![(5, 2)] },
        ];
        let g = build_tracks(&distinct(&[6, 2, 3]), &pairs);
        assert_eq!(g.tracks, vec![vec![(0, 5), (1, 1), (2, 2)]]);
        assert!(build_tracks(&distinct(&[3, 3]), &[]).tracks.is_empty());
    }

    #[test]
    fn keypoints_at_one_position_join_one_track() {
        // Keypoints 0 and 2 of image 1 are one point (two orientations): 0:0-1:0 and 1:2-2:1
        // chain through it, and the track names keypoint 0.
        let point_of = vec![vec![0, 1], same_position(&[(3.5, 4.0), (9.0, 1.0), (3.5, 4.0)]), vec![0, 1]];
        assert_eq!(point_of[1], vec![0, 1, 0]);
        let pairs = vec![
            PairMatches { a: 0, b: 1, matches: vec![(0, 0), (1, 1)] },
            PairMatches { a: 1, b: 2, matches: vec![(2, 1)] },
        ];
        let g = build_tracks(&point_of, &pairs);
        assert_eq!(g.tracks, vec![vec![(0, 0), (1, 0), (2, 1)], vec![(0, 1), (1, 1)]]);
        assert_eq!(g.ambiguous, 0);
    }

    /// Images of `n[i]` keypoints at distinct positions.
    fn distinct(n: &[u32]) -> Vec<Vec<u32>> {
        n.iter().map(|&k| (0..k).collect()).collect()
    }
}
