//! Path planning on the global traversability map (the paper's Section
//! 3.4): exact grid costs ([`cost`]), incremental D* Lite ([`dstar_lite`]),
//! the ASCII grid planner of `wayfinder-edge plan` ([`ascii_grid`]),
//! waypoint selection ([`waypoint`]), the proximity alert's geometry
//! ([`proximity`]) and floor no frame has seen ([`hidden_floor`]).

pub mod ascii_grid;
pub mod cost;
pub mod dstar_lite;
pub mod hidden_floor;
pub mod proximity;
pub mod waypoint;
pub mod weights;
