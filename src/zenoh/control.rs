//! [`ControlQueryable`]: the control port's commands (`docs/engine.md`) as Zenoh queries on
//! `fapstream/<head>/control`, answered with the same JSON replies by the same parser and
//! dispatcher ([`crate::engine::handle_line`]); [`query_control`] and [`ask_control`] are the client side.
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
use super::bus::{Bus, BusPool, Declared};
use crate::engine::{Controller, MAX_LINE, handle_line};

/// A queryable answering control requests for one key.
#[derive(Debug)]
pub struct ControlQueryable {
    key: String,
    _queryable: Declared,
}

impl ControlQueryable {
    /// Serves `controller` on the control key of `address` (the process's session for its bus
    /// parameters, [`BusPool::shared`]).
    pub fn open(address: &ZenohAddress, controller: Controller) -> Result<Self, ZenohError> {
        let bus = BusPool::shared().get(&address.bus)?;
        ControlQueryable::on(&bus, &address.control, controller)
    }

    /// Serves `controller` on `key` of an open session.
    pub fn on(bus: &Bus, key: &str, controller: Controller) -> Result<Self, ZenohError> {
        let queryable = bus.queryable(
            key,
            Box::new(move |payload: &[u8]| {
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
pub fn serve_control(text: &str, controller: &Controller) -> Result<ControlQueryable, ZenohError> {
    let address = ZenohAddress::parse_text(text, &[])?;
    let controller = controller
        .with_own_queue()
        .map_err(|e| ZenohError::Config(format!("the control queue: {e}")))?;
    ControlQueryable::open(&address, controller)
}

/// How long a client waits for the session to find the queryable's peer before it asks.
const DISCOVERY_WAIT: Duration = Duration::from_millis(500);

/// `fapstream control ... --control zenoh://fapstream/HEAD/frames?connect=..`: sends `request`
/// to the control key of the address `text` and returns the first reply (an error when no
/// streaming host answered within `wait`).
pub fn ask_control(text: &str, request: &Value, wait: Duration) -> Result<Value, ZenohError> {
    let address = ZenohAddress::parse_text(text, &[])?;
    let bus = BusPool::shared().get(&address.bus)?;
    // A fresh session has not met its peers yet: a query sent at once finds no queryable.
    let until = std::time::Instant::now() + wait;
    loop {
        let replies = query_control(&bus, &address, request, wait.min(Duration::from_secs(2)))?;
        if let Some(first) = replies.into_iter().next() {
            return Ok(first);
        }
        if std::time::Instant::now() + DISCOVERY_WAIT > until {
            return Err(ZenohError::Query {
                key: address.control.clone(),
                reason: "no streaming host answered (is `stream --control-zenoh` running?)".into(),
            });
        }
        std::thread::sleep(DISCOVERY_WAIT);
    }
}

/// Sends one control request (a JSON object) to the control key of `address` and collects the
/// replies that come within `timeout` (one per streaming host that serves the key; a
/// wildcard key reaches them all). A reply that is not JSON is returned as a JSON string.
pub fn query_control(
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
