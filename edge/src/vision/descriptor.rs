//! FOVIS patch descriptors: the 9 x 9 patch around a corner at its pyramid
//! level, brightness-normalised (zero mean, offset to 128), the 81st pixel
//! dropped so a descriptor is 80 bytes (five 16-byte SIMD lanes). Matched by
//! the sum of absolute differences.

use super::image::Gray;

/// Descriptor length, bytes.
pub const DESCRIPTOR_LEN: usize = 80;
/// Half the patch side: the patch is `2 * HALF + 1` pixels square.
pub const HALF: usize = 4;

/// A patch descriptor.
pub type Descriptor = [u8; DESCRIPTOR_LEN];

/// The descriptor of the patch centred at (x, y); the caller keeps (x, y)
/// at least [`HALF`] pixels from the border.
pub fn describe(img: &Gray, x: usize, y: usize) -> Descriptor {
    let mut patch = [0u8; 81];
    let mut sum = 0u32;
    for dy in 0..9 {
        let row = (y + dy - HALF) * img.width + x - HALF;
        patch[dy * 9..dy * 9 + 9].copy_from_slice(&img.data[row..row + 9]);
    }
    for &v in &patch {
        sum += v as u32;
    }
    let mean = (sum / 81) as i16;
    let mut d = [0u8; DESCRIPTOR_LEN];
    for (o, &v) in d.iter_mut().zip(&patch[..DESCRIPTOR_LEN]) {
        *o = (v as i16 - mean + 128).clamp(0, 255) as u8;
    }
    d
}

/// Sum of absolute differences of two descriptors.
#[inline]
pub fn sad(a: &Descriptor, b: &Descriptor) -> u32 {
    // Written so the compiler vectorises it (psadbw-like code on x86).
    a.iter()
        .zip(b.iter())
        .map(|(&x, &y)| x.abs_diff(y) as u32)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_ignore_brightness_offsets_and_differ_between_patches() {
        let mut img = Gray::new(30, 30);
        for (i, v) in img.data.iter_mut().enumerate() {
            *v = ((i * 37) % 97) as u8 + 50;
        }
        let a = describe(&img, 10, 10);
        let mut brighter = img.clone();
        for v in brighter.data.iter_mut() {
            *v += 20;
        }
        assert_eq!(sad(&a, &describe(&brighter, 10, 10)), 0);
        assert!(sad(&a, &describe(&img, 15, 12)) > 500);
        assert_eq!(a.len(), 80);
    }
}
