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
    // x / 3 as (x * 21846) >> 16, exact for every sum up to 3 x 255
    // (tested), in blocks of 16 pixels so the loop vectorises.
    let grey = |p: &[u8]| (((p[0] as u32 + p[1] as u32 + p[2] as u32) * 21846) >> 16) as u8;
    let mut blocks = out.data.chunks_exact_mut(16);
    let mut pixels = rgb.chunks_exact(48);
    for (g, p) in (&mut blocks).zip(&mut pixels) {
        for i in 0..16 {
            g[i] = grey(&p[3 * i..3 * i + 3]);
        }
    }
    for (g, p) in blocks
        .into_remainder()
        .iter_mut()
        .zip(pixels.remainder().chunks_exact(3))
    {
        *g = grey(p);
    }
}

/// Vertical 5-tap [1 4 6 4 1] sums of five image rows into one row of
/// `u16` (at most 16 x 255 = 4080).
#[inline]
fn column_taps(rows: [&[u8]; 5], out: &mut [u16]) {
    let [a, b, c, d, e] = rows;
    let n = out.len();
    let (a, b, c, d, e) = (&a[..n], &b[..n], &c[..n], &d[..n], &e[..n]);
    for i in 0..n {
        out[i] = a[i] as u16 + 4 * (b[i] as u16 + d[i] as u16) + 6 * c[i] as u16 + e[i] as u16;
    }
}

/// Horizontal 5-tap pass over a row of vertical sums at columns `0, step,
/// 2 step, ...` (clamped borders), rounded to 8 bits: ((a + 4b + 6c + 4d +
/// e) + 128) >> 8. Fits `u16` throughout: at most 16 x 4080 + 128 = 65408.
#[inline]
fn row_taps(row: &[u16], step: usize, out: &mut [u8]) {
    let w = row.len();
    let round = |s: u16| ((s + 128) >> 8) as u8;
    let px = |x: isize| row[x.clamp(0, w as isize - 1) as usize];
    let edge = |x: usize| {
        let x = x as isize;
        round(px(x - 2) + 4 * (px(x - 1) + px(x + 1)) + 6 * px(x) + px(x + 2))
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
    if last > first {
        let m = last - first;
        let base = first * step - 2;
        if step == 1 {
            let t = &row[base..base + m + 4];
            for (j, o) in out[first..last].iter_mut().enumerate() {
                *o = round(t[j] + 4 * (t[j + 1] + t[j + 3]) + 6 * t[j + 2] + t[j + 4]);
            }
        } else {
            for (j, o) in out[first..last].iter_mut().enumerate() {
                let t = &row[base + j * step..base + j * step + 5];
                *o = round(t[0] + 4 * (t[1] + t[3]) + 6 * t[2] + t[4]);
            }
        }
    }
    for (i, o) in out.iter_mut().enumerate().skip(last.max(first)) {
        *o = edge(i * step);
    }
}

/// Separable 5-tap binomial blur [1 4 6 4 1] / 16 (a Gaussian with sigma
/// about 1 pixel), borders clamped. `tmp` holds one row of vertical sums.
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
    // Vertical pass first, one output row at a time: only the rows the
    // output samples are summed, and the sums stay in one cached row.
    tmp.resize(w, 0);
    let row = |y: isize| {
        let y = y.clamp(0, h as isize - 1) as usize;
        &src.data[y * w..(y + 1) * w]
    };
    for oy in 0..oh {
        let y = (oy * step) as isize;
        column_taps(
            [row(y - 2), row(y - 1), row(y), row(y + 1), row(y + 2)],
            &mut tmp[..w],
        );
        row_taps(&tmp[..w], step, &mut dst.data[oy * ow..(oy + 1) * ow]);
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
            tmp: Vec::with_capacity(width),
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
    fn grey_is_the_mean_of_the_channels_rounded_down() {
        // Every channel sum, and a pixel count (41 x 20 = 820) that leaves
        // a partial block of 16 for the remainder loop.
        let rgb: Vec<u8> = (0..3 * 820usize)
            .map(|i| ((i * 37 + i / 3 * 11) % 256) as u8)
            .collect();
        let mut g = Gray::new(41, 20);
        gray_from_rgb_into(&rgb, &mut g);
        for (i, &v) in g.data.iter().enumerate() {
            let s = rgb[3 * i] as u32 + rgb[3 * i + 1] as u32 + rgb[3 * i + 2] as u32;
            assert_eq!(v as u32, s / 3, "pixel {i}");
        }
        for s in 0..=765u32 {
            assert_eq!((s * 21846) >> 16, s / 3);
        }
    }

    #[test]
    fn blur_equals_the_clamped_two_dimensional_definition() {
        let (w, h) = (37usize, 23usize);
        let mut img = Gray::new(w, h);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 7919 + 31) % 256) as u8;
        }
        let (mut tmp, mut out) = (Vec::new(), Gray::new(w, h));
        blur_into(&img, &mut tmp, &mut out);
        let k = [1u32, 4, 6, 4, 1];
        let at = |x: isize, y: isize| {
            img.at(
                x.clamp(0, w as isize - 1) as usize,
                y.clamp(0, h as isize - 1) as usize,
            ) as u32
        };
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut sum = 0;
                for (j, kj) in k.iter().enumerate() {
                    for (i, ki) in k.iter().enumerate() {
                        sum += kj * ki * at(x + i as isize - 2, y + j as isize - 2);
                    }
                }
                assert_eq!(out.at(x as usize, y as usize) as u32, (sum + 128) >> 8);
            }
        }
    }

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
            // Vertical sums up to their largest, 16 x 255.
            let row: Vec<u16> = (0..w).map(|i| ((i * 977 + 13) % 4081) as u16).collect();
            for step in [1usize, 2] {
                let mut out = vec![0u8; w.div_ceil(step)];
                row_taps(&row, step, &mut out);
                let px = |x: isize| row[x.clamp(0, w as isize - 1) as usize] as u32;
                for (i, &o) in out.iter().enumerate() {
                    let x = (i * step) as isize;
                    let sum = px(x - 2) + 4 * px(x - 1) + 6 * px(x) + 4 * px(x + 1) + px(x + 2);
                    assert_eq!(o as u32, (sum + 128) >> 8, "w {w} step {step} i {i}");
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
