//! Link addresses: what each scheme's target and parameters mean, validated.
//!
//! | address | parameters |
//! |---|---|
//! | `udp://HOST:PORT` | `head`, `hb`, `key`, `tm`, `keyfile`, `key_id` |
//! | `serial:///dev/ttyX` | `baud` (default 115200), `head`, `hb`, `key`, `tm`, `keyfile`, `key_id` |
//! | `can://IFACE` | `fd` (0 classic, 1 CAN FD; default 0), `node`, `head`, `hb`, `key`, `tm`, `keyfile`, `key_id` |
//! | `file://PATH.fap` | `profile` (`safe`, `xface`, `greta`, `greta69`, `visage`), `masked` (the masked-FAP policy, [`crate::fap::masked`]; default `none`) |
//! | `file://PATH.fba` | `quant` (1..=31, default 1), `intra` (frames between intra frames, default 25) |
//! | `loopback`, `loopback://NAME` | `head`, `hb`, `key`, `tm`, `keyfile`, `key_id` |
//!
//! Session parameters: `head` the head id frames are addressed to (0..=255, default 255 =
//! broadcast); `hb` the heartbeat period in ms (0 = none, else 10..=10000, default 100);
//! `key` the key-frame interval in ms (100..=60000, default 1000); `tm` how often the device
//! is asked to send Telemetry, in ms (0 = never, else 10..=60000, default 1000); `can://`
//! also takes `node`, this host's CAN node id (0..=127, default 0). `keyfile` names a signing
//! key file ([`super::keyfile`]): every message the link sends is signed and every reply
//! verified (`PROTOCOL.md` §10); the file is read (and its permissions checked) when the
//! address is parsed; `key_id` (0..=255) overrides the file's key id. `file://` paths are
//! taken as written: `file://out.fap` is relative, `file:///tmp/out.fap` absolute.
//!
//! This module holds the types and the parameter helpers every scheme's parser shares; each
//! scheme parses its own target in its file, and [`super::scheme`] picks the parser.

use std::path::PathBuf;

use super::keyfile::{self, LinkKey};
use crate::fap::text::Profile;
use crate::sink::{Address, AddressError};

/// The protocol-session parameters every protocol link takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SessionParams {
    /// Head id in the header (255 = broadcast).
    pub head_id: u8,
    /// Heartbeat period in ms; 0 = no heartbeats.
    pub heartbeat_ms: u32,
    /// A key frame at least this often, in ms.
    pub key_interval_ms: u32,
    /// How often the host asks the device for Telemetry, in ms (0 = never).
    pub telemetry_ms: u32,
    /// The signing key (`keyfile=`): sign every message, verify every reply. `None`:
    /// unsigned operation, and signed replies are rejected (`PROTOCOL.md` §10.2, V3).
    pub signing: Option<LinkKey>,
}

impl Default for SessionParams {
    fn default() -> Self {
        SessionParams {
            head_id: super::wire::BROADCAST_HEAD,
            heartbeat_ms: 100,
            key_interval_ms: 1000,
            telemetry_ms: 1000,
            signing: None,
        }
    }
}

/// CAN parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CanParams {
    /// CAN FD (64-byte frames, bit-rate switch) rather than classic CAN.
    pub fd: bool,
    /// This host's node id on the bus (0..=127, `PROTOCOL.md` §7.1): two hosts on one bus
    /// use different ids.
    pub node: u8,
}

/// The kind of recording a `file://` address makes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FileFormat {
    /// `.fap` text, through the FAP layer's crash-safe recorder, in this dialect.
    Fap {
        /// The writer profile.
        profile: Profile,
        /// What masked-off FAPs are written as (`masked=`).
        masked: crate::fap::masked::MaskedPolicy,
    },
    /// The binary MPEG-4 FBA stream.
    Fba {
        /// Global FAP quantiser 1..=31.
        quant: u8,
        /// An intra frame at least every this many frames (0 = only when needed).
        intra: u32,
    },
}

/// A validated link address.
#[derive(Clone, Debug, PartialEq)]
pub enum LinkAddress {
    /// `udp://HOST:PORT`.
    Udp {
        /// `HOST:PORT` as given (resolved when the link opens).
        target: String,
        /// Session parameters.
        session: SessionParams,
    },
    /// `serial://PATH`.
    Serial {
        /// The port's path.
        path: PathBuf,
        /// Baud rate (bits per second; 10 bits per byte on the wire, 8N1).
        baud: u32,
        /// Session parameters.
        session: SessionParams,
    },
    /// `can://IFACE`.
    Can {
        /// The network interface (`can0`, `vcan0`).
        iface: String,
        /// Classic or FD.
        can: CanParams,
        /// Session parameters.
        session: SessionParams,
    },
    /// `file://PATH.fap` or `file://PATH.fba`.
    File {
        /// The file to create.
        path: PathBuf,
        /// Which recording.
        format: FileFormat,
    },
    /// `loopback` or `loopback://NAME`.
    Loopback {
        /// The endpoint's name (`default` for a bare `loopback`).
        name: String,
        /// Session parameters.
        session: SessionParams,
    },
}

/// The parameters every protocol link takes.
pub const SESSION_KEYS: [&str; 6] = ["head", "hb", "key", "tm", "keyfile", "key_id"];

/// `extra` and the session parameters.
pub(super) fn keys(extra: &[&'static str]) -> Vec<&'static str> {
    let mut k = extra.to_vec();
    k.extend(SESSION_KEYS);
    k
}

/// `v` if it is within `lo..=hi`, else a bad value of `key`.
pub(super) fn in_range(
    a: &Address,
    key: &str,
    v: u32,
    lo: u32,
    hi: u32,
) -> Result<u32, AddressError> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(a.bad_value(key, &v.to_string(), &format!("must be {lo}..={hi}")))
    }
}

/// The session parameters of `a` (defaults for the absent ones).
pub fn session(a: &Address) -> Result<SessionParams, AddressError> {
    let mut s = SessionParams::default();
    if let Some(h) = a.param::<u8>("head")? {
        s.head_id = h;
    }
    if let Some(hb) = a.param::<u32>("hb")? {
        s.heartbeat_ms = if hb == 0 {
            0
        } else {
            in_range(a, "hb", hb, 10, 10_000)?
        };
    }
    if let Some(k) = a.param::<u32>("key")? {
        s.key_interval_ms = in_range(a, "key", k, 100, 60_000)?;
    }
    if let Some(t) = a.param::<u32>("tm")? {
        s.telemetry_ms = if t == 0 {
            0
        } else {
            in_range(a, "tm", t, 10, 60_000)?
        };
    }
    let key_id = a.param::<u8>("key_id")?;
    match a.raw_param("keyfile") {
        Some("") => return Err(a.bad_value("keyfile", "", "expected the path of a key file")),
        Some(path) => {
            let key = keyfile::load(std::path::Path::new(path), key_id)
                .map_err(|e| a.bad_value("keyfile", path, &crate::error_text::chain(&e)))?;
            s.signing = Some(key);
        }
        None if key_id.is_some() => {
            return Err(a.bad_value(
                "key_id",
                a.raw_param("key_id").unwrap_or(""),
                "key_id needs keyfile=PATH",
            ));
        }
        None => {}
    }
    Ok(s)
}

/// A 0/1 parameter.
pub(super) fn flag(a: &Address, key: &str) -> Result<Option<bool>, AddressError> {
    match a.raw_param(key) {
        None => Ok(None),
        Some("1" | "true" | "yes") => Ok(Some(true)),
        Some("0" | "false" | "no") => Ok(Some(false)),
        Some(v) => Err(a.bad_value(key, v, "expected 0 or 1")),
    }
}

impl LinkAddress {
    /// The session parameters, for protocol links (`None` for files).
    pub fn session(&self) -> Option<SessionParams> {
        match self {
            LinkAddress::Udp { session, .. }
            | LinkAddress::Serial { session, .. }
            | LinkAddress::Can { session, .. }
            | LinkAddress::Loopback { session, .. } => Some(*session),
            LinkAddress::File { .. } => None,
        }
    }
}
