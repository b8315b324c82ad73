//! FAST-9 corners (Rosten & Drummond 2006) with 3x3 non-maximum
//! suppression, an adaptive threshold, and bucketing that keeps the
//! strongest corners of each image cell (FOVIS: 80 x 80 px, 25 per bucket).
//!
//! A pixel is a corner when 9 contiguous pixels of the 16 on a radius-3
//! circle are all brighter than centre + t or all darker than centre - t.
//! Score: the summed excess over the threshold of the winning side.

use super::bits::pack_flags;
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

/// Whether a 16-bit circular mask has a run of at least 9 set bits
/// (computed; [`RUN_OF_NINE`] holds the answers for every mask).
const fn run_of_nine(mask: u16) -> bool {
    let m = mask as u32 | ((mask as u32) << 16);
    let mut r = m;
    let mut s = 1;
    while s < 9 {
        r &= m >> s;
        s += 1;
    }
    r != 0
}

/// One bit per 16-bit mask: whether it has a circular run of 9 (8 KiB, in
/// the L1 cache; built at compile time).
static RUN_OF_NINE: [u64; 1024] = {
    let mut table = [0u64; 1024];
    let mut mask = 0usize;
    while mask < 1 << 16 {
        if run_of_nine(mask as u16) {
            table[mask >> 6] |= 1 << (mask & 63);
        }
        mask += 1;
    }
    table
};

/// Whether a 16-bit circular mask has a run of at least 9 set bits.
#[inline(always)]
fn has_run_of_nine(mask: u16) -> bool {
    (RUN_OF_NINE[mask as usize >> 6] >> (mask & 63)) & 1 != 0
}

/// Bright and dark bits of eight circle positions (one byte each) for the
/// pixels of a block: bit j of `bright[x]` says `rows[j][x] > hi[x]`.
#[inline(always)]
fn block_masks(rows: &[&[u8]; 8], hi: &[u8], lo: &[u8], bright: &mut [u8], dark: &mut [u8]) {
    if let (Ok(hi), Ok(lo), Ok(bright), Ok(dark)) = (
        <&[u8; BLOCK]>::try_from(hi),
        <&[u8; BLOCK]>::try_from(lo),
        <&mut [u8; BLOCK]>::try_from(&mut *bright),
        <&mut [u8; BLOCK]>::try_from(&mut *dark),
    ) {
        let rows: [&[u8; BLOCK]; 8] =
            std::array::from_fn(|j| rows[j][..BLOCK].try_into().expect("a full block"));
        block_masks_fixed(&rows, hi, lo, bright, dark);
        return;
    }
    let n = bright.len();
    for x in 0..n {
        let (h_, l_) = (hi[x], lo[x]);
        let (mut b, mut k) = (0u8, 0u8);
        for (j, row) in rows.iter().enumerate() {
            let v = row[x];
            b |= ((v > h_) as u8) << j;
            k |= ((v < l_) as u8) << j;
        }
        bright[x] = b;
        dark[x] = k;
    }
}

/// [`block_masks`] on a full block: fixed sizes, so it compiles to a few
/// vector instructions per circle position.
#[inline(always)]
fn block_masks_fixed(
    rows: &[&[u8; BLOCK]; 8],
    hi: &[u8; BLOCK],
    lo: &[u8; BLOCK],
    bright: &mut [u8; BLOCK],
    dark: &mut [u8; BLOCK],
) {
    let mut b = [0u8; BLOCK];
    let mut k = [0u8; BLOCK];
    for (j, row) in rows.iter().enumerate() {
        for x in 0..BLOCK {
            b[x] |= ((row[x] > hi[x]) as u8) << j;
            k[x] |= ((row[x] < lo[x]) as u8) << j;
        }
    }
    *bright = b;
    *dark = k;
}

/// Detects FAST-9 corners of `img` at least `border` pixels from the edge,
/// keeps local maxima of the score (3x3), and appends them to `out`.
/// `scores` is scratch space: all zero (as a new vector is, and as this
/// function leaves it), grown to the image if smaller.
///
/// Per row: a vectorised test of the four compass positions (a 9-arc holds
/// two neighbouring ones) marks the candidates; the full 16-position masks
/// are built, vectorised, only in 16-pixel blocks holding a candidate; a
/// table says which masks hold a 9-arc.
pub fn detect_into(
    img: &Gray,
    threshold: u8,
    border: usize,
    scores: &mut Vec<u16>,
    out: &mut Vec<Corner>,
) {
    let (w, h) = (img.width, img.height);
    let border = border.max(3);
    if scores.len() < w * h {
        scores.resize(w * h, 0);
    }
    debug_assert!(scores.iter().all(|&s| s == 0), "scores must come in zeroed");
    if w <= 2 * border || h <= 2 * border {
        return;
    }
    let n = w - 2 * border;
    let start = out.len();
    let mut hi = [0u8; MAX_ROW];
    let mut lo = [0u8; MAX_ROW];
    // Bright/dark bits of circle positions 0-7 and 8-15 as bytes.
    let mut masks = [[0u8; MAX_ROW]; 4];
    let mut candidate = [0u8; MAX_ROW];
    assert!(n <= MAX_ROW, "image rows wider than {MAX_ROW} pixels");
    let (hi, lo, candidate) = (&mut hi[..n], &mut lo[..n], &mut candidate[..n]);
    let d = &img.data;
    // Offsets of the circle from a pixel's index.
    let offsets: [isize; 16] = std::array::from_fn(|i| CIRCLE[i].1 * w as isize + CIRCLE[i].0);
    for y in border..h - border {
        let row0 = y * w + border;
        let centre = &d[row0..row0 + n];
        for ((h_, l_), &c) in hi.iter_mut().zip(lo.iter_mut()).zip(centre) {
            *h_ = c.saturating_add(threshold);
            *l_ = c.saturating_sub(threshold);
        }
        let circle_row = |i: usize| {
            let s0 = row0.wrapping_add_signed(offsets[i]);
            &d[s0..s0 + n]
        };
        // Candidates: one of positions {0, 8} and one of {4, 12} on the
        // same side.
        let (p0, p4, p8, p12) = (circle_row(0), circle_row(4), circle_row(8), circle_row(12));
        for x in 0..n {
            let (h_, l_) = (hi[x], lo[x]);
            let bright = ((p0[x] > h_) | (p8[x] > h_)) & ((p4[x] > h_) | (p12[x] > h_));
            let dark = ((p0[x] < l_) | (p8[x] < l_)) & ((p4[x] < l_) | (p12[x] < l_));
            candidate[x] = (bright | dark) as u8;
        }
        let [b_lo, b_hi, d_lo, d_hi] = &mut masks;
        let halves: [[&[u8]; 8]; 2] =
            std::array::from_fn(|half| std::array::from_fn(|j| circle_row(8 * half + j)));
        for b0 in (0..n).step_by(BLOCK) {
            let b1 = (b0 + BLOCK).min(n);
            let block = &candidate[b0..b1];
            if block.len() == BLOCK && u128::from_ne_bytes(block.try_into().expect("16 bytes")) == 0
            {
                continue;
            }
            for (half, (bm, dm)) in [(&mut *b_lo, &mut *d_lo), (&mut *b_hi, &mut *d_hi)]
                .into_iter()
                .enumerate()
            {
                let rows: [&[u8]; 8] = std::array::from_fn(|j| &halves[half][j][b0..b1]);
                block_masks(
                    &rows,
                    &hi[b0..b1],
                    &lo[b0..b1],
                    &mut bm[b0..b1],
                    &mut dm[b0..b1],
                );
            }
        }
        let score_row = &mut scores[row0..row0 + n];
        let t = threshold as i32;
        // Visit the candidates through a bit set, 64 pixels per word, and
        // score without a branch per circle position: on real images those
        // are unpredictable, and mispredictions cost more than arithmetic.
        for x0 in (0..n).step_by(64) {
            let mut bits = pack_flags(&candidate[x0..(x0 + 64).min(n)]);
            while bits != 0 {
                let x = x0 + bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let bm = b_lo[x] as u16 | (b_hi[x] as u16) << 8;
                let dm = d_lo[x] as u16 | (d_hi[x] as u16) << 8;
                let bright = has_run_of_nine(bm);
                if !(bright || has_run_of_nine(dm)) {
                    continue;
                }
                let mask = if bright { bm } else { dm };
                // Score: summed excess over the threshold on the winning side.
                let k = row0 + x;
                let c = centre[x] as i32;
                let mut score = 0i32;
                for (i, &off) in offsets.iter().enumerate() {
                    let on = ((mask >> i) & 1) as i32;
                    score += on * ((d[k.wrapping_add_signed(off)] as i32 - c).abs() - t);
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
    }
    // Non-maximum suppression over the scored pixels only: strict maximum
    // over earlier neighbours, >= over later ones, so plateaus keep one.
    // A suppressed corner's score becomes 0 (kept ones are at least 1).
    for c in &mut out[start..] {
        let k = c.y as usize * w + c.x as usize;
        let s = c.score;
        let before = [k - w - 1, k - w, k - w + 1, k - 1];
        let after = [k + 1, k + w - 1, k + w, k + w + 1];
        if !(before.iter().all(|&j| s > scores[j]) && after.iter().all(|&j| s >= scores[j])) {
            c.score = 0;
        }
    }
    // Compact, and zero the scores again (cheaper than clearing the image).
    let mut kept = start;
    for i in start..out.len() {
        let c = out[i];
        scores[c.y as usize * w + c.x as usize] = 0;
        if c.score != 0 {
            out[kept] = c;
            kept += 1;
        }
    }
    out.truncate(kept);
}

/// Pixels per block of the full-mask pass (one SSE2 register of bytes).
const BLOCK: usize = 16;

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
        // The table says what a plain circular scan says, for every mask.
        for mask in 0..=u16::MAX {
            let scan = (0..16).any(|s| (0..9).all(|i| mask & (1 << ((s + i) % 16)) != 0));
            assert_eq!(has_run_of_nine(mask), scan, "mask {mask:016b}");
        }
    }

    /// FAST-9 as defined, pixel by pixel: the detector must agree exactly.
    fn reference_detect(img: &Gray, threshold: u8, border: usize) -> Vec<Corner> {
        let (w, h) = (img.width, img.height);
        let mut scores = vec![0u16; w * h];
        let mut found = Vec::new();
        for y in border..h - border {
            for x in border..w - border {
                let c = img.at(x, y) as i32;
                let t = threshold as i32;
                let ring: Vec<i32> = CIRCLE
                    .iter()
                    .map(|&(dx, dy)| {
                        img.at((x as isize + dx) as usize, (y as isize + dy) as usize) as i32
                    })
                    .collect();
                let side = |bright: bool| -> u16 {
                    (0..16)
                        .filter(|&i| {
                            let v = ring[i];
                            if bright {
                                v > (c + t).min(255)
                            } else {
                                v < (c - t).max(0)
                            }
                        })
                        .fold(0, |m, i| m | 1 << i)
                };
                let arc = |m: u16| (0..16).any(|s| (0..9).all(|i| m & (1 << ((s + i) % 16)) != 0));
                let (bm, dm) = (side(true), side(false));
                let mask = if arc(bm) {
                    bm
                } else if arc(dm) {
                    dm
                } else {
                    continue;
                };
                let score: i32 = (0..16)
                    .filter(|&i| mask & (1 << i) != 0)
                    .map(|i| (ring[i] - c).abs() - t)
                    .sum();
                let s = (score.max(0) as u32 + 1).min(u16::MAX as u32) as u16;
                scores[y * w + x] = s;
                found.push(Corner {
                    x: x as u16,
                    y: y as u16,
                    score: s,
                });
            }
        }
        found
            .into_iter()
            .filter(|c| {
                let k = c.y as usize * w + c.x as usize;
                [k - w - 1, k - w, k - w + 1, k - 1]
                    .iter()
                    .all(|&j| c.score > scores[j])
                    && [k + 1, k + w - 1, k + w, k + w + 1]
                        .iter()
                        .all(|&j| c.score >= scores[j])
            })
            .collect()
    }

    #[test]
    fn detector_agrees_with_the_definition_on_texture() {
        // Blocky texture with noise (corners of many sizes and contrasts),
        // widths that leave partial 16-pixel blocks.
        for (w, h) in [(101usize, 67usize), (64, 48), (37, 29)] {
            let mut g = Gray::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let block = ((x / 5) * 31 + (y / 4) * 17) % 7;
                    let noise = (x * 7919 + y * 104729) % 23;
                    g.data[y * w + x] = (block * 30 + noise) as u8;
                }
            }
            // One score buffer for every threshold: the detector must leave
            // it zeroed for the next call.
            let mut scores = Vec::new();
            for threshold in [5u8, 12, 25, 60] {
                let mut out = Vec::new();
                detect_into(&g, threshold, 4, &mut scores, &mut out);
                let expected = reference_detect(&g, threshold, 4);
                assert!(!expected.is_empty() || threshold == 60);
                assert_eq!(out, expected, "{w}x{h} threshold {threshold}");
            }
        }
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
