//! 8-bit grey images, Gaussian smoothing and pyramids, all writing into
//! buffers sized once (no allocation per frame).

/// An 8-bit grey image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Pixels, `y * width + x`.
    pub data: Vec<u8>,
}

impl Gray {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Gray {
        Gray {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// The pixel at (x, y).
    #[inline(always)]
    pub fn at(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at a real position (clamped to the image).
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let x = x.clamp(0.0, (self.width - 1) as f32 - 1e-3);
        let y = y.clamp(0.0, (self.height - 1) as f32 - 1e-3);
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let i = y0 * self.width + x0;
        let (a, b) = (self.data[i] as f32, self.data[i + 1] as f32);
        let (c, d) = (
            self.data[i + self.width] as f32,
            self.data[i + self.width + 1] as f32,
        );
        (a + (b - a) * fx) * (1.0 - fy) + (c + (d - c) * fx) * fy
    }
}

/// Grey from 8-bit RGB as (R + G + B) / 3 (what the libfovis reference run
/// used).
pub fn gray_from_rgb_into(rgb: &[u8], out: &mut Gray) {
    debug_assert_eq!(rgb.len(), 3 * out.data.len());
    for (g, px) in out.data.iter_mut().zip(rgb.chunks_exact(3)) {
        *g = ((px[0] as u16 + px[1] as u16 + px[2] as u16) / 3) as u8;
    }
}

/// Horizontal 5-tap [1 4 6 4 1] sums of one row at columns `x0, x0 + step,
/// ...` (clamped borders), written to `out` (u16: at most 16 x 255).
#[inline]
fn row_taps(row: &[u8], step: usize, out: &mut [u16]) {
    let w = row.len();
    let px = |x: isize| row[x.clamp(0, w as isize - 1) as usize] as u16;
    let edge = |x: usize| {
        let x = x as isize;
        px(x - 2) + 4 * px(x - 1) + 6 * px(x) + 4 * px(x + 1) + px(x + 2)
    };
    // Interior outputs: every tap inside the row, no clamping, so the loop
    // vectorises (the borders are two pixels each side).
    let n = out.len();
    let first = 2usize.div_ceil(step).min(n);
    let last = if w >= 3 {
        ((w - 3) / step + 1).min(n)
    } else {
        0
    };
    for (i, o) in out.iter_mut().enumerate().take(first) {
        *o = edge(i * step);
    }
    if step == 1 && last > first {
        let (a, b, c, d, e) = (
            &row[first - 2..],
            &row[first - 1..],
            &row[first..],
            &row[first + 1..],
            &row[first + 2..],
        );
        for (j, o) in out[first..last].iter_mut().enumerate() {
            *o = a[j] as u16 + 4 * b[j] as u16 + 6 * c[j] as u16 + 4 * d[j] as u16 + e[j] as u16;
        }
    } else {
        for (i, o) in out.iter_mut().enumerate().take(last).skip(first) {
            let x = i * step;
            *o = row[x - 2] as u16
                + 4 * row[x - 1] as u16
                + 6 * row[x] as u16
                + 4 * row[x + 1] as u16
                + row[x + 2] as u16;
        }
    }
    for (i, o) in out.iter_mut().enumerate().skip(last.max(first)) {
        *o = edge(i * step);
    }
}

/// Vertical 5-tap pass over five rows of horizontal sums into one output
/// row: ((a + 4b + 6c + 4d + e) + 128) >> 8 (fits u16: at most 65280 + 128).
#[inline]
fn column_taps(rows: [&[u16]; 5], out: &mut [u8]) {
    let [a, b, c, d, e] = rows;
    for (i, o) in out.iter_mut().enumerate() {
        let s = a[i] + 4 * b[i] + 6 * c[i] + 4 * d[i] + e[i];
        *o = ((s as u32 + 128) >> 8) as u8;
    }
}

/// Separable 5-tap binomial blur [1 4 6 4 1] / 16 (a Gaussian with sigma
/// about 1 pixel), borders clamped. `tmp` holds the horizontal pass.
pub fn blur_into(src: &Gray, tmp: &mut Vec<u16>, dst: &mut Gray) {
    blur_step_into(src, 1, tmp, dst);
}

/// Blur and halve in one pass (the blur evaluated only where the halved
/// image samples it): dst(x, y) = blur(src)(2x, 2y).
pub fn blur_downsample_into(src: &Gray, tmp: &mut Vec<u16>, dst: &mut Gray) {
    blur_step_into(src, 2, tmp, dst);
}

fn blur_step_into(src: &Gray, step: usize, tmp: &mut Vec<u16>, dst: &mut Gray) {
    let (w, h) = (src.width, src.height);
    let (ow, oh) = (dst.width, dst.height);
    debug_assert!(ow * step < w + step && oh * step < h + step);
    tmp.resize(ow * h, 0);
    for y in 0..h {
        row_taps(
            &src.data[y * w..(y + 1) * w],
            step,
            &mut tmp[y * ow..(y + 1) * ow],
        );
    }
    let row = |y: isize| {
        let y = y.clamp(0, h as isize - 1) as usize;
        &tmp[y * ow..(y + 1) * ow]
    };
    for oy in 0..oh {
        let y = (oy * step) as isize;
        column_taps(
            [row(y - 2), row(y - 1), row(y), row(y + 1), row(y + 2)],
            &mut dst.data[oy * ow..(oy + 1) * ow],
        );
    }
}

/// Halves a (blurred) image: dst(x, y) = src(2x, 2y).
pub fn downsample_into(src: &Gray, dst: &mut Gray) {
    for y in 0..dst.height {
        for x in 0..dst.width {
            dst.data[y * dst.width + x] = src.data[2 * y * src.width + 2 * x];
        }
    }
}

/// A Gaussian pyramid: level 0 is the smoothed input, each further level
/// the previous one blurred and halved.
#[derive(Debug, Clone)]
pub struct Pyramid {
    /// The levels, finest first.
    pub levels: Vec<Gray>,
    tmp: Vec<u16>,
}

impl Pyramid {
    /// A pyramid of `count` levels for `width` x `height` images.
    pub fn new(width: usize, height: usize, count: usize) -> Pyramid {
        let levels: Vec<Gray> = (0..count)
            .map(|l| Gray::new(width >> l, height >> l))
            .collect();
        Pyramid {
            levels,
            tmp: Vec::with_capacity(width * height),
        }
    }

    /// Builds all levels from a grey image of the pyramid's size.
    pub fn build(&mut self, gray: &Gray) {
        blur_into(gray, &mut self.tmp, &mut self.levels[0]);
        for l in 1..self.levels.len() {
            let (done, rest) = self.levels.split_at_mut(l);
            blur_downsample_into(&done[l - 1], &mut self.tmp, &mut rest[0]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_flat_images_flat_and_smooths_an_impulse() {
        let mut img = Gray::new(20, 10);
        img.data.fill(100);
        let (mut tmp, mut out) = (Vec::new(), Gray::new(20, 10));
        blur_into(&img, &mut tmp, &mut out);
        assert!(out.data.iter().all(|&v| v == 100));
        img.data.fill(0);
        img.data[5 * 20 + 10] = 255;
        blur_into(&img, &mut tmp, &mut out);
        // Centre weight 36/256 of 255, neighbours 24/256.
        assert_eq!(out.at(10, 5), 36);
        assert_eq!(out.at(11, 5), 24);
        assert_eq!(out.at(13, 5), 0);
    }

    #[test]
    fn row_taps_match_the_clamped_definition() {
        for w in [1usize, 2, 3, 4, 5, 8, 17, 64] {
            let row: Vec<u8> = (0..w).map(|i| ((i * 97 + 13) % 256) as u8).collect();
            for step in [1usize, 2] {
                let mut out = vec![0u16; w.div_ceil(step)];
                row_taps(&row, step, &mut out);
                let px = |x: isize| row[x.clamp(0, w as isize - 1) as usize] as u16;
                for (i, &o) in out.iter().enumerate() {
                    let x = (i * step) as isize;
                    assert_eq!(
                        o,
                        px(x - 2) + 4 * px(x - 1) + 6 * px(x) + 4 * px(x + 1) + px(x + 2),
                        "w {w} step {step} i {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn blur_and_halve_equals_blur_then_halve() {
        let mut img = Gray::new(41, 30);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 53) % 251) as u8;
        }
        let (mut tmp, mut blurred, mut a, mut b) = (
            Vec::new(),
            Gray::new(41, 30),
            Gray::new(20, 15),
            Gray::new(20, 15),
        );
        blur_into(&img, &mut tmp, &mut blurred);
        downsample_into(&blurred, &mut a);
        blur_downsample_into(&img, &mut tmp, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn pyramid_halves_each_level_and_keeps_mean_brightness() {
        let mut img = Gray::new(64, 48);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i % 64) * 4) as u8;
        }
        let mut p = Pyramid::new(64, 48, 3);
        p.build(&img);
        assert_eq!((p.levels[2].width, p.levels[2].height), (16, 12));
        let mean = |g: &Gray| g.data.iter().map(|&v| v as f64).sum::<f64>() / g.data.len() as f64;
        assert!((mean(&p.levels[0]) - mean(&p.levels[2])).abs() < 8.0);
        // A horizontal ramp stays a ramp.
        assert!(p.levels[1].at(20, 5) > p.levels[1].at(10, 5));
    }
}
