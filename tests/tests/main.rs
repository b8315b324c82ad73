//! Wayfinder's cross-crate tests (edge, server and api together), in one test
//! binary: one link of the whole workspace, not one per file.

mod integration;
mod shared_map;
mod wearable;
