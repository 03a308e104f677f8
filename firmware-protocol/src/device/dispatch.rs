//! Glue between the messages and the device core ([`crate::device`]): Command to
//! [`DeviceCommand`], a device's counters and positions to Telemetry, a device Hello from
//! its calibration, and [`handle`], which applies one decoded message to a [`Head`].

use heapless::Vec;

use crate::device::{ApplyOutcome, Counters, DeviceCommand, Head, Mode};
use crate::fap_set::{FapMask, FapValues};
use crate::message::FapFrame;
use crate::message::{Body, Message};
use crate::message::{Command, Hello, MAX_CHANNELS, Telemetry, TelemetryCounters, capabilities};
use crate::message::{Header, PROTOCOL_VERSION};

impl From<Command> for DeviceCommand {
    fn from(c: Command) -> Self {
        match c {
            Command::GoNeutral => DeviceCommand::GoNeutral,
            Command::EmergencyStop => DeviceCommand::EmergencyStop,
            Command::Resume => DeviceCommand::Resume,
            Command::SetWatchdogTimeout { ms } => DeviceCommand::SetWatchdogTimeout { ms },
        }
    }
}

impl From<DeviceCommand> for Command {
    fn from(c: DeviceCommand) -> Self {
        match c {
            DeviceCommand::GoNeutral => Command::GoNeutral,
            DeviceCommand::EmergencyStop => Command::EmergencyStop,
            DeviceCommand::Resume => Command::Resume,
            DeviceCommand::SetWatchdogTimeout { ms } => Command::SetWatchdogTimeout { ms },
        }
    }
}

impl From<Counters> for TelemetryCounters {
    fn from(c: Counters) -> Self {
        let Counters {
            frames_received,
            frames_applied,
            stale_dropped,
            duplicates_dropped,
            out_of_order,
            frames_missed,
            crc_errors,
            watchdog_trips,
            ignored_estop,
            ignored_parked,
        } = c;
        TelemetryCounters {
            frames_received,
            frames_applied,
            stale_dropped,
            duplicates_dropped,
            out_of_order,
            frames_missed,
            crc_errors,
            watchdog_trips,
            ignored_estop,
            ignored_parked,
        }
    }
}

/// The values a [`Head`] should apply for `frame`. The head holds FAPs absent from a mask;
/// a key frame sends them to neutral, so for a key frame every low-level FAP is listed and
/// the absent ones are 0.
pub fn head_values(frame: &FapFrame) -> FapValues {
    let mut v = frame.values;
    if frame.key_frame {
        for fap in 3..=crate::FAP_COUNT {
            if !v.mask.contains(fap) {
                v.set(fap, 0);
            }
        }
    }
    v
}

/// A Telemetry body for `head`: mode, last applied sequence, counters, and the positions of
/// up to [`MAX_CHANNELS`] channels from `first_channel` on.
pub fn telemetry<const N: usize>(head: &Head<N>, first_channel: u8) -> Telemetry {
    let status = head.status();
    let mut positions = Vec::new();
    for p in head
        .positions()
        .skip(usize::from(first_channel))
        .take(MAX_CHANNELS)
    {
        // `take` bounds the count to the capacity, so `push` cannot fail.
        let _ = positions.push(p);
    }
    Telemetry {
        mode: status.mode.as_u8(),
        last_applied_seq: status.last_applied_seq,
        counters: status.counters.into(),
        first_channel,
        positions,
    }
}

/// A device's Hello: its channel count, the FAPs its calibration uses, its highest rate.
pub fn device_hello<const N: usize>(head: &Head<N>, max_rate_hz: u16) -> Hello {
    let mut faps = FapMask::empty();
    for channel in head.channels() {
        for term in channel.config().terms.as_slice() {
            faps.set(usize::from(term.fap), true);
        }
    }
    Hello {
        min_version: PROTOCOL_VERSION,
        max_version: PROTOCOL_VERSION,
        channel_count: u8::try_from(head.channel_count()).unwrap_or(u8::MAX),
        max_rate_hz,
        capabilities: capabilities::FAP_FRAMES | capabilities::TELEMETRY,
        faps_supported: faps,
    }
}

/// What [`handle`] did with a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handled {
    /// A FapFrame was offered to the head; what became of it.
    Frame(ApplyOutcome),
    /// A command was carried out; the mode afterwards.
    Command(Mode),
    /// A host Hello: the sequence history was reset and its stream rate taken.
    Hello,
    /// ChannelTargets were offered to the head; what became of them.
    Targets(ApplyOutcome),
    /// A heartbeat: its sequence number was noted, so it is not counted as a gap.
    Heartbeat,
    /// Nothing for the device core to do (messages from devices, or for another head).
    Ignored,
}

/// Applies one decoded message from the host to `head` at `now_us`. Messages for another
/// head (neither its id `head_id` nor broadcast) are ignored.
pub fn handle<const N: usize>(
    head: &mut Head<N>,
    head_id: u8,
    msg: &Message,
    now_us: u64,
) -> Handled {
    let h = &msg.header;
    if h.from_device || (h.head_id != head_id && h.head_id != crate::message::BROADCAST_HEAD) {
        return Handled::Ignored;
    }
    match &msg.body {
        Body::FapFrame(f) => {
            Handled::Frame(head.apply(h.seq, h.timestamp_us, &head_values(f), now_us))
        }
        Body::Command(c) => {
            // Every valid message from the host is noted, so it is never counted as a gap.
            head.note_sequence(h.seq);
            Handled::Command(head.command((*c).into(), now_us))
        }
        Body::Hello(hello) => {
            head.reset_sequence();
            head.set_frame_rate_hz(u32::from(hello.max_rate_hz));
            Handled::Hello
        }
        Body::ChannelTargets(t) => Handled::Targets(head.apply_targets(
            h.seq,
            h.timestamp_us,
            usize::from(t.first_channel),
            &t.targets,
            now_us,
        )),
        Body::Heartbeat(_) => {
            head.note_sequence(h.seq);
            Handled::Heartbeat
        }
        Body::Telemetry(_) => Handled::Ignored,
    }
}

/// A Telemetry message from `head` with header fields `header` (its `from_device` is set).
pub fn telemetry_message<const N: usize>(head: &Head<N>, mut header: Header) -> Message {
    header.from_device = true;
    Message::new(header, Body::Telemetry(telemetry(head, 0)))
}
