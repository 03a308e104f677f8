//! `zenoh://[USER:PASSWORD@]fapstream/<head>/frames?connect=tcp/HOST:7447`: the key a stream is
//! published on and how the Zenoh session is configured.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `connect` | endpoints to connect to, comma-separated (`tcp/127.0.0.1:7447`) | none |
//! | `listen` | endpoints to listen on, comma-separated (`tcp/0.0.0.0:7447`) | none |
//! | `config` | a Zenoh configuration file (JSON5), read before the other parameters apply | built-in defaults |
//! | `mode` | `peer` or `client` (a client needs a router) | `peer` (or the file's) |
//! | `scouting` | `on`: multicast scouting (discovery on the LAN) | off |
//! | `express` | `on`: each message leaves at once in a batch of its own; `off`: Zenoh may batch messages under back-pressure | on |
//!
//! `USER:PASSWORD@` is Zenoh's user/password authentication (`transport/auth/usrpwd`); the
//! far end (a router or a listening peer) checks it against its dictionary file. The key must
//! end in `/frames`; its `/telemetry` and `/control` siblings are derived from it, wildcards
//! included (`fapstream/*/frames` drives every head, `fapstream/*/telemetry` hears them all).

use std::path::PathBuf;

use super::ZenohError;
use crate::sink::{Address, AddressError};

/// The parameters of the Zenoh session itself (every zenoh address takes them).
pub const BUS_KEYS: [&str; 5] = ["connect", "listen", "config", "mode", "scouting"];
/// The parameters of the address's own publications (every zenoh address takes them).
pub const PUBLISH_KEYS: [&str; 1] = ["express"];

/// The Zenoh role of the session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BusMode {
    /// A peer: talks to other peers directly and to routers.
    Peer,
    /// A client: everything goes through the router it connects to.
    Client,
    /// A router (used in tests and by a site's own gateway).
    Router,
}

impl BusMode {
    fn as_str(self) -> &'static str {
        match self {
            BusMode::Peer => "peer",
            BusMode::Client => "client",
            BusMode::Router => "router",
        }
    }
}

/// How to open one Zenoh session; links with equal configurations share one session
/// ([`super::Bus`]).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Default)]
pub struct BusConfig {
    /// `peer` / `client`; `None`: the file's, else peer.
    pub mode: Option<BusMode>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Endpoints to listen on.
    pub listen: Vec<String>,
    /// A Zenoh configuration file.
    pub config_file: Option<PathBuf>,
    /// Multicast scouting on.
    pub scouting: bool,
    /// User/password authentication.
    pub user: Option<String>,
    /// The password that goes with [`BusConfig::user`].
    pub password: Option<String>,
}

/// First and longest delay between attempts to reach a connect endpoint (a router that
/// restarts is found again within the longest).
const RETRY_FIRST_MS: u32 = 100;
const RETRY_MAX_MS: u32 = 1000;
/// Batches the real-time priority's send queue holds per peer (Zenoh's most; its default is
/// 2). Express messages take a batch each, so a short stall of the sending task on a busy
/// machine would otherwise drop frames even on loopback; a slow peer still only drops.
const REAL_TIME_QUEUE: u32 = 16;
/// How long a publication waits for a free batch before it is dropped, µs (Zenoh's default:
/// 1000): with [`REAL_TIME_QUEUE`], express frames at 500 Hz outlast a 37-ms stall of Zenoh's
/// sending task. Waited once per congestion: a congested queue then drops at once until a
/// batch comes back, so a stopped peer costs the bus thread this once, not per message.
const WAIT_BEFORE_DROP_US: u32 = 5000;

impl BusConfig {
    /// A peer that listens on `endpoint` (tests, a head's own computer).
    pub fn listening(endpoint: &str) -> BusConfig {
        BusConfig {
            listen: vec![endpoint.to_string()],
            ..BusConfig::default()
        }
    }

    /// A peer that connects to `endpoint`.
    pub fn connecting(endpoint: &str) -> BusConfig {
        BusConfig {
            connect: vec![endpoint.to_string()],
            ..BusConfig::default()
        }
    }

    /// The Zenoh configuration: the file's (if any), then mode, endpoints, scouting and
    /// credentials from here, and fapstream's queue and retry settings where the file leaves
    /// Zenoh's defaults.
    pub fn to_zenoh(&self) -> Result<zenoh::Config, ZenohError> {
        let mut c = match &self.config_file {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| ZenohError::Config(format!("{}: {e}", path.display())))?,
            None => zenoh::Config::default(),
        };
        // fapstream's settings, each unless the file chose its own (differs from Zenoh's).
        let defaults = zenoh::Config::default();
        let tuned: Vec<(&str, String)> = [
            (
                "transport/link/tx/queue/size/real_time",
                REAL_TIME_QUEUE.to_string(),
            ),
            (
                "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
                WAIT_BEFORE_DROP_US.to_string(),
            ),
            // `connect/retry` is absent from the default configuration: set it whole.
            (
                "connect/retry",
                format!(
                    "{{period_init_ms: {RETRY_FIRST_MS}, period_max_ms: {RETRY_MAX_MS}, period_increase_factor: 2}}"
                ),
            ),
        ]
        .into_iter()
        .filter(|(key, _)| c.get_json(key).ok() == defaults.get_json(key).ok())
        .collect();
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| ZenohError::Config(format!("{key} = {value}: {e}")))
        };
        let json = |v: &str| serde_json::Value::String(v.to_string()).to_string();
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        match (self.mode, &self.config_file) {
            (Some(m), _) => set("mode", json(m.as_str()))?,
            (None, None) => set("mode", json("peer"))?,
            (None, Some(_)) => {}
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", list(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", list(&self.listen))?;
        }
        set("scouting/multicast/enabled", self.scouting.to_string())?;
        for (key, value) in tuned {
            set(key, value)?;
        }
        if let Some(user) = &self.user {
            set("transport/auth/usrpwd/user", json(user))?;
            set(
                "transport/auth/usrpwd/password",
                json(self.password.as_deref().unwrap_or("")),
            )?;
        }
        Ok(c)
    }

    /// Reads the bus parameters of `a` (see the module docs); no I/O (a `config` file is
    /// read when the session opens).
    pub fn from_address(a: &Address) -> Result<BusConfig, AddressError> {
        let endpoints = |key: &str| -> Result<Vec<String>, AddressError> {
            let Some(v) = a.raw_param(key) else {
                return Ok(Vec::new());
            };
            let list: Vec<String> = v.split(',').map(str::to_string).collect();
            for e in &list {
                let ok = e
                    .split_once('/')
                    .is_some_and(|(proto, rest)| !proto.is_empty() && !rest.is_empty());
                if !ok {
                    return Err(a.bad_value(
                        key,
                        e,
                        "expected a Zenoh endpoint such as tcp/127.0.0.1:7447",
                    ));
                }
            }
            Ok(list)
        };
        let mode = match a.raw_param("mode") {
            None => None,
            Some("peer") => Some(BusMode::Peer),
            Some("client") => Some(BusMode::Client),
            Some(m) => return Err(a.bad_value("mode", m, "expected peer or client")),
        };
        let scouting = match a.raw_param("scouting") {
            None | Some("off") => false,
            Some("on") => true,
            Some(s) => return Err(a.bad_value("scouting", s, "expected on or off")),
        };
        Ok(BusConfig {
            mode,
            connect: endpoints("connect")?,
            listen: endpoints("listen")?,
            config_file: a.raw_param("config").map(PathBuf::from),
            scouting,
            user: a.user().map(str::to_string),
            password: a.password().map(str::to_string),
        })
    }
}

/// A parsed `zenoh://` address: its keys and its session.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ZenohAddress {
    /// Where the host publishes (`fapstream/head1/frames`).
    pub frames: String,
    /// Where the head publishes (`fapstream/head1/telemetry`).
    pub telemetry: String,
    /// Where control queries go (`fapstream/head1/control`).
    pub control: String,
    /// Publications sent express (`express=on`, the default): not held back for batching.
    pub express: bool,
    /// The session.
    pub bus: BusConfig,
}

impl ZenohAddress {
    /// Parses `a` (scheme `zenoh`), allowing the bus parameters and `extra`.
    pub fn parse(a: &Address, extra: &[&str]) -> Result<ZenohAddress, AddressError> {
        let mut allowed: Vec<&str> = BUS_KEYS.to_vec();
        allowed.extend_from_slice(&PUBLISH_KEYS);
        allowed.extend_from_slice(extra);
        a.expect_keys(&allowed)?;
        let key = a.target();
        let prefix = key.strip_suffix("/frames").filter(|p| !p.is_empty());
        let valid = |k: &str| {
            !k.starts_with('/')
                && !k.ends_with('/')
                && !k.contains("//")
                && !k.chars().any(|c| "#?$ ".contains(c))
        };
        let Some(prefix) = prefix.filter(|p| valid(p)) else {
            return Err(a.bad_value(
                "target",
                key,
                "expected a Zenoh key ending in /frames, e.g. fapstream/head1/frames or fapstream/*/frames",
            ));
        };
        let express = match a.raw_param("express") {
            None | Some("on") => true,
            Some("off") => false,
            Some(v) => return Err(a.bad_value("express", v, "expected on or off")),
        };
        Ok(ZenohAddress {
            frames: key.to_string(),
            telemetry: format!("{prefix}/telemetry"),
            control: format!("{prefix}/control"),
            express,
            bus: BusConfig::from_address(a)?,
        })
    }

    /// Parses the text of a `zenoh://` address (see [`ZenohAddress::parse`]).
    pub fn parse_text(text: &str, extra: &[&str]) -> Result<ZenohAddress, AddressError> {
        let a = Address::parse(text)?;
        if a.scheme() != "zenoh" {
            return Err(a.bad_value("scheme", a.scheme(), "expected zenoh://KEY"));
        }
        ZenohAddress::parse(&a, extra)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_endpoints_are_read() {
        let z = ZenohAddress::parse_text(
            "zenoh://lab:secret@fapstream/head1/frames?connect=tcp/127.0.0.1:7447,tcp/10.0.0.2:7447&mode=client",
            &[],
        )
        .unwrap();
        assert_eq!(z.telemetry, "fapstream/head1/telemetry");
        assert_eq!(z.control, "fapstream/head1/control");
        assert_eq!(z.bus.connect.len(), 2);
        assert_eq!(z.bus.mode, Some(BusMode::Client));
        assert_eq!(z.bus.user.as_deref(), Some("lab"));
        assert!(!z.bus.scouting);
        let c = z.bus.to_zenoh().unwrap();
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert!(
            c.get_json("connect/endpoints")
                .unwrap()
                .contains("10.0.0.2:7447")
        );
    }

    #[test]
    fn a_wildcard_drives_every_head() {
        let z = ZenohAddress::parse_text("zenoh://fapstream/*/frames?scouting=on", &[]).unwrap();
        assert_eq!(z.telemetry, "fapstream/*/telemetry");
        assert!(z.bus.scouting);
        assert!(z.express, "express by default");
        let z = ZenohAddress::parse_text("zenoh://fapstream/h1/frames?express=off", &[]).unwrap();
        assert!(!z.express);
    }

    #[test]
    fn bad_addresses_name_the_field() {
        for (text, field) in [
            ("zenoh://fapstream/head1/telemetry", "target"),
            ("zenoh:///frames", "target"),
            (
                "zenoh://fapstream/head1/frames?connect=127.0.0.1",
                "connect",
            ),
            ("zenoh://fapstream/head1/frames?mode=router", "mode"),
            ("zenoh://fapstream/head1/frames?scouting=yes", "scouting"),
            ("zenoh://fapstream/head1/frames?express=false", "express"),
        ] {
            let e = ZenohAddress::parse_text(text, &[]).unwrap_err().to_string();
            assert!(e.contains(field), "{text}: {e}");
        }
        assert!(ZenohAddress::parse_text("zenoh://fapstream/h/frames?baud=9600", &[]).is_err());
    }
}
