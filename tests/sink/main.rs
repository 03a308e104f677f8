//! The sink layer on its own: the sink base's worker loop (order of inputs, shutdown drain,
//! tick, open errors), a sink's own figures on their way to the status and the JSON, and
//! address parsing (percent-encoding, `user:password@`, never a panic).

mod address;
mod base;
mod figures;
mod probe;
