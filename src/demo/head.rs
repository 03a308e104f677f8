//! The demo's head: the built-in six-channel profile (`examples/heads/demo6.toml`) on the
//! simulated servos of [`crate::sim::SimHead`], driven with the frames the loopback peer
//! received, as bytes through the firmware's receive path.

use fapstream_protocol::device::{self, Handled};
use fapstream_protocol::message::{Body, MAX_MESSAGE_LEN, Message};

use super::{DemoError, check};
use crate::head::Profile;
use crate::sim::SimHead;
use crate::sim::head::HeadEvent;
use crate::sim::link::{Payload, Transport};

/// The built-in demo head.
const DEMO_PROFILE: &str = include_str!("../../examples/heads/demo6.toml");

/// The demo head's profile (`examples/heads/demo6.toml`, built in): jaw, both lip corners
/// (stretch + raise), both cheeks and head pitch, servo pulse widths in µs (1000..2000,
/// neutral 1500), answering to `head_id`.
pub fn demo_profile(head_id: u8) -> Result<Profile, DemoError> {
    let mut profile = Profile::parse(
        DEMO_PROFILE,
        "examples/heads/demo6.toml (built in)",
        &crate::fap::number_by_name,
    )?;
    profile.head_id = head_id;
    Ok(profile)
}

fn encode(m: &Message) -> Result<Vec<u8>, DemoError> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).map_err(|source| DemoError::Protocol {
        what: format!("encode seq {}", m.header.seq),
        source,
    })?;
    Ok(buf[..n].to_vec())
}

/// Plays `msgs` into the demo's simulated head (the host-side head with simulated servos) at
/// `rate` Hz of its clock, as bytes through the firmware's receive path, checking that each
/// frame is applied and that the head's Telemetry round-trips; returns the profile and the
/// commanded positions after each frame.
pub fn drive_head(
    msgs: &[Message],
    head_id: u8,
    rate: u16,
) -> Result<(Profile, Vec<Vec<f32>>), DemoError> {
    let profile = demo_profile(head_id)?;
    let mut head = SimHead::new(profile.clone(), Transport::Datagram { bitrate: None })?;
    let period_us = 1_000_000 / u64::from(rate.max(1));
    let mut out = Vec::with_capacity(msgs.len());
    let mut replies = Vec::new();
    let mut events = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        let now = i as u64 * period_us;
        events.clear();
        head.receive_payload(&Payload::Bytes(encode(m)?), now, &mut events, &mut replies);
        check(
            matches!(
                events.as_slice(),
                [HeadEvent::Decoded { handled, .. }]
                    if matches!(**handled, Handled::Frame(device::ApplyOutcome::Applied))
            ),
            || format!("frame {i} not applied: {events:?}"),
        )?;
        head.advance(now + period_us - 1, &mut replies);
        out.push(head.commanded().collect());
    }
    // Telemetry goes back through the same encoder.
    let t = replies
        .iter()
        .rev()
        .find(|r| matches!(r.body, Body::Telemetry(_)))
        .ok_or_else(|| DemoError::Check("the simulated head sent no Telemetry".into()))?;
    let bytes = head.encode_reply(t).map_err(|source| DemoError::Protocol {
        what: "encoding the head's Telemetry".into(),
        source,
    })?;
    check(Message::decode(&bytes).as_ref() == Ok(t), || {
        "telemetry round trip".into()
    })?;
    Ok((profile, out))
}

/// The head's report: its channels, then the commanded positions of five frames across
/// the cycle.
pub fn report(profile: &Profile, positions: &[Vec<f32>]) -> Vec<String> {
    let names: Vec<&str> = profile.channels.iter().map(|c| c.name.as_str()).collect();
    let mut lines = vec![format!(
        "simulated head {} (device core, {} servo channels in µs: {}):",
        profile.name,
        names.len(),
        names.join(", ")
    )];
    let n = positions.len();
    if n == 0 {
        return lines;
    }
    for i in [0, n / 4, n / 2, 3 * n / 4, n - 1] {
        let p: Vec<String> = positions[i].iter().map(|x| format!("{x:7.1}")).collect();
        lines.push(format!("  frame {i:>4}: {}", p.join(" ")));
    }
    lines
}
