//! Mapping and traversability (the paper's Section 3.3): the local voxel
//! grid ([`voxel_map`]), the local traversability map with its noise filter
//! ([`traversability`]), the global log-odds map ([`global_map`]) and its
//! chamfer distance map ([`chamfer`]), all on lazily tiled grids
//! ([`tiled_grid`]).

pub mod chamfer;
pub mod global_map;
pub mod tiled_grid;
pub mod traversability;
pub mod voxel_map;
