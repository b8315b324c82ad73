//! Image processing for the visual odometry: grey images, Gaussian
//! pyramids, FAST corners and patch descriptors.
//!
//! Image frame: pixel (x, y) = (column, row), origin top-left, pixel centres
//! at integer coordinates. Level `l` of a pyramid has pixel (x, y) at level-0
//! position (x 2^l, y 2^l).

pub mod bits;
pub mod descriptor;
pub mod fast;
pub mod image;
