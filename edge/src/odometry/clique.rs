//! Inlier detection without a motion model (Howard, IROS 2008): two matches
//! are consistent when the distance between their 3D points is the same in
//! both frames (a rigid motion preserves it); the inliers are a maximal
//! clique of the consistency graph, found greedily.
//!
//! The graph is a bit matrix (one `u64` word per 64 matches and row),
//! rebuilt in place every frame.

use nalgebra::Vector3;

/// The consistency graph and the greedy clique search.
#[derive(Debug, Clone, Default)]
pub struct CliqueFinder {
    words: usize,
    adjacency: Vec<u64>,
    degree: Vec<u32>,
    candidates: Vec<u64>,
    /// Points of both frames, single precision, one row per match.
    soa: Vec<[f32; 6]>,
    /// Consistency of one row's pairs.
    flags: Vec<u8>,
}

impl CliqueFinder {
    /// A finder with room for `max_matches` matches (no allocation up to it).
    pub fn with_capacity(max_matches: usize) -> CliqueFinder {
        let words = max_matches.div_ceil(64);
        CliqueFinder {
            words,
            adjacency: Vec::with_capacity(max_matches * words),
            degree: Vec::with_capacity(max_matches),
            candidates: Vec::with_capacity(words),
            soa: Vec::with_capacity(max_matches),
            flags: Vec::with_capacity(max_matches),
        }
    }

    /// Finds a maximal clique of matches `(a[i], b[i])` whose pairwise
    /// distances agree within `threshold_m`; writes member indices to `out`.
    pub fn find(
        &mut self,
        a: &[Vector3<f64>],
        b: &[Vector3<f64>],
        threshold_m: f64,
        out: &mut Vec<usize>,
    ) {
        out.clear();
        let n = a.len();
        if n == 0 {
            return;
        }
        self.words = n.div_ceil(64);
        let words = self.words;
        self.adjacency.clear();
        self.adjacency.resize(n * words, 0);
        self.degree.clear();
        self.degree.resize(n, 0);
        // Pairwise distances in single precision, structure of arrays: the
        // inner loop vectorises (sqrtps); bits are set from a flag row.
        self.soa.clear();
        for (p, q) in a.iter().zip(b) {
            self.soa.push([
                p.x as f32, p.y as f32, p.z as f32, q.x as f32, q.y as f32, q.z as f32,
            ]);
        }
        let t = threshold_m as f32;
        self.flags.clear();
        self.flags.resize(n, 0);
        for i in 0..n {
            let pi = self.soa[i];
            let rest = &self.soa[i + 1..];
            let flags = &mut self.flags[i + 1..];
            for (f, pj) in flags.iter_mut().zip(rest) {
                let (dx, dy, dz) = (pj[0] - pi[0], pj[1] - pi[1], pj[2] - pi[2]);
                let (ex, ey, ez) = (pj[3] - pi[3], pj[4] - pi[4], pj[5] - pi[5]);
                let da = (dx * dx + dy * dy + dz * dz).sqrt();
                let db = (ex * ex + ey * ey + ez * ez).sqrt();
                *f = ((da - db).abs() < t) as u8;
            }
            for j in i + 1..n {
                if self.flags[j] != 0 {
                    self.adjacency[i * words + j / 64] |= 1 << (j % 64);
                    self.adjacency[j * words + i / 64] |= 1 << (i % 64);
                    self.degree[i] += 1;
                    self.degree[j] += 1;
                }
            }
        }
        // Seed: the best-connected match.
        let Some(seed) = (0..n).max_by_key(|&i| (self.degree[i], std::cmp::Reverse(i))) else {
            return;
        };
        if self.degree[seed] == 0 {
            return;
        }
        out.push(seed);
        self.candidates.clear();
        self.candidates
            .extend_from_slice(&self.adjacency[seed * words..(seed + 1) * words]);
        // Grow: add the candidate of highest degree consistent with all members.
        loop {
            let mut best: Option<usize> = None;
            for (w, &bits) in self.candidates.iter().enumerate() {
                let mut bits = bits;
                while bits != 0 {
                    let j = w * 64 + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if best.is_none_or(|b| self.degree[j] > self.degree[b]) {
                        best = Some(j);
                    }
                }
            }
            let Some(j) = best else { break };
            out.push(j);
            for w in 0..words {
                self.candidates[w] &= self.adjacency[j * words + w];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point3};

    #[test]
    fn finds_the_planted_inliers_among_outliers() {
        let motion = Isometry3::new(
            Vector3::new(0.1, -0.05, 0.2),
            Vector3::new(0.05, 0.1, -0.02),
        );
        let mut a = Vec::new();
        let mut b = Vec::new();
        for i in 0..60 {
            let f = i as f64;
            let p = Vector3::new(
                (f * 0.37).sin() * 2.0,
                (f * 0.91).cos(),
                1.0 + (f * 0.13) % 3.0,
            );
            a.push(p);
            b.push((motion * Point3::from(p)).coords);
        }
        // 25 outliers: random displacements far over the threshold.
        for i in 0..25 {
            let f = i as f64;
            let p = Vector3::new(
                (f * 1.7).cos() * 2.0,
                (f * 0.5).sin(),
                2.0 + (f * 0.7) % 2.0,
            );
            a.push(p);
            b.push(p + Vector3::new(0.5 + (f * 0.3) % 0.7, -0.4, 0.6 * (f * 2.1).sin()));
        }
        let mut finder = CliqueFinder::default();
        let mut clique = Vec::new();
        finder.find(&a, &b, 0.05, &mut clique);
        let inliers = clique.iter().filter(|&&i| i < 60).count();
        let outliers = clique.len() - inliers;
        assert!(inliers >= 58, "found {inliers} of 60 inliers");
        assert!(outliers <= 1, "{outliers} outliers in the clique");
    }
}
