//! The Wayfinder wearable.
//!
//! - [`absolute_orientation`]: Horn's closed-form rigid alignment.
//! - [`angle`], [`stats`]: angle wrapping; timing quantiles.
//! - [`mapping`], [`planning`], [`guidance`], [`navigator`]: the paper's
//!   Sections 3.3-3.5 and the per-frame pipeline; [`body_heading`]: where
//!   the body faces, from the glasses' pose and the cues.
//! - [`evaluation`]: ATE and RPE as the TUM benchmark tools define them.
//! - [`camera`]: pinhole intrinsics and the glasses mount (camera frame x
//!   right, y down, z forward).
//! - [`vision`]: grey pyramids, FAST corners, patch descriptors.
//! - [`initialisation`]: first pose from the floor plane, gravity and north;
//!   [`gravity_levelling`]: the accelerometer keeps the estimate's tilt on
//!   gravity after that.
//! - [`odometry`]: FOVIS-style visual odometry with tracking health.
//! - [`replay`]: a recorded sequence through the odometry.
//! - [`sim`]: the building simulator that stands in for the camera, the IMU
//!   and the blind user: scene geometry, RGB-D rendering with Kinect noise,
//!   a 9-DOF IMU, the walker who follows cues, and recording to TUM layout.
//! - [`sync`]: the Zenoh link to the building servers (fetch a building).
//! - [`tum`]: the TUM RGB-D file formats (trajectories, image lists).
//! - [`cli`]: the `wayfinder-edge` subcommands.
//!
//! Frames: the building frame (x east, y north, z up, metres) is the world;
//! transforms are named `world_from_camera` and read right to left.

pub mod absolute_orientation;
pub mod angle;
pub mod body_heading;
pub mod building_axes;
pub mod camera;
pub mod cli;
pub mod evaluation;
pub mod gravity_levelling;
pub mod guidance;
pub mod initialisation;
pub mod live;
pub mod mapping;
pub mod navigator;
pub mod odometry;
pub mod planning;
pub mod ransac;
pub mod replay;
pub mod sim;
pub mod stats;
pub mod sync;
pub mod tum;
pub mod vest;
pub mod vision;
