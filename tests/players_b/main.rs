//! Greta both ways over STOMP and a real ActiveMQ broker (started by the tests, SKIPPED with
//! the reason when it cannot be), the masked-FAP policy per output, and the `.fap` findings
//! of issue #24 fixed, on the real sample files.

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod broker;
mod findings;
mod greta_peer;
mod jitter;
mod masked;
mod relay;
