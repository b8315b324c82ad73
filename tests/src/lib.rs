//! Integration tests of Wayfinder live in `tests/integration.rs`; this
//! library is empty.
