//! Players and agents fapstream relays to and from, each over its own protocol (reference
//! `fap-players.md`): a sink and, where the player produces frames, a source per player.
//!
//! - [`stomp`]: a small STOMP 1.2 client (ActiveMQ's text protocol).
//! - [`greta`]: Greta's ActiveMQ topic `greta.FAP`, both ways (`greta+stomp://HOST:61613`).

pub mod greta;
pub mod stomp;
