//! [`run_router`]: a Zenoh session in router mode (`fapstream zenoh-router`), for a site
//! without `zenohd` and for the tests: hosts and heads in client or peer mode connect to it,
//! and it routes their publications and queries. It carries no fapstream logic.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::ZenohError;
use super::address::{BusConfig, BusMode};
use super::bus::Bus;

/// How often the router looks at its stop flag.
const POLL: Duration = Duration::from_millis(50);

/// Opens a router session on `config` (its mode forced to router), calls `ready` with the
/// session's Zenoh id, and holds it open until `stop` is set or `duration` has passed.
pub fn run_router(
    config: &BusConfig,
    stop: &AtomicBool,
    duration: Option<Duration>,
    ready: impl FnOnce(&str),
) -> Result<(), ZenohError> {
    let config = BusConfig {
        mode: Some(BusMode::Router),
        ..config.clone()
    };
    let bus = Bus::open(&config)?;
    ready(bus.zid());
    let started = Instant::now();
    while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| started.elapsed() < d) {
        std::thread::sleep(POLL);
    }
    drop(bus);
    Ok(())
}
