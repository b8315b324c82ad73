//! The `wayfinder-edge` crate's integration tests, in one test binary (house
//! style: one link of the crate and its dependencies, not one per file).

mod cli;
mod faults;
mod phone;
mod phone_page;
mod vest;
