//! FAST-9 corners (Rosten & Drummond 2006) with 3x3 non-maximum
//! suppression, an adaptive threshold, and bucketing that keeps the
//! strongest corners of each image cell (FOVIS: 80 x 80 px, 25 per bucket).
//!
//! A pixel is a corner when 9 contiguous pixels of the 16 on a radius-3
//! circle are all brighter than centre + t or all darker than centre - t.
//! Score: the summed excess over the threshold of the winning side.

use super::image::Gray;

/// The radius-3 Bresenham circle, clockwise from the top.
const CIRCLE: [(isize, isize); 16] = [
    (0, -3),
    (1, -3),
    (2, -2),
    (3, -1),
    (3, 0),
    (3, 1),
    (2, 2),
    (1, 3),
    (0, 3),
    (-1, 3),
    (-2, 2),
    (-3, 1),
    (-3, 0),
    (-3, -1),
    (-2, -2),
    (-1, -3),
];

/// A detected corner in its level's pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Column, pixels.
    pub x: u16,
    /// Row, pixels.
    pub y: u16,
    /// Corner strength.
    pub score: u16,
}

/// Whether a 16-bit circular mask has a run of at least 9 set bits.
#[inline(always)]
fn has_run_of_nine(mask: u16) -> bool {
    let m = mask as u32 | ((mask as u32) << 16);
    let mut r = m;
    for s in 1..9 {
        r &= m >> s;
    }
    r != 0
}

/// Detects FAST-9 corners of `img` at least `border` pixels from the edge,
/// keeps local maxima of the score (3x3), and appends them to `out`.
/// `scores` is scratch space (resized to the image).
pub fn detect_into(
    img: &Gray,
    threshold: u8,
    border: usize,
    scores: &mut Vec<u16>,
    out: &mut Vec<Corner>,
) {
    let (w, h) = (img.width, img.height);
    let border = border.max(3);
    scores.clear();
    scores.resize(w * h, 0);
    if w <= 2 * border || h <= 2 * border {
        return;
    }
    let n = w - 2 * border;
    let start = out.len();
    // Row buffers: thresholds and the 16-bit bright/dark masks of every
    // pixel, built one circle position at a time so the loops vectorise.
    let mut hi = [0u8; MAX_ROW];
    let mut lo = [0u8; MAX_ROW];
    // Bright/dark bits of circle positions 0-7 and 8-15 as bytes: 16 lanes
    // per SSE2 operation instead of 8.
    let mut masks = [[0u8; MAX_ROW]; 4];
    let mut candidate = [0u8; MAX_ROW];
    assert!(n <= MAX_ROW, "image rows wider than {MAX_ROW} pixels");
    let (hi, lo, candidate) = (&mut hi[..n], &mut lo[..n], &mut candidate[..n]);
    let d = &img.data;
    for y in border..h - border {
        let centre = &d[y * w + border..y * w + border + n];
        for ((h_, l_), &c) in hi.iter_mut().zip(lo.iter_mut()).zip(centre) {
            *h_ = c.saturating_add(threshold);
            *l_ = c.saturating_sub(threshold);
        }
        let [b_lo, b_hi, d_lo, d_hi] = &mut masks;
        // Eight circle positions per pass (one mask byte): each mask row is
        // written once per row instead of once per position.
        let start = |i: usize| {
            let (dx, dy) = CIRCLE[i];
            ((y as isize + dy) as usize) * w + (border as isize + dx) as usize
        };
        for half in 0..2 {
            let i0 = 8 * half;
            let src: [&[u8]; 8] = std::array::from_fn(|j| {
                let s0 = start(i0 + j);
                &d[s0..s0 + n]
            });
            let (bm, dm) = if half == 0 {
                (&mut b_lo[..n], &mut d_lo[..n])
            } else {
                (&mut b_hi[..n], &mut d_hi[..n])
            };
            for x in 0..n {
                let (h_, l_) = (hi[x], lo[x]);
                let (mut b, mut k) = (0u8, 0u8);
                for (j, row) in src.iter().enumerate() {
                    let v = row[x];
                    b |= ((v > h_) as u8).wrapping_neg() & (1 << j);
                    k |= ((v < l_) as u8).wrapping_neg() & (1 << j);
                }
                bm[x] = b;
                dm[x] = k;
            }
        }
        // Necessary for a 9-arc: one of positions {0, 8} and one of {4, 12}
        // (bit 0 and 4 of either byte). Vectorised pre-filter.
        for ((((c, &bl), &bh), &dl), &dh) in candidate
            .iter_mut()
            .zip(&b_lo[..n])
            .zip(&b_hi[..n])
            .zip(&d_lo[..n])
            .zip(&d_hi[..n])
        {
            let b = bl | bh;
            let k = dl | dh;
            *c = (((b & 0x01) != 0) & ((b & 0x10) != 0)) as u8
                | (((k & 0x01) != 0) & ((k & 0x10) != 0)) as u8;
        }
        let score_row = &mut scores[y * w + border..y * w + border + n];
        // Skip runs of non-candidates eight at a time.
        let mut x = 0;
        while x < n {
            if x + 8 <= n
                && u64::from_ne_bytes(candidate[x..x + 8].try_into().expect("8 bytes")) == 0
            {
                x += 8;
                continue;
            }
            let here = x;
            x += 1;
            if candidate[here] == 0 {
                continue;
            }
            let x = here;
            let bm = b_lo[x] as u16 | (b_hi[x] as u16) << 8;
            let dm = d_lo[x] as u16 | (d_hi[x] as u16) << 8;
            let mask = if has_run_of_nine(bm) {
                bm
            } else if has_run_of_nine(dm) {
                dm
            } else {
                continue;
            };
            // Score: summed excess over the threshold on the winning side.
            let c = centre[x] as i32;
            let t = threshold as i32;
            let mut score = 0i32;
            for (i, &(dx, dy)) in CIRCLE.iter().enumerate() {
                if mask & (1 << i) != 0 {
                    let v = d
                        [((y as isize + dy) as usize) * w + (border + x).wrapping_add_signed(dx)]
                        as i32;
                    score += (v - c).abs() - t;
                }
            }
            let s = (score.max(0) as u32 + 1).min(u16::MAX as u32) as u16;
            score_row[x] = s;
            out.push(Corner {
                x: (border + x) as u16,
                y: y as u16,
                score: s,
            });
        }
    }
    // Non-maximum suppression over the scored pixels only: strict maximum
    // over earlier neighbours, >= over later ones, so plateaus keep one.
    let mut kept = start;
    for i in start..out.len() {
        let c = out[i];
        let k = c.y as usize * w + c.x as usize;
        let s = c.score;
        let before = [k - w - 1, k - w, k - w + 1, k - 1];
        let after = [k + 1, k + w - 1, k + w, k + w + 1];
        if before.iter().all(|&j| s > scores[j]) && after.iter().all(|&j| s >= scores[j]) {
            out[kept] = c;
            kept += 1;
        }
    }
    out.truncate(kept);
}

/// Widest image row the detector handles (stack buffers), pixels.
const MAX_ROW: usize = 2048;

/// Keeps the `per_bucket` strongest corners of each `bucket_px` square cell,
/// in bucket order (row-major), strongest first within a bucket, ties by
/// position. A counting sort scatters the corners into buckets (`scratch`
/// and `counts` are reused buffers), then each bucket keeps its best with a
/// partial selection and sorts only those.
pub fn bucket(
    corners: &mut Vec<Corner>,
    scratch: &mut Vec<Corner>,
    counts: &mut Vec<u32>,
    width: usize,
    height: usize,
    bucket_px: usize,
    per_bucket: usize,
) {
    let cols = width.div_ceil(bucket_px);
    let rows = height.div_ceil(bucket_px);
    let bucket_of = |c: &Corner| {
        (c.y as usize / bucket_px).min(rows - 1) * cols + (c.x as usize / bucket_px).min(cols - 1)
    };
    counts.clear();
    counts.resize(cols * rows + 1, 0);
    for c in corners.iter() {
        counts[bucket_of(c) + 1] += 1;
    }
    for i in 1..counts.len() {
        counts[i] += counts[i - 1];
    }
    scratch.clear();
    scratch.resize(
        corners.len(),
        Corner {
            x: 0,
            y: 0,
            score: 0,
        },
    );
    // Scatter: counts[b] starts at bucket b's first slot and advances to its
    // end, which is where bucket b + 1 starts.
    for c in corners.iter() {
        let b = bucket_of(c);
        scratch[counts[b] as usize] = *c;
        counts[b] += 1;
    }
    let order = |a: &Corner, b: &Corner| b.score.cmp(&a.score).then((a.y, a.x).cmp(&(b.y, b.x)));
    corners.clear();
    let mut start = 0usize;
    for &end in &counts[..cols * rows] {
        let end = end as usize;
        let slice = &mut scratch[start..end];
        if slice.len() > per_bucket {
            slice.select_nth_unstable_by(per_bucket - 1, order);
        }
        let kept = slice.len().min(per_bucket);
        slice[..kept].sort_unstable_by(order);
        corners.extend_from_slice(&slice[..kept]);
        start = end;
    }
}

/// Adjusts a FAST threshold toward a target corner count (FOVIS-style
/// proportional step, bounded to `[min, max]`).
pub fn adapt_threshold(threshold: u8, found: usize, target: usize, min: u8, max: u8) -> u8 {
    let ratio = found as f32 / target.max(1) as f32;
    let next = if ratio > 1.2 {
        threshold as f32 * (1.0 + (0.25 * (ratio - 1.0)).min(0.3)) + 1.0
    } else if ratio < 0.8 {
        threshold as f32 * (1.0 - (0.25 * (1.0 - ratio)).min(0.3)) - 1.0
    } else {
        threshold as f32
    };
    next.round().clamp(min as f32, max as f32) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dark image with bright squares: their corners are FAST corners.
    fn squares() -> Gray {
        let mut g = Gray::new(64, 48);
        g.data.fill(40);
        for (x0, y0) in [(10usize, 10usize), (36, 20)] {
            for y in y0..y0 + 12 {
                for x in x0..x0 + 12 {
                    g.data[y * 64 + x] = 200;
                }
            }
        }
        g
    }

    #[test]
    fn finds_the_corners_of_synthetic_squares() {
        let g = squares();
        let (mut scores, mut out) = (Vec::new(), Vec::new());
        detect_into(&g, 30, 3, &mut scores, &mut out);
        // Each square has 4 corners; every detection is within 2 px of one.
        let truth = [
            (10, 10),
            (21, 10),
            (10, 21),
            (21, 21),
            (36, 20),
            (47, 20),
            (36, 31),
            (47, 31),
        ];
        for &(tx, ty) in &truth {
            assert!(
                out.iter()
                    .any(|c| (c.x as i32 - tx).abs() <= 2 && (c.y as i32 - ty).abs() <= 2),
                "corner ({tx}, {ty}) in {out:?}"
            );
        }
        for c in &out {
            assert!(
                truth
                    .iter()
                    .any(|&(tx, ty)| (c.x as i32 - tx).abs() <= 2 && (c.y as i32 - ty).abs() <= 2),
                "spurious {c:?}"
            );
        }
        // Edges and flat areas are not corners.
        assert!(out.len() <= 16, "{}", out.len());
    }

    #[test]
    fn flat_image_and_high_threshold_give_nothing() {
        let g = squares();
        let (mut scores, mut out) = (Vec::new(), Vec::new());
        detect_into(&g, 200, 3, &mut scores, &mut out);
        assert!(out.is_empty());
        let flat = Gray::new(32, 32);
        detect_into(&flat, 5, 3, &mut scores, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn run_of_nine_wraps_around() {
        assert!(has_run_of_nine(0b1111_0000_0001_1111));
        assert!(!has_run_of_nine(0b0111_0000_0001_1111));
        assert!(has_run_of_nine(0x01FF));
    }

    #[test]
    fn bucketing_keeps_the_strongest_per_cell() {
        let mut c: Vec<Corner> = (0..50)
            .map(|i| Corner {
                x: (i % 10) as u16,
                y: 0,
                score: i as u16,
            })
            .collect();
        c.push(Corner {
            x: 90,
            y: 5,
            score: 1,
        });
        let (mut scratch, mut counts) = (Vec::new(), Vec::new());
        bucket(&mut c, &mut scratch, &mut counts, 160, 80, 80, 3);
        assert_eq!(c.len(), 4);
        assert_eq!(
            c.iter().map(|k| k.score).collect::<Vec<_>>(),
            [49, 48, 47, 1]
        );
    }

    #[test]
    fn threshold_adapts_toward_the_target() {
        assert!(adapt_threshold(20, 3000, 1000, 5, 80) > 20);
        assert!(adapt_threshold(20, 100, 1000, 5, 80) < 20);
        assert_eq!(adapt_threshold(20, 1000, 1000, 5, 80), 20);
        assert_eq!(adapt_threshold(6, 0, 1000, 5, 80), 5);
    }
}
