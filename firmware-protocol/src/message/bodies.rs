//! The fixed-layout message bodies: Hello, Heartbeat, Command, ChannelTargets, Telemetry
//! (`PROTOCOL.md` §5). FapFrame lives in [`crate::fap_frame`].

use heapless::Vec;

use super::fap_frame::{MASK_LEN, decode_mask, encode_mask};
use crate::cursor::{Reader, Writer};
use crate::error::Error;
use crate::fap_set::FapMask;

/// Most channels one ChannelTargets or Telemetry message carries.
pub const MAX_CHANNELS: usize = 32;
/// Highest operating-mode code (device modes 0..=4, see `PROTOCOL.md` §5.6).
pub const MAX_MODE: u8 = 4;

/// Capability bits of [`Hello::capabilities`]. Unknown bits are kept and ignored.
pub mod capabilities {
    /// Accepts (device) or sends (host) FapFrame.
    pub const FAP_FRAMES: u16 = 0x0001;
    /// Accepts or sends ChannelTargets.
    pub const CHANNEL_TARGETS: u16 = 0x0002;
    /// Sends (device) or wants (host) Telemetry.
    pub const TELEMETRY: u16 = 0x0004;
    /// Can use CAN FD frames (64 bytes) rather than classic 8-byte frames.
    pub const CAN_FD: u16 = 0x0008;
}

/// Version and capability announcement, sent by both sides when a link opens.
///
/// Its layout is frozen for every protocol version, so any receiver can read it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Hello {
    /// Lowest protocol version the sender speaks (>= 1).
    pub min_version: u8,
    /// Highest protocol version the sender speaks (>= `min_version`).
    pub max_version: u8,
    /// Actuator channels (device) or 0 (host).
    pub channel_count: u8,
    /// Device: highest FapFrame rate it accepts; host: the rate it streams at. 0 = unspecified.
    pub max_rate_hz: u16,
    /// [`capabilities`] bits.
    pub capabilities: u16,
    /// The FAPs the device uses (device) or can send (host).
    pub faps_supported: FapMask,
}

impl Hello {
    /// Body bytes of a Hello of this version.
    pub const BODY_LEN: usize = 7 + MASK_LEN;

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        self.validate()?;
        let mut w = Writer::new(out);
        w.u8(self.min_version)?;
        w.u8(self.max_version)?;
        w.u8(self.channel_count)?;
        w.u16(self.max_rate_hz)?;
        w.u16(self.capabilities)?;
        let mut mask = [0u8; MASK_LEN];
        encode_mask(self.faps_supported, &mut mask)?;
        w.put(&mask)?;
        Ok(w.len())
    }

    /// Decodes the frozen fields; `newer` (a header version above ours) allows appended bytes.
    pub(crate) fn decode_body(body: &[u8], newer: bool) -> Result<Hello, Error> {
        let fixed = body.get(..Self::BODY_LEN).ok_or(Error::BadLength)?;
        if !newer && body.len() != Self::BODY_LEN {
            return Err(Error::BadLength);
        }
        let mut r = Reader::new(fixed);
        let h = Hello {
            min_version: r.u8()?,
            max_version: r.u8()?,
            channel_count: r.u8()?,
            max_rate_hz: r.u16()?,
            capabilities: r.u16()?,
            faps_supported: decode_mask(&r.take::<MASK_LEN>()?)?,
        };
        h.validate()?;
        Ok(h)
    }

    fn validate(&self) -> Result<(), Error> {
        if self.min_version == 0 {
            return Err(Error::InvalidField("hello.min_version"));
        }
        if self.max_version < self.min_version {
            return Err(Error::InvalidField("hello.max_version"));
        }
        Ok(())
    }
}

/// Liveness and state of the sender, sent on its own schedule (e.g. 10 Hz).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Heartbeat {
    /// Sender state: a device's mode code (0..=4, `PROTOCOL.md` §5.6); for the host
    /// 0 idle, 1 streaming, 2 paused.
    pub state: u8,
    /// Sender uptime in milliseconds (wraps).
    pub uptime_ms: u32,
}

impl Heartbeat {
    /// Body bytes.
    pub const BODY_LEN: usize = 5;

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        if self.state > MAX_MODE {
            return Err(Error::InvalidField("heartbeat.state"));
        }
        let mut w = Writer::new(out);
        w.u8(self.state)?;
        w.u32(self.uptime_ms)?;
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Heartbeat, Error> {
        let mut r = Reader::new(body);
        let h = Heartbeat {
            state: r.u8()?,
            uptime_ms: r.u32()?,
        };
        r.finish()?;
        if h.state > MAX_MODE {
            return Err(Error::InvalidField("heartbeat.state"));
        }
        Ok(h)
    }
}

/// A command from the host to a device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// Ramp every channel to neutral and stay there until Resume (code 1).
    GoNeutral,
    /// Freeze every channel at once and hold until Resume (code 2).
    EmergencyStop,
    /// Leave the emergency stop or the parked state (code 3).
    Resume,
    /// Set the frame-silence watchdog timeout (code 4); the device clamps it to 100 ms..=60 s.
    SetWatchdogTimeout {
        /// Requested timeout, milliseconds.
        ms: u32,
    },
}

impl Command {
    /// The command's code byte.
    pub const fn code(&self) -> u8 {
        match self {
            Command::GoNeutral => 1,
            Command::EmergencyStop => 2,
            Command::Resume => 3,
            Command::SetWatchdogTimeout { .. } => 4,
        }
    }

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        let mut w = Writer::new(out);
        w.u8(self.code())?;
        if let Command::SetWatchdogTimeout { ms } = self {
            w.u32(*ms)?;
        }
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Command, Error> {
        let mut r = Reader::new(body);
        let c = match r.u8()? {
            1 => Command::GoNeutral,
            2 => Command::EmergencyStop,
            3 => Command::Resume,
            4 => Command::SetWatchdogTimeout { ms: r.u32()? },
            _ => return Err(Error::InvalidField("command.code")),
        };
        r.finish()?;
        Ok(c)
    }
}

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
        let mut targets = Vec::new();
        for _ in 0..n {
            let t = r.finite_f32("channel_targets.target")?;
            targets
                .push(t)
                .map_err(|_| Error::InvalidField("channel_targets.count"))?;
        }
        r.finish()?;
        Ok(ChannelTargets {
            first_channel,
            targets,
        })
    }
}

/// The device's counters as carried by Telemetry (all wrap modulo 2^32).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TelemetryCounters {
    /// FAP frames handed to the device core, whatever became of them.
    pub frames_received: u32,
    /// Frames applied.
    pub frames_applied: u32,
    /// Frames dropped as older than the last applied one (stale / out of order).
    pub stale_dropped: u32,
    /// Frames dropped as duplicates of the last applied one.
    pub duplicates_dropped: u32,
    /// Applied frames that came after a forward jump in sequence.
    pub out_of_order: u32,
    /// Sequence numbers jumped over by those jumps.
    pub frames_missed: u32,
    /// Frames rejected by the framing layer for a bad CRC.
    pub crc_errors: u32,
    /// Times the frame-silence watchdog sent the head to neutral.
    pub watchdog_trips: u32,
    /// Frames ignored during an emergency stop.
    pub ignored_estop: u32,
    /// Frames ignored while parked at neutral.
    pub ignored_parked: u32,
}

impl TelemetryCounters {
    fn as_array(&self) -> [u32; 10] {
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
        ]
    }

    fn from_array(a: [u32; 10]) -> Self {
        TelemetryCounters {
            frames_received: a[0],
            frames_applied: a[1],
            stale_dropped: a[2],
            duplicates_dropped: a[3],
            out_of_order: a[4],
            frames_missed: a[5],
            crc_errors: a[6],
            watchdog_trips: a[7],
            ignored_estop: a[8],
            ignored_parked: a[9],
        }
    }
}

/// The device's report: mode, last applied sequence number, counters, actuator positions.
#[derive(Clone, Debug, PartialEq)]
pub struct Telemetry {
    /// Device mode code (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub mode: u8,
    /// Sequence number of the last applied frame, `None` if none was applied yet.
    pub last_applied_seq: Option<u16>,
    /// The counters.
    pub counters: TelemetryCounters,
    /// Index of the channel of `positions[0]`.
    pub first_channel: u8,
    /// Current commanded positions of channels `first_channel ..`, device units (0..=32).
    pub positions: Vec<f32, MAX_CHANNELS>,
}

impl Telemetry {
    /// Body bytes before the positions.
    pub const FIXED_LEN: usize = 4 + 40 + 2;

    pub(crate) fn body_len(&self) -> usize {
        Self::FIXED_LEN + 4 * self.positions.len()
    }

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        if self.mode > MAX_MODE {
            return Err(Error::InvalidField("telemetry.mode"));
        }
        let n = self.positions.len();
        check_channels(self.first_channel, n, "telemetry.count")?;
        let mut w = Writer::new(out);
        w.u8(self.mode)?;
        w.u8(u8::from(self.last_applied_seq.is_some()))?;
        w.u16(self.last_applied_seq.unwrap_or(0))?;
        for c in self.counters.as_array() {
            w.u32(c)?;
        }
        w.u8(self.first_channel)?;
        w.u8(n as u8)?;
        for &p in &self.positions {
            w.finite_f32(p, "telemetry.position")?;
        }
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Telemetry, Error> {
        let mut r = Reader::new(body);
        let mode = r.u8()?;
        if mode > MAX_MODE {
            return Err(Error::InvalidField("telemetry.mode"));
        }
        let status = r.u8()?;
        if status > 1 {
            return Err(Error::InvalidField("telemetry.status reserved bits"));
        }
        let seq = r.u16()?;
        if status == 0 && seq != 0 {
            return Err(Error::InvalidField("telemetry.last_applied_seq"));
        }
        let mut counters = [0u32; 10];
        for c in counters.iter_mut() {
            *c = r.u32()?;
        }
        let first_channel = r.u8()?;
        let n = usize::from(r.u8()?);
        check_channels(first_channel, n, "telemetry.count")?;
        let mut positions = Vec::new();
        for _ in 0..n {
            let p = r.finite_f32("telemetry.position")?;
            positions
                .push(p)
                .map_err(|_| Error::InvalidField("telemetry.count"))?;
        }
        r.finish()?;
        Ok(Telemetry {
            mode,
            last_applied_seq: (status == 1).then_some(seq),
            counters: TelemetryCounters::from_array(counters),
            first_channel,
            positions,
        })
    }
}
