//! The `zenoh://` link (feature `zenoh`) on 127.0.0.1 with explicit endpoints, through the
//! real binaries: `stream` driving `sim --listen` peer to peer, a gateway (`relay --from
//! zenoh://...`) relaying to a simulated head on a real pseudo-terminal, control queries,
//! several heads and a wildcard on one session, a router restart; and through the library:
//! messages in order and complete, a stopped subscriber that slows nobody.

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod bus;
mod common;
mod processes;
mod router;
mod signed;
mod threads;
mod tls;
