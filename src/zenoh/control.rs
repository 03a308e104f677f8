//! [`ControlQueryable`]: the control port's commands (`docs/engine.md`) as Zenoh queries on
//! `fapstream/<head>/control`, answered with the same JSON replies by the same parser and
//! dispatcher ([`crate::engine::handle_line`]); [`query`] is the client side.
//!
//! One query carries one request object (the payload, without a newline); the reply's payload
//! is the reply object. The queryable's commands go through a controller with a queue of its
//! own ([`Controller::with_own_queue`], as each TCP client's), answered one at a time on a
//! thread of the queryable's own; a request longer than [`crate::engine::MAX_LINE`] is
//! answered with an error.

use std::time::Duration;

use serde_json::Value;

use super::ZenohError;
use super::address::ZenohAddress;
use super::bus::{Bus, Declared};
use crate::engine::{Controller, MAX_LINE, handle_line};

/// A queryable answering control requests for one key.
#[derive(Debug)]
pub struct ControlQueryable {
    key: String,
    _queryable: Declared,
}

impl ControlQueryable {
    /// Serves `controller` on the control key of `address` (its own session).
    pub fn open(address: &ZenohAddress, controller: Controller) -> Result<Self, ZenohError> {
        let bus = Bus::open(&address.bus)?;
        ControlQueryable::on(&bus, &address.control, controller)
    }

    /// Serves `controller` on `key` of an open session.
    pub fn on(bus: &Bus, key: &str, controller: Controller) -> Result<Self, ZenohError> {
        let queryable = bus.queryable(
            key,
            Box::new(move |payload| {
                let reply = if payload.len() > MAX_LINE {
                    serde_json::json!({
                        "ok": false,
                        "error": format!("request longer than {MAX_LINE} bytes; ignored"),
                    })
                } else {
                    handle_line(&controller, payload)
                };
                serde_json::to_vec(&reply).unwrap_or_else(|_| b"{\"ok\":false}".to_vec())
            }),
        )?;
        Ok(ControlQueryable {
            key: key.to_string(),
            _queryable: queryable,
        })
    }

    /// The key it answers on.
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// Serves `controller` (through a queue of its own) on the control key of the `zenoh://`
/// address `text`.
pub fn serve(text: &str, controller: &Controller) -> Result<ControlQueryable, ZenohError> {
    let address = ZenohAddress::parse_text(text, &[])?;
    let controller = controller
        .with_own_queue()
        .map_err(|e| ZenohError::Config(format!("the control queue: {e}")))?;
    ControlQueryable::open(&address, controller)
}

/// Sends one control request (a JSON object) to the control key of `address` and collects the
/// replies that come within `timeout` (one per streaming host that serves the key; a
/// wildcard key reaches them all). A reply that is not JSON is returned as a JSON string.
pub fn query(
    bus: &Bus,
    address: &ZenohAddress,
    request: &Value,
    timeout: Duration,
) -> Result<Vec<Value>, ZenohError> {
    let payload = serde_json::to_vec(request).map_err(|e| ZenohError::Query {
        key: address.control.clone(),
        reason: e.to_string(),
    })?;
    let replies = bus.query(&address.control, payload, timeout)?;
    let mut out = Vec::new();
    while let Some(reply) = replies.next_reply() {
        let bytes = match reply {
            Ok(b) | Err(b) => b,
        };
        out.push(
            serde_json::from_slice(&bytes)
                .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into_owned())),
        );
    }
    Ok(out)
}
