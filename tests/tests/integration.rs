//! Wayfinder integration tests.
fn main() {}
