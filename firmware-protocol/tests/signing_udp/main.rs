//! Signing over a real UDP socket (`PROTOCOL.md` §10, issue #17 findings 3, 4 and 8): a keyed
//! device core behind a socket, a host that signs and verifies, and attackers sending crafted
//! bytes from sockets of their own.

mod findings;
mod rig;
