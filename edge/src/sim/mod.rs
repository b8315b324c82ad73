//! The simulator: a building seen through a glass-mounted RGB-D camera and a
//! 9-DOF IMU while a simulated blindfolded person walks through it.
//!
//! - [`scene`]: solids of a level (walls and clutter), spatial index,
//!   occupancy and ray queries.
//! - [`ground_truth`]: reference occupancy grids and free-space shortest paths.
//! - [`render`]: the RGB-D rasteriser; [`texture`] its procedural surfaces;
//!   [`depth_noise`] the Kinect depth noise model.
//! - [`imu`]: accelerometer, gyroscope and magnetometer from a trajectory.
//! - [`walker`]: the person: body, head motion, cue following, collisions.
//! - [`plan_view`]: top-down pictures of a level, paths and POIs.
//! - [`rolling_shutter`]: the row-by-row exposure of Kinect-class cameras.
//! - [`recording`]: writes a walk as a TUM RGB-D folder.
//! - [`closed_loop`]: the pipeline guiding the walker (`simulate`).
//! - [`trials`]: batches of closed-loop runs and their summary (`trials`).

pub mod closed_loop;
pub mod depth_noise;
pub mod ground_truth;
pub mod imu;
pub mod plan_view;
pub mod recording;
pub mod render;
pub mod rolling_shutter;
pub mod scene;
pub mod texture;
pub mod trials;
pub mod walker;
