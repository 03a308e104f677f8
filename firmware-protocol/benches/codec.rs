//! Encode/decode benchmark (being written).
fn main() {}
