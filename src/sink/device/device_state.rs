//! What a protocol link knows of the device at its far end, as one typed verdict
//! ([`DeviceState`]): the device answered (its identity), is silent (and what was seen
//! instead), refuses (why), or its replies fail this host's signature checks (by reason).
//!
//! The link worker gathers [`LinkEvidence`] as messages arrive (`link::evidence`);
//! [`DeviceState::judge`] turns it into the verdict that the status line, the summary (text
//! and `--json`) and the exit code of `stream` and `play` use.

use std::fmt;

use serde::Serialize;

use super::{AuthRejections, DeviceReport};

/// Device mode codes (`PROTOCOL.md` §5.8) in which a device refuses the stream.
const MODE_PARKED: u8 = 3;
const MODE_EMERGENCY_STOP: u8 = 4;

/// What a protocol link saw of its device, beyond the device's own messages (kept in
/// [`DeviceReport::link`]; absent for sinks that are not protocol links).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinkEvidence {
    /// The head id in the header of the device's latest verified Hello.
    pub head_id: Option<u8>,
    /// Whether a verified device Hello carried this host's session (the device adopted it).
    pub adopted: bool,
    /// The session a verified device Hello carried when it was not ours (0: none adopted).
    pub other_session: Option<u32>,
    /// The device's latest reported mode (Heartbeat, Telemetry or CommandAck).
    pub mode: Option<u8>,
    /// Whether, after adopting this session, the device reported a mode in which it takes
    /// the stream (idle, following, watchdog).
    pub accepting_seen: bool,
    /// ICMP port-unreachable reports (UDP: nothing listening at the far end).
    pub port_unreachable: u64,
    /// Whether the link signs while addressing every head (no `head=`): a keyed device
    /// answers no broadcast Hello (`PROTOCOL.md` §10.3 D1), so a refused host is never told
    /// the identity or the replay floor to sign for (§10.4 P5). `Some(true)` when its key
    /// file names the device, `Some(false)` when it does not.
    pub keyed_broadcast: Option<bool>,
    /// Messages dropped because nothing is attached to the far end (a loopback link with no
    /// simulated head).
    pub no_peer: u64,
    /// The latest refusal.
    pub refusal: Option<Refusal>,
    /// Refusals seen (command refusals, sessions not adopted).
    pub refusals: u64,
    /// Frames sent later than the device's playout delay after their intended time (the
    /// device releases them late or drops them, `PROTOCOL.md` §11.2 P3).
    pub late_for_playout: u64,
    /// The largest time from a frame's intended time to its hand-over to the link, µs.
    pub max_send_lag_us: u64,
}

impl LinkEvidence {
    /// Records a mode report from the device.
    pub fn mode_reported(&mut self, mode: u8) {
        self.mode = Some(mode);
        if self.adopted && !refusing_mode(mode) {
            self.accepting_seen = true;
        }
    }

    /// Records a refusal.
    pub fn refused(&mut self, refusal: Refusal) {
        self.refusal = Some(refusal);
        self.refusals += 1;
    }
}

fn refusing_mode(mode: u8) -> bool {
    mode == MODE_PARKED || mode == MODE_EMERGENCY_STOP
}

/// Why a device refuses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Refusal {
    /// A CommandAck refused a command (`result`: the AckResult's name).
    Command {
        /// The command's code.
        command: u8,
        /// The AckResult (`Stale`, `NotPermitted`, `WrongSession`, `Unauthenticated`, ...).
        result: AckRefusal,
        /// The device's mode afterwards.
        mode: u8,
        /// Whether the answer passed this host's signature check (an unsigned refusal on a
        /// keyed link is reported but acted on in nothing).
        verified: bool,
    },
    /// The device's Hello carries another session than ours (it has not adopted this one).
    SessionNotAdopted {
        /// The session it has adopted (0: none).
        adopted: u32,
    },
    /// The device reports a mode in which it ignores the stream.
    Mode {
        /// `emergency_stop` or `parked`.
        mode: StopMode,
    },
}

/// A refusing AckResult.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AckRefusal {
    /// Older than the last command carried out.
    Stale,
    /// Not permitted in the device's mode.
    NotPermitted,
    /// The device has not adopted the command's session.
    WrongSession,
    /// Not signed, or not correctly.
    Unauthenticated,
    /// A Resume naming another stop than the device's current one.
    WrongStop,
    /// A result code this host does not name.
    Other(u8),
}

impl AckRefusal {
    /// The refusal of AckResult code `code`; `None` for Accepted (0) and Duplicate (1).
    pub fn from_code(code: u8) -> Option<AckRefusal> {
        Some(match code {
            0 | 1 => return None,
            2 => AckRefusal::Stale,
            3 => AckRefusal::NotPermitted,
            4 => AckRefusal::WrongSession,
            5 => AckRefusal::Unauthenticated,
            6 => AckRefusal::WrongStop,
            c => AckRefusal::Other(c),
        })
    }
}

/// A mode in which a device ignores the stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopMode {
    /// Mode 4.
    EmergencyStop,
    /// Mode 3 (go to neutral).
    Parked,
}

/// Who the device is, from its Hello.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct DeviceIdentity {
    /// The head id of its Hello's header.
    pub head_id: u8,
    /// Vendor id.
    pub vendor_id: u16,
    /// Model id.
    pub model_id: u16,
    /// Unique id, 16 hex digits.
    pub unique_id: String,
    /// Firmware version `a.b.c`.
    pub firmware: String,
}

/// What a silent link saw instead of an answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(tag = "seen", rename_all = "snake_case")]
pub enum Silence {
    /// Nothing at all came back.
    Nothing,
    /// Nothing came back to a signing link that addresses every head (no `head=`): a keyed
    /// device answers no broadcast Hello, so the host cannot learn why it is refused.
    KeyedBroadcast {
        /// Whether its key file names the device (else the identity is unknown too).
        device_known: bool,
    },
    /// Nothing is attached to the far end of the link (a loopback link with no simulated
    /// head: `loopback?profile=FILE` attaches one).
    NoPeer {
        /// Messages dropped for it.
        dropped: u64,
    },
    /// ICMP port unreachable: nothing listens at the far end (UDP).
    PortUnreachable {
        /// Reports seen.
        count: u64,
    },
    /// Only bytes that did not decode (bad CRC, bad framing).
    Undecodable {
        /// Messages rejected.
        rejected: u64,
    },
    /// The link is down (being reopened).
    LinkDown {
        /// Times it was reopened.
        reconnects: u64,
    },
}

/// The verdict on one device link.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum DeviceState {
    /// The device adopted this host's session (a verified Hello; or, when every Hello
    /// answer was lost, verified Telemetry, Heartbeats or acks it sends since ours asked for
    /// them) and did not refuse the stream for the whole time.
    Answered {
        /// Its identity (`None`: its Hello never arrived).
        identity: Option<DeviceIdentity>,
        /// Its latest mode, if it reported one.
        mode: Option<u8>,
        /// The playout delay it announced, ms (0: applies frames on arrival).
        playout_delay_ms: u16,
        /// Its latest refusal, if any (a command refused, a stop now in force).
        refusal: Option<Refusal>,
    },
    /// Nothing verified came back.
    Silent {
        /// What was seen instead.
        #[serde(flatten)]
        seen: Silence,
    },
    /// The device answered only to refuse.
    Refused {
        /// Why (the latest refusal).
        #[serde(flatten)]
        refusal: Refusal,
        /// Of its replies, those rejected by signature checking.
        signature_rejections: u64,
    },
    /// Its replies fail this host's signature checks.
    FailsSignatures {
        /// By reason.
        rejected: AuthRejections,
    },
}

impl DeviceState {
    /// The verdict on a protocol link from what its device said (`None`: not a protocol
    /// link). `link_down`: the sink runs with its link down; `reconnects` the sink's.
    pub fn judge(d: &DeviceReport, link_down: bool, reconnects: u64) -> Option<DeviceState> {
        let ev = d.link.as_ref()?;
        let refusing_now = ev.mode.filter(|&m| refusing_mode(m)).map(stop_mode);
        // Verified traffic without a Hello of ours: the Hello answers were lost, but the
        // device talks to this host in a mode that takes the stream.
        let talks = !ev.adopted
            && ev.other_session.is_none_or(|s| s == 0)
            && ev.refusal.is_none()
            && d.messages > 0
            && ev.mode.is_some_and(|m| !refusing_mode(m));
        if talks || ev.adopted && (ev.accepting_seen || ev.mode.is_none() || refusing_now.is_none())
        {
            let identity = d.hello.as_ref().map(|h| {
                let id = h.identity;
                DeviceIdentity {
                    head_id: ev.head_id.unwrap_or(0),
                    vendor_id: id.vendor_id,
                    model_id: id.model_id,
                    unique_id: format!("{:016x}", id.unique_id),
                    firmware: format!("{}.{}.{}", id.firmware[0], id.firmware[1], id.firmware[2]),
                }
            });
            return Some(DeviceState::Answered {
                identity,
                mode: ev.mode,
                playout_delay_ms: d.hello.map_or(0, |h| h.playout_delay_ms),
                refusal: refusing_now
                    .map(|mode| Refusal::Mode { mode })
                    .or(ev.refusal),
            });
        }
        let refusal = match refusing_now {
            Some(mode) if ev.adopted => Some(Refusal::Mode { mode }),
            _ => ev.refusal,
        };
        if let Some(refusal) = refusal {
            return Some(DeviceState::Refused {
                refusal,
                signature_rejections: d.auth.total(),
            });
        }
        if d.auth.total() > 0 {
            return Some(DeviceState::FailsSignatures { rejected: d.auth });
        }
        let seen = if ev.no_peer > 0 {
            Silence::NoPeer {
                dropped: ev.no_peer,
            }
        } else if ev.port_unreachable > 0 {
            Silence::PortUnreachable {
                count: ev.port_unreachable,
            }
        } else if link_down {
            Silence::LinkDown { reconnects }
        } else if d.rejected > 0 {
            Silence::Undecodable {
                rejected: d.rejected,
            }
        } else if let Some(device_known) = ev.keyed_broadcast {
            Silence::KeyedBroadcast { device_known }
        } else {
            Silence::Nothing
        };
        Some(DeviceState::Silent { seen })
    }

    /// A few words for a status line: `head 3 ok`, `SILENT (ICMP)`, `REFUSED
    /// (Unauthenticated)`, `BAD SIGNATURES (bad tag 15)`.
    pub fn brief(&self) -> String {
        match self {
            DeviceState::Answered {
                identity, refusal, ..
            } => {
                let head = identity
                    .as_ref()
                    .map_or_else(|| "?".to_string(), |i| i.head_id.to_string());
                match refusal {
                    Some(Refusal::Mode { mode }) => format!("head {head} {mode}"),
                    _ => format!("head {head} ok"),
                }
            }
            DeviceState::Silent { seen } => match seen {
                Silence::NoPeer { .. } => "SILENT (nothing attached)".into(),
                Silence::KeyedBroadcast { .. } => "SILENT (keyed broadcast)".into(),
                Silence::PortUnreachable { .. } => "SILENT (ICMP unreachable)".into(),
                Silence::LinkDown { .. } => "SILENT (link down)".into(),
                Silence::Undecodable { .. } => "SILENT (undecodable)".into(),
                Silence::Nothing => "SILENT".into(),
            },
            DeviceState::Refused { refusal, .. } => match refusal {
                Refusal::Command { result, .. } => format!("REFUSED ({result})"),
                Refusal::SessionNotAdopted { .. } => "REFUSED (session)".into(),
                Refusal::Mode { mode } => format!("REFUSED ({mode})"),
            },
            DeviceState::FailsSignatures { rejected } => {
                format!("BAD SIGNATURES ({})", rejected.total())
            }
        }
    }

    /// Whether the device answered.
    pub fn answered(&self) -> bool {
        matches!(self, DeviceState::Answered { .. })
    }

    /// Whether this link fails a run: it never answered, refused, or failed our signatures.
    /// `one_way` excuses silence (a one-way receiver: a plain UDP listener, a player), never
    /// a refusal or failed signatures.
    pub fn fails_run(&self, one_way: bool) -> bool {
        match self {
            DeviceState::Answered { .. } => false,
            DeviceState::Silent { .. } => !one_way,
            DeviceState::Refused { .. } | DeviceState::FailsSignatures { .. } => true,
        }
    }
}

fn stop_mode(mode: u8) -> StopMode {
    if mode == MODE_EMERGENCY_STOP {
        StopMode::EmergencyStop
    } else {
        StopMode::Parked
    }
}

impl fmt::Display for StopMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            StopMode::EmergencyStop => "emergency stop",
            StopMode::Parked => "parked (go to neutral)",
        })
    }
}

impl fmt::Display for AckRefusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AckRefusal::Other(c) => write!(f, "result code {c}"),
            other => write!(f, "{other:?}"),
        }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Command {
                command,
                result,
                mode,
                verified,
            } => write!(
                f,
                "command {command} refused: {result} (mode {mode}{})",
                if *verified { "" } else { ", unverified" }
            ),
            Refusal::SessionNotAdopted { adopted: 0 } => {
                f.write_str("our session not adopted (the device has none)")
            }
            Refusal::SessionNotAdopted { adopted } => {
                write!(
                    f,
                    "our session not adopted (it keeps session {adopted:08x})"
                )
            }
            Refusal::Mode { mode } => write!(f, "in {mode}"),
        }
    }
}

impl fmt::Display for Silence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Silence::Nothing => f.write_str("nothing came back"),
            Silence::KeyedBroadcast {
                device_known: false,
            } => f.write_str(
                "nothing came back; a keyed device answers no broadcast Hello (PROTOCOL.md \
                 §10.3 D1), and with neither `head=` in the address nor `device` in the key file \
                 the identity to sign for cannot be learnt (§10.4 P5): add `head=N` (the head's \
                 id) or make the key file with `fapstream keygen --device HEX`",
            ),
            Silence::KeyedBroadcast { device_known: true } => f.write_str(
                "nothing came back; a keyed device answers no broadcast Hello (PROTOCOL.md \
                 §10.3 D1), so one that refused this host did not say why (often its replay \
                 floor, ahead of this host's clock for 10 minutes after a session, \
                 §10.4 P4): add `head=N` (the head's id) and the host learns the floor from the \
                 device's answer (P5)",
            ),
            Silence::NoPeer { dropped } => write!(
                f,
                "nothing is attached to the loopback link ({dropped} messages dropped): \
                 `loopback?profile=FILE` attaches a simulated head (examples/heads/*.toml)"
            ),
            Silence::PortUnreachable { count } => {
                write!(f, "ICMP port unreachable ×{count}: nothing listens there")
            }
            Silence::Undecodable { rejected } => {
                write!(f, "only {rejected} undecodable replies")
            }
            Silence::LinkDown { reconnects } => {
                write!(f, "the link is down ({reconnects} reconnects)")
            }
        }
    }
}

impl fmt::Display for DeviceState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceState::Answered {
                identity: id,
                mode,
                playout_delay_ms,
                refusal,
            } => {
                match id {
                    Some(id) => write!(
                        f,
                        "answered: head {} vendor {:04x} model {:04x} id {} firmware {}",
                        id.head_id, id.vendor_id, id.model_id, id.unique_id, id.firmware
                    )?,
                    None => f.write_str("answered (its Hello was lost; it sends to us)")?,
                }
                if let Some(m) = mode {
                    write!(f, ", mode {m}")?;
                }
                if *playout_delay_ms > 0 {
                    write!(f, ", playout delay {playout_delay_ms} ms")?;
                }
                match refusal {
                    Some(r) => write!(f, "; now {r}"),
                    None => Ok(()),
                }
            }
            DeviceState::Silent { seen } => write!(f, "SILENT: {seen}"),
            DeviceState::Refused {
                refusal,
                signature_rejections,
            } => {
                write!(f, "REFUSED: {refusal}")?;
                match signature_rejections {
                    0 => Ok(()),
                    n => write!(f, "; {n} replies failed our signature check"),
                }
            }
            DeviceState::FailsSignatures { rejected: r } => write!(
                f,
                "FAILS OUR SIGNATURES: {} replies rejected (unsigned {}, unknown key {}, replayed {}, bad tag {}, unverifiable {})",
                r.total(),
                r.unsigned,
                r.unknown_key,
                r.replayed,
                r.bad_tag,
                r.unverifiable
            ),
        }
    }
}
