//! What a protocol link's worker records of its device for the verdict
//! ([`crate::sink::DeviceState`]): whether a verified Hello adopted our session, the modes
//! the device reported, its refusals, ICMP reports, and how late frames left for a device
//! with a playout delay.

use std::time::Duration;

use super::wire::{Body, CommandAck, Message};
use crate::sink::{AckRefusal, DeviceReport, LinkEvidence, Refusal};

fn evidence(d: &mut DeviceReport) -> &mut LinkEvidence {
    d.link.get_or_insert_with(LinkEvidence::default)
}

/// A verified message from the device (`session`: this host's session id).
pub(crate) fn verified(d: &mut DeviceReport, m: &Message, session: u32) {
    let ev = evidence(d);
    match &m.body {
        Body::Hello(h) => {
            ev.head_id = Some(m.header.head_id);
            if h.session == session {
                // A new adoption supersedes the refusals before it.
                ev.adopted = true;
                ev.other_session = None;
                ev.refusal = None;
            } else {
                ev.other_session = Some(h.session);
                // Session 0: the device announces itself with none adopted yet (after a
                // start or restart), which is not a refusal.
                if h.session != 0 {
                    ev.refused(Refusal::SessionNotAdopted { adopted: h.session });
                }
            }
        }
        Body::Heartbeat(h) => ev.mode_reported(h.state),
        Body::Telemetry(t) => ev.mode_reported(t.mode),
        Body::CommandAck(ack) => {
            ev.mode_reported(ack.mode);
            if let Some(r) = refusal(ack, true) {
                ev.refused(r);
            }
        }
        _ => {}
    }
}

/// A refusal the device sent without a valid signature on a keyed link: reported as what
/// it says, marked unverified, acted on in nothing.
pub(crate) fn unverified_refusal(d: &mut DeviceReport, ack: &CommandAck) {
    if let Some(r) = refusal(ack, false) {
        evidence(d).refused(r);
    }
}

fn refusal(ack: &CommandAck, verified: bool) -> Option<Refusal> {
    AckRefusal::from_code(ack.result as u8).map(|result| Refusal::Command {
        command: ack.code,
        result,
        mode: ack.mode,
        verified,
    })
}

/// The link signs and addresses every head; `device_known`: its key file names the device.
/// A keyed device answers no broadcast Hello (`PROTOCOL.md` §10.3 D1), so a refused host
/// is not told the identity or the floor to sign for (§10.4 P5).
pub(crate) fn keyed_broadcast(d: &mut DeviceReport, device_known: bool) {
    evidence(d).keyed_broadcast = Some(device_known);
}

/// A message dropped because nothing is attached to the far end (a loopback link).
pub(crate) fn no_peer(d: &mut DeviceReport) {
    evidence(d).no_peer += 1;
}

/// An ICMP port-unreachable report (UDP).
pub(crate) fn port_unreachable(d: &mut DeviceReport) {
    evidence(d).port_unreachable += 1;
}

/// A frame handed to the link `lag` after its intended time, to a device with a playout
/// delay of `delay_ms` (0: none): past the delay, the device releases it late or drops it
/// (`PROTOCOL.md` §11.2 P3).
pub(crate) fn frame_lag(d: &mut DeviceReport, lag: Duration, delay_ms: u16) {
    let ev = evidence(d);
    let lag_us = lag.as_micros().min(u128::from(u64::MAX)) as u64;
    ev.max_send_lag_us = ev.max_send_lag_us.max(lag_us);
    if delay_ms > 0 && lag_us > u64::from(delay_ms) * 1000 {
        ev.late_for_playout += 1;
    }
}
