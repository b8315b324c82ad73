//! The Kinect v1 depth noise model of Nguyen, Izadi & Lovell (3DIMPVT 2012),
//! and the fast deterministic per-pixel randomness the renderer draws it with.
//!
//! - Axial (along the ray): `sigma_z = 0.0012 + 0.0019 (z - 0.4)^2` metres for
//!   depth `z` metres, plus their grazing-angle term
//!   `0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2` (theta = angle between the
//!   ray and the surface normal).
//! - Lateral: `sigma_L = 0.8 + 0.035 theta / (pi/2 - theta)` pixels, drawn as
//!   reading the depth of a neighbouring pixel (jagged depth edges).
//! - No data nearer than 0.4 m, beyond 4.5 m, or at grazing angles over 85
//!   degrees (the projected pattern is not seen there).
//!
//! Randomness: one 64-bit hash (SplitMix64) of (seed, frame, pixel) gives
//! three 12-bit indices into a table of standard-normal quantiles and bits for
//! colour noise. This is written by hand because a per-pixel generator must be
//! both reproducible per pixel and cost a few nanoseconds; a stream RNG with
//! a ziggurat sampler would serialise the image and cost several times more.

/// Depth noise parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// Nearest valid depth, metres.
    pub min_depth_m: f32,
    /// Farthest valid depth, metres.
    pub max_depth_m: f32,
    /// Largest incidence angle that still returns depth, radians.
    pub max_incidence_rad: f32,
    /// Lateral noise at normal incidence, pixels.
    pub lateral_sigma_px: f32,
    /// Scale on all noise (1 = the model; 0 = exact depth, still range-limited).
    pub scale: f32,
}

impl Default for KinectNoise {
    fn default() -> Self {
        KinectNoise {
            min_depth_m: 0.4,
            max_depth_m: 4.5,
            max_incidence_rad: 85f32.to_radians(),
            lateral_sigma_px: 0.8,
            scale: 1.0,
        }
    }
}

impl KinectNoise {
    /// Axial standard deviation at depth `z_m` and incidence `theta_rad`, metres.
    #[inline]
    pub fn axial_sigma_m(&self, z_m: f32, theta_rad: f32) -> f32 {
        let d = z_m - 0.4;
        let g = theta_rad / (std::f32::consts::FRAC_PI_2 - theta_rad);
        0.0012 + 0.0019 * d * d + 0.0001 / z_m.sqrt() * g * g
    }

    /// Lateral standard deviation at incidence `theta_rad`, pixels.
    #[inline]
    pub fn lateral_sigma_px(&self, theta_rad: f32) -> f32 {
        self.lateral_sigma_px + 0.035 * theta_rad / (std::f32::consts::FRAC_PI_2 - theta_rad)
    }
}

/// Number of entries of [`NormalTable`] (12 bits).
pub const NORMAL_TABLE_LEN: usize = 4096;

/// Standard-normal quantiles at `(k + 0.5) / N`: indexing it with uniform
/// bits draws an (almost exactly) standard normal value.
pub struct NormalTable(pub Box<[f32; NORMAL_TABLE_LEN]>);

impl NormalTable {
    /// Builds the table.
    pub fn new() -> NormalTable {
        let mut t = Box::new([0.0f32; NORMAL_TABLE_LEN]);
        for (k, v) in t.iter_mut().enumerate() {
            *v = inverse_normal_cdf((k as f64 + 0.5) / NORMAL_TABLE_LEN as f64) as f32;
        }
        NormalTable(t)
    }

    /// The quantile for 12 bits of `bits` starting at `shift`.
    #[inline(always)]
    pub fn draw(&self, bits: u64, shift: u32) -> f32 {
        self.0[((bits >> shift) & (NORMAL_TABLE_LEN as u64 - 1)) as usize]
    }
}

impl Default for NormalTable {
    fn default() -> Self {
        Self::new()
    }
}

/// SplitMix64 of a key: a well-mixed 64-bit value per (seed, frame, pixel).
#[inline(always)]
pub fn pixel_bits(seed: u64, frame: u64, pixel: u64) -> u64 {
    let mut z = seed
        ^ frame.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ pixel.wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Acklam's rational approximation of the inverse standard-normal CDF
/// (relative error below 1.2e-9 on (0, 1)).
pub fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.383_577_518_672_69e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] = [
        -5.447609879822406e1,
        1.615858368580409e2,
        -1.556989798598866e2,
        6.680131188771972e1,
        -1.328068155288572e1,
    ];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [
        7.784695709041462e-3,
        3.224671290700398e-1,
        2.445134137142996,
        3.754408661907416,
    ];
    const LOW: f64 = 0.02425;
    if p < LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -inverse_normal_cdf(1.0 - p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axial_sigma_matches_nguyen_at_normal_incidence() {
        let n = KinectNoise::default();
        assert!((n.axial_sigma_m(0.4, 0.0) - 0.0012).abs() < 1e-7);
        assert!((n.axial_sigma_m(3.0, 0.0) - (0.0012 + 0.0019 * 2.6 * 2.6)).abs() < 1e-6);
        assert!(n.axial_sigma_m(1.0, 80f32.to_radians()) > 2.0 * n.axial_sigma_m(1.0, 0.0));
        assert!(n.lateral_sigma_px(70f32.to_radians()) > n.lateral_sigma_px(0.0));
    }

    #[test]
    fn table_draws_are_standard_normal() {
        let t = NormalTable::new();
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        let n = 200_000u64;
        for k in 0..n {
            let v = t.draw(pixel_bits(7, 0, k), 5) as f64;
            sum += v;
            sq += v * v;
        }
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "var {var}");
        assert!((inverse_normal_cdf(0.975) - 1.959964).abs() < 1e-5);
    }
}
