//! ChannelTargets and Telemetry (`PROTOCOL.md` §5.4, §5.8): the two bodies that carry one
//! f32 per actuator channel.

use heapless::Vec;

use super::control::MAX_MODE;
use crate::cursor::{Reader, Writer};
use crate::error::Error;

/// Most channels one ChannelTargets or Telemetry message carries.
pub const MAX_CHANNELS: usize = 32;

/// Calibrated actuator targets in device units, for links too narrow for FAPs.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelTargets {
    /// Index of the channel of `targets[0]`.
    pub first_channel: u8,
    /// Targets of channels `first_channel ..`, 1..=[`MAX_CHANNELS`] finite values.
    pub targets: Vec<f32, MAX_CHANNELS>,
}

fn check_channels(first: u8, n: usize, field: &'static str) -> Result<(), Error> {
    if n > MAX_CHANNELS || usize::from(first) + n > 256 {
        return Err(Error::InvalidField(field));
    }
    Ok(())
}

/// Reads the `n` trailing f32 of a body and checks that they end it ([`Error::BadLength`]).
fn read_f32s(r: &mut Reader<'_>, n: usize) -> Result<Vec<f32, MAX_CHANNELS>, Error> {
    let mut out = Vec::new();
    for _ in 0..n {
        let v = f32::from_le_bytes(r.take()?);
        out.push(v).map_err(|_| Error::BadLength)?;
    }
    r.finish()?;
    Ok(out)
}

fn check_finite(values: &[f32], field: &'static str) -> Result<(), Error> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Error::InvalidField(field))
    }
}

impl ChannelTargets {
    pub(crate) fn body_len(&self) -> usize {
        2 + 4 * self.targets.len()
    }

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        let n = self.targets.len();
        if n == 0 {
            return Err(Error::InvalidField("channel_targets.count"));
        }
        check_channels(self.first_channel, n, "channel_targets.count")?;
        let mut w = Writer::new(out);
        w.u8(self.first_channel)?;
        w.u8(n as u8)?;
        for &t in &self.targets {
            w.finite_f32(t, "channel_targets.target")?;
        }
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<ChannelTargets, Error> {
        let mut r = Reader::new(body);
        let first_channel = r.u8()?;
        let n = usize::from(r.u8()?);
        if n == 0 {
            return Err(Error::InvalidField("channel_targets.count"));
        }
        check_channels(first_channel, n, "channel_targets.count")?;
        let targets = read_f32s(&mut r, n)?;
        check_finite(&targets, "channel_targets.target")?;
        Ok(ChannelTargets {
            first_channel,
            targets,
        })
    }
}

/// The device's counters as carried by Telemetry (all wrap modulo 2^32; `PROTOCOL.md` §5.8).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TelemetryCounters {
    /// Stream messages (FapFrame, ChannelTargets) handed to the device core.
    pub frames_received: u32,
    /// Of them, applied.
    pub frames_applied: u32,
    /// Dropped as older than the last applied one (out of order / late).
    pub stale_dropped: u32,
    /// Dropped as equal to the last applied one.
    pub duplicates_dropped: u32,
    /// Applied after a forward jump in the stream sequence.
    pub out_of_order: u32,
    /// Stream sequence numbers jumped over by those jumps (lost or late stream messages).
    pub frames_missed: u32,
    /// Messages the link layer rejected for a bad CRC.
    pub crc_errors: u32,
    /// Times the frame-silence watchdog sent the head to neutral.
    pub watchdog_trips: u32,
    /// Stream messages ignored during an emergency stop.
    pub ignored_estop: u32,
    /// Stream messages ignored while parked at neutral.
    pub ignored_parked: u32,
    /// Serial frames, CAN frames and CAN transfers the link layer threw away for any reason
    /// (bad CRC included).
    pub link_dropped: u32,
    /// Messages rejected by signature checking (unsigned where required, unknown key,
    /// replayed, bad tag).
    pub auth_rejected: u32,
}

impl TelemetryCounters {
    const COUNT: usize = 12;

    fn as_array(&self) -> [u32; Self::COUNT] {
        [
            self.frames_received,
            self.frames_applied,
            self.stale_dropped,
            self.duplicates_dropped,
            self.out_of_order,
            self.frames_missed,
            self.crc_errors,
            self.watchdog_trips,
            self.ignored_estop,
            self.ignored_parked,
            self.link_dropped,
            self.auth_rejected,
        ]
    }

    fn from_array(a: [u32; Self::COUNT]) -> Self {
        let [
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
            link_dropped,
            auth_rejected,
        ] = a;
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
            link_dropped,
            auth_rejected,
        }
    }
}

/// The device's report: mode, last applied sequence number, counters, and the positions of
/// one page of at most [`MAX_CHANNELS`] channels (`PROTOCOL.md` §5.8).
#[derive(Clone, Debug, PartialEq)]
pub struct Telemetry {
    /// Device mode code (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub mode: u8,
    /// Sequence number of the last applied stream message, `None` if none was applied yet.
    pub last_applied_seq: Option<u16>,
    /// The counters.
    pub counters: TelemetryCounters,
    /// The device's total number of channels (pages cover `0..channel_count`).
    pub channel_count: u8,
    /// Index of the channel of `positions[0]`.
    pub first_channel: u8,
    /// Current commanded positions of channels `first_channel ..`, device units (0..=32).
    pub positions: Vec<f32, MAX_CHANNELS>,
}

impl Telemetry {
    /// Body bytes before the positions.
    pub const FIXED_LEN: usize = 4 + 4 * TelemetryCounters::COUNT + 3;

    pub(crate) fn body_len(&self) -> usize {
        Self::FIXED_LEN + 4 * self.positions.len()
    }

    fn check_page(&self) -> Result<(), Error> {
        let n = self.positions.len();
        check_channels(self.first_channel, n, "telemetry.count")?;
        if usize::from(self.first_channel) + n > usize::from(self.channel_count) {
            return Err(Error::InvalidField("telemetry.count"));
        }
        Ok(())
    }

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        if self.mode > MAX_MODE {
            return Err(Error::InvalidField("telemetry.mode"));
        }
        self.check_page()?;
        let mut w = Writer::new(out);
        w.u8(self.mode)?;
        w.u8(u8::from(self.last_applied_seq.is_some()))?;
        w.u16(self.last_applied_seq.unwrap_or(0))?;
        for c in self.counters.as_array() {
            w.u32(c)?;
        }
        w.u8(self.channel_count)?;
        w.u8(self.first_channel)?;
        w.u8(self.positions.len() as u8)?;
        for &p in &self.positions {
            w.finite_f32(p, "telemetry.position")?;
        }
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Telemetry, Error> {
        let mut r = Reader::new(body);
        let mode = r.u8()?;
        let status = r.u8()?;
        let seq = r.u16()?;
        let mut counters = [0u32; TelemetryCounters::COUNT];
        for c in counters.iter_mut() {
            *c = r.u32()?;
        }
        let channel_count = r.u8()?;
        let first_channel = r.u8()?;
        let n = usize::from(r.u8()?);
        check_channels(first_channel, n, "telemetry.count")?;
        let positions = read_f32s(&mut r, n)?;
        if mode > MAX_MODE {
            return Err(Error::InvalidField("telemetry.mode"));
        }
        if status > 1 {
            return Err(Error::InvalidField("telemetry.status reserved bits"));
        }
        if status == 0 && seq != 0 {
            return Err(Error::InvalidField("telemetry.last_applied_seq"));
        }
        if usize::from(first_channel) + n > usize::from(channel_count) {
            return Err(Error::InvalidField("telemetry.count"));
        }
        check_finite(&positions, "telemetry.position")?;
        Ok(Telemetry {
            mode,
            last_applied_seq: (status == 1).then_some(seq),
            counters: TelemetryCounters::from_array(counters),
            channel_count,
            first_channel,
            positions,
        })
    }
}
