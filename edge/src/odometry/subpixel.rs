//! Sub-pixel refinement of a match (FOVIS refines matched features the same
//! way): the reference feature's patch is aligned in the current image by
//! Gauss-Newton on a 2D shift (inverse compositional Lucas-Kanade, with the
//! patches' mean brightness removed), at the feature's pyramid level.

use crate::vision::image::Gray;

/// Half side of the aligned patch: (2 HALF + 1)^2 pixels.
const HALF: isize = 3;
/// Gauss-Newton iterations.
const ITERATIONS: usize = 5;
/// Largest accepted shift from the integer match, level pixels.
const MAX_SHIFT: f32 = 1.5;

/// Refines the position `(bx, by)` (level pixels) in `current` of the
/// feature at integer `(ax, ay)` in `reference`; returns the refined
/// position, or `None` if the alignment fails or wanders off.
pub fn refine_match(
    reference: &Gray,
    ax: usize,
    ay: usize,
    current: &Gray,
    bx: f32,
    by: f32,
) -> Option<(f32, f32)> {
    let r = HALF + 1;
    if (ax as isize) < r
        || (ay as isize) < r
        || ax as isize + r >= reference.width as isize
        || ay as isize + r >= reference.height as isize
    {
        return None;
    }
    const N: usize = ((2 * HALF + 1) * (2 * HALF + 1)) as usize;
    let mut t = [0f32; N];
    let mut gx = [0f32; N];
    let mut gy = [0f32; N];
    let mut k = 0;
    let mut mean_t = 0.0f32;
    for dy in -HALF..=HALF {
        for dx in -HALF..=HALF {
            let (x, y) = ((ax as isize + dx) as usize, (ay as isize + dy) as usize);
            t[k] = reference.at(x, y) as f32;
            gx[k] = 0.5 * (reference.at(x + 1, y) as f32 - reference.at(x - 1, y) as f32);
            gy[k] = 0.5 * (reference.at(x, y + 1) as f32 - reference.at(x, y - 1) as f32);
            mean_t += t[k];
            k += 1;
        }
    }
    mean_t /= N as f32;
    let (mut hxx, mut hxy, mut hyy) = (0f32, 0f32, 0f32);
    for i in 0..N {
        hxx += gx[i] * gx[i];
        hxy += gx[i] * gy[i];
        hyy += gy[i] * gy[i];
    }
    let det = hxx * hyy - hxy * hxy;
    if det < 1e-3 * (hxx + hyy).powi(2).max(1.0) {
        return None; // An edge or a flat patch: no 2D position to refine.
    }
    let (px0, py0) = (bx, by);
    let (mut px, mut py) = (bx, by);
    let mut values = [0f32; N];
    let w = current.width;
    for _ in 0..ITERATIONS {
        // All patch pixels share the fractional part of the position: one
        // set of bilinear weights per iteration, then plain indexing.
        let (x0, y0) = (px.floor(), py.floor());
        let (fx, fy) = (px - x0, py - y0);
        let (x0, y0) = (x0 as isize - HALF, y0 as isize - HALF);
        if x0 < 0
            || y0 < 0
            || x0 + 2 * HALF + 1 >= w as isize
            || y0 + 2 * HALF + 1 >= current.height as isize
        {
            return None;
        }
        let (w00, w10, w01, w11) = (
            (1.0 - fx) * (1.0 - fy),
            fx * (1.0 - fy),
            (1.0 - fx) * fy,
            fx * fy,
        );
        let mut k = 0;
        let mut mean_i = 0.0f32;
        for dy in 0..(2 * HALF + 1) as usize {
            let row = (y0 as usize + dy) * w + x0 as usize;
            let (r0, r1) = (
                &current.data[row..row + 2 * HALF as usize + 2],
                &current.data[row + w..row + w + 2 * HALF as usize + 2],
            );
            for dx in 0..(2 * HALF + 1) as usize {
                let v = w00 * r0[dx] as f32
                    + w10 * r0[dx + 1] as f32
                    + w01 * r1[dx] as f32
                    + w11 * r1[dx + 1] as f32;
                values[k] = v;
                mean_i += v;
                k += 1;
            }
        }
        mean_i /= N as f32;
        let (mut bxs, mut bys) = (0f32, 0f32);
        for i in 0..N {
            let e = (values[i] - mean_i) - (t[i] - mean_t);
            bxs += gx[i] * e;
            bys += gy[i] * e;
        }
        // Inverse compositional: the template moves by delta, so the image
        // position moves by -delta.
        let sx = (hyy * bxs - hxy * bys) / det;
        let sy = (hxx * bys - hxy * bxs) / det;
        px -= sx;
        py -= sy;
        if (px - px0).abs() > MAX_SHIFT || (py - py0).abs() > MAX_SHIFT {
            return None;
        }
        if sx * sx + sy * sy < 1e-4 {
            break;
        }
    }
    Some((px, py))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob_image(cx: f32, cy: f32) -> Gray {
        let mut g = Gray::new(40, 40);
        for y in 0..40 {
            for x in 0..40 {
                let (dx, dy) = (x as f32 - cx, y as f32 - cy);
                let v = 60.0 + 150.0 * (-(dx * dx + 0.5 * dy * dy + 0.3 * dx * dy) / 6.0).exp();
                g.data[y * 40 + x] = v as u8;
            }
        }
        g
    }

    #[test]
    fn recovers_a_sub_pixel_shift() {
        let reference = blob_image(20.0, 20.0);
        let current = blob_image(21.3, 19.6);
        let (x, y) = refine_match(&reference, 20, 20, &current, 21.0, 20.0).expect("refines");
        assert!(
            (x - 21.3).abs() < 0.1 && (y - 19.6).abs() < 0.1,
            "({x}, {y})"
        );
    }
}
