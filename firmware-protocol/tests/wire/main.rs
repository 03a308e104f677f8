//! The wire itself, without a device: every message through every link form and back
//! (`roundtrip`), property tests over random messages and bytes (`properties`), link faults
//! the receivers must survive and count (`link_faults`), and the size bound and link budget of
//! `PROTOCOL.md` §8 (`size_budget`).
//!
//! proptest keeps its regression seeds beside the crate, keyed by module file name:
//! `tests/proptest-regressions/<module>.txt` (shared with the other crates of `tests/`, so
//! module names that use proptest are unique across them).

mod can_signed;
mod link_faults;
mod properties;
mod roundtrip;
mod size_budget;
