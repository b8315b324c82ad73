//! Inlier detection without a motion model (Howard, IROS 2008): two matches
//! are consistent when the distance between their 3D points is the same in
//! both frames (a rigid motion preserves it); the inliers are a maximal
//! clique of the consistency graph, found greedily.
//!
//! The graph is a bit matrix (one `u64` word per 64 matches and row),
//! rebuilt in place every frame.

use nalgebra::Vector3;

use crate::vision::bits::pack_flags;

/// The consistency graph and the greedy clique search.
#[derive(Debug, Clone, Default)]
pub struct CliqueFinder {
    words: usize,
    adjacency: Vec<u64>,
    degree: Vec<u32>,
    candidates: Vec<u64>,
    /// Points of both frames, single precision, one vector per coordinate
    /// (a.x, a.y, a.z, b.x, b.y, b.z) so the pair loop vectorises.
    soa: [Vec<f32>; 6],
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
            soa: std::array::from_fn(|_| Vec::with_capacity(max_matches)),
            flags: Vec::with_capacity(words * 64),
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
        self.find_pairs(a.iter().zip(b), threshold_m, out);
    }

    /// As [`Self::find`], for matches given as pairs of points (reference,
    /// current), read once into the finder's own single-precision buffers.
    pub fn find_pairs<'a>(
        &mut self,
        pairs: impl Iterator<Item = (&'a Vector3<f64>, &'a Vector3<f64>)>,
        threshold_m: f64,
        out: &mut Vec<usize>,
    ) {
        out.clear();
        for axis in self.soa.iter_mut() {
            axis.clear();
        }
        for (p, q) in pairs {
            for (axis, v) in self.soa.iter_mut().zip([p.x, p.y, p.z, q.x, q.y, q.z]) {
                axis.push(v as f32);
            }
        }
        let n = self.soa[0].len();
        if n == 0 {
            return;
        }
        self.words = n.div_ceil(64);
        let words = self.words;
        self.adjacency.clear();
        self.adjacency.resize(n * words, 0);
        // Every degree is written below.
        self.degree.resize(n, 0);
        // Pairwise distances in single precision, structure of arrays: for
        // each match, a vectorised pass over the later ones gives a row of
        // 0/1 flags, packed into the adjacency bits. That is the upper
        // triangle; 64 x 64 bit-block transposes mirror it.
        let t2 = (threshold_m * threshold_m) as f32;
        self.flags.clear();
        self.flags.resize(words * 64, 0);
        let [ax, ay, az, bx, by, bz] = &self.soa;
        for i in 0..n {
            let (pax, pay, paz, pbx, pby, pbz) = (ax[i], ay[i], az[i], bx[i], by[i], bz[i]);
            let rest = i + 1..n;
            let rows = ax[rest.clone()]
                .iter()
                .zip(&ay[rest.clone()])
                .zip(&az[rest.clone()])
                .zip(&bx[rest.clone()])
                .zip(&by[rest.clone()])
                .zip(&bz[rest.clone()]);
            for (f, (((((&qax, &qay), &qaz), &qbx), &qby), &qbz)) in
                self.flags[rest].iter_mut().zip(rows)
            {
                let (dx, dy, dz) = (qax - pax, qay - pay, qaz - paz);
                let (ex, ey, ez) = (qbx - pbx, qby - pby, qbz - pbz);
                let a2 = dx * dx + dy * dy + dz * dz;
                let b2 = ex * ex + ey * ey + ez * ez;
                // |da - db| < t  <=>  da^2 + db^2 - t^2 < 2 da db: one
                // square root instead of two.
                *f = (a2 + b2 - t2 < 2.0 * (a2 * b2).sqrt()) as u8;
            }
            // Flags at and before i are stale from earlier rows but for i:
            // every earlier one was cleared by its own row.
            self.flags[i] = 0;
            for w in i / 64..words {
                self.adjacency[i * words + w] = pack_flags(&self.flags[w * 64..(w + 1) * 64]);
            }
        }
        // Mirror: block (J, I) |= transpose(block (I, J)) for I <= J.
        let mut block = [0u64; 64];
        for bi in 0..words {
            for bj in bi..words {
                for (r, row) in block.iter_mut().enumerate() {
                    let i = bi * 64 + r;
                    *row = if i < n {
                        self.adjacency[i * words + bj]
                    } else {
                        0
                    };
                }
                transpose64(&mut block);
                for (r, &row) in block.iter().enumerate() {
                    let j = bj * 64 + r;
                    if j < n {
                        self.adjacency[j * words + bi] |= row;
                    }
                }
            }
        }
        for i in 0..n {
            self.degree[i] = self.adjacency[i * words..(i + 1) * words]
                .iter()
                .map(|w| w.count_ones())
                .sum();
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

/// Transposes a 64 x 64 bit matrix in place: bit c of row r goes to bit r
/// of row c (recursive block swaps, Warren's Hacker's Delight 7-3, with
/// the least significant bit as column 0).
fn transpose64(a: &mut [u64; 64]) {
    let mut j = 32;
    let mut m = 0x0000_0000_FFFF_FFFFu64;
    while j != 0 {
        for k in 0..64 {
            if k & j == 0 {
                let t = ((a[k] >> j) ^ a[k + j]) & m;
                a[k] ^= t << j;
                a[k + j] ^= t;
            }
        }
        j >>= 1;
        m ^= m << j;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point3};

    #[test]
    fn bit_transpose_moves_every_bit() {
        let mut a = [0u64; 64];
        for (r, row) in a.iter_mut().enumerate() {
            *row = (r as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        }
        let before = a;
        transpose64(&mut a);
        for (r, &row) in before.iter().enumerate() {
            for (c, &col) in a.iter().enumerate() {
                assert_eq!((col >> r) & 1, (row >> c) & 1, "r {r} c {c}");
            }
        }
    }

    #[test]
    fn graph_and_clique_match_a_direct_computation() {
        // 150 matches (three words, a partial one): a rigid set and noise.
        let motion = Isometry3::new(Vector3::new(0.1, 0.0, -0.1), Vector3::new(0.0, 0.2, 0.05));
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for i in 0..150 {
            let f = i as f64;
            let p = Vector3::new(
                (f * 0.77).sin() * 2.0,
                (f * 0.31).cos(),
                1.0 + (f * 0.17) % 3.0,
            );
            let q = (motion * Point3::from(p)).coords;
            let noise = if i % 3 == 0 {
                0.2 * (f * 1.3).sin()
            } else {
                0.01 * (f * 2.9).cos()
            };
            a.push(p);
            b.push(q + Vector3::new(noise, -noise, 0.5 * noise));
        }
        let t = 0.05f32;
        let consistent = |i: usize, j: usize| {
            let d = |u: &Vector3<f64>, v: &Vector3<f64>| (u.cast::<f32>() - v.cast::<f32>()).norm();
            i != j && (d(&a[i], &a[j]) - d(&b[i], &b[j])).abs() < t
        };
        let n = a.len();
        let degree: Vec<usize> = (0..n)
            .map(|i| (0..n).filter(|&j| consistent(i, j)).count())
            .collect();
        // The same greedy growth on the directly computed graph.
        let seed = (0..n)
            .max_by_key(|&i| (degree[i], std::cmp::Reverse(i)))
            .expect("matches");
        let mut expected = vec![seed];
        let mut candidates: Vec<usize> = (0..n).filter(|&j| consistent(seed, j)).collect();
        while let Some(&j) = candidates
            .iter()
            .fold(None, |best: Option<&usize>, j| match best {
                Some(b) if degree[*j] <= degree[*b] => Some(b),
                _ => Some(j),
            })
        {
            expected.push(j);
            candidates.retain(|&k| k != j && consistent(j, k));
        }
        let mut finder = CliqueFinder::default();
        let mut clique = Vec::new();
        finder.find(&a, &b, t as f64, &mut clique);
        let found: Vec<usize> = finder.degree.iter().map(|&d| d as usize).collect();
        assert_eq!(found, degree, "degrees");
        assert_eq!(clique, expected);
        assert!(clique.len() >= 90, "{} members", clique.len());
    }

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
