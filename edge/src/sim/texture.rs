//! Procedural surface appearance: deterministic textures that give visual
//! odometry real corners to track (blocky plaster, posters, door frames,
//! carpet tiles, ceiling tiles, furniture grain), shaded by face direction.
//!
//! Surface coordinates `(s, t)` are metres in the face's plane: for walls
//! `s` runs along the wall and `t` is height above the floor; for floors and
//! ceilings they are the building's x and y. Everything is a pure function
//! of `(material, face seed, s, t)`, so a frame is reproducible bit for bit.

/// What a face is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Material {
    /// A painted wall face; `length_m` along `s` is kept in [`Surface`].
    Wall,
    /// The end face of a wall (a door frame, usually).
    DoorFrame,
    /// Carpet tiles.
    Floor,
    /// Acoustic ceiling tiles.
    Ceiling,
    /// Furniture of the given palette entry.
    Furniture(u8),
}

/// A face's texture parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    /// The material.
    pub material: Material,
    /// Per-face seed (decorrelates faces).
    pub seed: u32,
    /// Extent of the face along `s`, metres.
    pub length_m: f32,
    /// Extent of the face along `t`, metres.
    pub height_m: f32,
    /// Lambertian shade of the face, 0..1.
    pub shade: f32,
}

/// An integer hash of a lattice point (fast, well mixed; lowbias32 style).
#[inline(always)]
pub fn hash2(i: i32, j: i32, seed: u32) -> u32 {
    let mut x = (i as u32).wrapping_mul(0x8da6_b343)
        ^ (j as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f);
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// `x.floor() as i32` without a libm call (baseline x86-64 has no SSE4.1
/// `roundss`, so `floor` is a function call; this is the hot path).
#[inline(always)]
pub fn floor_i32(x: f32) -> i32 {
    let i = x as i32;
    i - ((i as f32) > x) as i32
}

/// `x - floor(x)`, in [0, 1).
#[inline(always)]
fn fract01(x: f32) -> f32 {
    x - floor_i32(x) as f32
}

/// Signed block noise in [-1, 1): constant over `cell_m` squares.
#[inline(always)]
fn block(s: f32, t: f32, cell_m: f32, seed: u32) -> f32 {
    let h = hash2(floor_i32(s / cell_m), floor_i32(t / cell_m), seed);
    (h >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0
}

/// Furniture palette (wood, grey metal, blue fabric, white laminate, black, beige).
const FURNITURE: [[f32; 3]; 6] = [
    [150.0, 105.0, 65.0],
    [140.0, 145.0, 150.0],
    [60.0, 85.0, 150.0],
    [215.0, 215.0, 205.0],
    [55.0, 55.0, 60.0],
    [200.0, 180.0, 140.0],
];

/// Poster spacing along a wall, metres.
const POSTER_PERIOD_M: f32 = 2.4;

/// The colour of a surface point, before shading and sensor noise.
#[inline]
pub fn albedo(surface: &Surface, s: f32, t: f32) -> [f32; 3] {
    let seed = surface.seed;
    match surface.material {
        Material::Wall => {
            // Door-frame trim at wall ends, skirting board at the floor.
            if s < 0.06 || s > surface.length_m - 0.06 {
                return [95.0, 65.0, 40.0];
            }
            if t < 0.10 {
                return [70.0, 70.0, 75.0];
            }
            let k = floor_i32(s / POSTER_PERIOD_M) as f32;
            let local = s - k * POSTER_PERIOD_M;
            let poster = hash2(k as i32, 7, seed);
            if !poster.is_multiple_of(4)
                && (0.7..1.5).contains(&local)
                && (1.0..1.85).contains(&t)
                && (k + 1.0) * POSTER_PERIOD_M < surface.length_m
            {
                if !(0.73..1.47).contains(&local) || !(1.03..1.82).contains(&t) {
                    return [30.0, 30.0, 30.0];
                }
                let h = hash2(floor_i32(local / 0.07), floor_i32(t / 0.07), poster);
                return [
                    (h & 0xff) as f32,
                    ((h >> 8) & 0xff) as f32,
                    ((h >> 16) & 0xff) as f32,
                ];
            }
            let g = 200.0 + 22.0 * block(s, t, 0.12, seed) + 12.0 * block(s, t, 0.04, seed ^ 0x55);
            [g, g * 0.97, g * 0.92]
        }
        Material::DoorFrame => {
            let g = 1.0 + 0.15 * block(s, t, 0.03, seed);
            [95.0 * g, 65.0 * g, 40.0 * g]
        }
        Material::Floor => {
            let (fs, ft) = (fract01(s / 0.5), fract01(t / 0.5));
            if fs < 0.02 || ft < 0.02 {
                return [60.0, 60.0, 65.0];
            }
            let tile = 18.0 * block(s, t, 0.5, seed);
            let g = 125.0 + tile + 14.0 * block(s, t, 0.05, seed ^ 0x99);
            [g, g * 0.95, g * 0.85]
        }
        Material::Ceiling => {
            let (fs, ft) = (fract01(s / 0.6), fract01(t / 0.6));
            if fs < 0.03 || ft < 0.03 {
                return [150.0, 150.0, 150.0];
            }
            let g = 225.0 + 12.0 * block(s, t, 0.05, seed);
            [g, g, g]
        }
        Material::Furniture(p) => {
            let base = FURNITURE[p as usize % FURNITURE.len()];
            let edge =
                s < 0.02 || t < 0.02 || s > surface.length_m - 0.02 || t > surface.height_m - 0.02;
            let g = if edge {
                0.55
            } else {
                1.0 + 0.16 * block(s, t, 0.06, seed) + 0.06 * block(s, t, 0.015, seed ^ 3)
            };
            [base[0] * g, base[1] * g, base[2] * g]
        }
    }
}

/// Lambertian shade of a face with outward normal `n` (unit, z up): ambient
/// plus a light from above and the south-west, so faces of different
/// directions differ in brightness as in a lit room.
pub fn face_shade(n: [f64; 3]) -> f32 {
    let l = [0.35f64, 0.45, 0.82];
    let norm = (l[0] * l[0] + l[1] * l[1] + l[2] * l[2]).sqrt();
    let d = (n[0] * l[0] + n[1] * l[1] + n[2] * l[2]) / norm;
    (0.62 + 0.38 * d.max(0.0)) as f32
}

/// The palette entry of a furniture label (stable across runs).
pub fn furniture_palette(label: &str) -> u8 {
    let l = label.to_ascii_lowercase();
    if l.contains("chair") {
        2
    } else if l.contains("table") || l.contains("desk") || l.contains("shelf") || l.contains("door")
    {
        0
    } else if l.contains("fridge") || l.contains("copier") || l.contains("printer") {
        3
    } else if l.contains("cubicle") || l.contains("partition") {
        5
    } else if l.contains("cabinet") || l.contains("sign") {
        1
    } else {
        (l.bytes()
            .fold(0u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32))
            % 6) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textures_are_deterministic_and_textured() {
        let s = Surface {
            material: Material::Wall,
            seed: 42,
            length_m: 5.0,
            height_m: 2.7,
            shade: 1.0,
        };
        assert_eq!(albedo(&s, 0.3, 0.5), albedo(&s, 0.3, 0.5));
        // Plaster varies at the 4 cm scale: not a flat colour.
        let values: std::collections::HashSet<u32> = (0..50)
            .map(|k| albedo(&s, 0.3 + k as f32 * 0.04, 0.5)[0] as u32)
            .collect();
        assert!(values.len() > 10, "{values:?}");
    }

    #[test]
    fn fast_floor_matches_floor() {
        for x in [-2.5f32, -2.0, -1e-7, 0.0, 1e-7, 0.999, 1.0, 3.7, -1000.25] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
            assert!((0.0..1.0).contains(&fract01(x)), "{x}");
        }
    }

    #[test]
    fn door_frames_are_dark_at_wall_ends() {
        let s = Surface {
            material: Material::Wall,
            seed: 1,
            length_m: 3.0,
            height_m: 2.7,
            shade: 1.0,
        };
        assert!(albedo(&s, 0.02, 1.0)[0] < 100.0);
        assert!(albedo(&s, 2.98, 1.0)[0] < 100.0);
    }
}
