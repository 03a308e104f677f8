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
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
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

/// Declares [`TelemetryCounters`] from one list of its fields, in wire order, with their
/// reading and writing: the order of the struct, of the encoder and of the decoder cannot
/// drift apart.
macro_rules! wire_counters {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[doc = $doc:literal])* $field:ident,)* }) => {
        $(#[$meta])*
        pub struct $name {
            $($(#[doc = $doc])* pub $field: u32,)*
        }

        impl $name {
            /// Number of counters on the wire.
            pub const COUNT: usize = [$(stringify!($field)),*].len();

            fn write(&self, w: &mut Writer<'_>) -> Result<(), Error> {
                $(w.u32(self.$field)?;)*
                Ok(())
            }

            fn read(r: &mut Reader<'_>) -> Result<Self, Error> {
                // Struct expressions evaluate their fields in the order written: wire order.
                Ok($name { $($field: r.u32()?,)* })
            }
        }
    };
}

wire_counters! {
    /// The counters of the device core, as Telemetry carries them (`PROTOCOL.md` §5.8); the
    /// device core keeps them as [`crate::device::Counters`] (this type).
    ///
    /// All are `u32` and wrap around (modulo 2^32) like SNMP `Counter32`: a reader takes
    /// differences between two reports with `wrapping_sub`. They never saturate or panic.
    ///
    /// Invariant: `frames_received == frames_applied + stale_dropped + duplicates_dropped
    /// + ignored_estop + ignored_parked` (modulo 2^32); `frames_received` counts only
    /// stream messages for this head that passed authentication and came from the
    /// session's source. Every rejection is counted once, in one field, by its reason. With a playout delay (`PROTOCOL.md`
    /// §11.2) they count what the core did with the frames the playout buffer released; what
    /// the buffer itself dropped is counted in [`crate::playout::PlayoutCounters`].
    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
    #[cfg_attr(feature = "defmt", derive(defmt::Format))]
    pub struct TelemetryCounters {
        /// Stream messages (FapFrame, ChannelTargets) handed to the device core
        /// ([`Head::apply`](crate::device::Head::apply), [`Head::apply_targets`](crate::device::Head::apply_targets)),
        /// whatever became of them.
        frames_received,
        /// Of them, applied (newer sequence number, normal operation).
        frames_applied,
        /// Dropped as older than the last applied one (reordered or late deliveries).
        stale_dropped,
        /// Dropped as equal to the last applied one.
        duplicates_dropped,
        /// Forward jumps in the stream's sequence space: an applied message whose number is
        /// not the newest seen + 1. The messages in between were lost, or are late (a late one
        /// then counts as stale).
        out_of_order,
        /// Stream sequence numbers jumped over by those jumps (`PROTOCOL.md` §2: Heartbeats
        /// and Commands have sequence spaces of their own and never count here).
        frames_missed,
        /// Messages the link layer rejected for a bad CRC
        /// ([`Head::note_crc_error`](crate::device::Head::note_crc_error)).
        crc_errors,
        /// Times the frame-silence watchdog sent the head to neutral.
        watchdog_trips,
        /// Stream messages received, counted and not applied during an emergency stop.
        ignored_estop,
        /// Stream messages received, counted and not applied while parked by "go to neutral".
        ignored_parked,
        /// Serial frames, CAN frames and CAN transfers the link layer threw away for any
        /// reason (bad CRC included). Counted by [`crate::device::Device`]; 0 in a bare
        /// [`Head`](crate::device::Head)'s counters.
        link_dropped,
        /// Messages rejected by signature checking (unsigned where required, unknown key,
        /// replayed, bad tag). Counted by [`crate::device::Device`]; 0 in a bare
        /// [`Head`](crate::device::Head)'s counters.
        auth_rejected,
        /// Messages from a source that is not the adopted session's (another UDP address,
        /// another CAN node), ignored (an emergency stop is carried out and not counted
        /// here; `PROTOCOL.md` §13.4). Counted by [`crate::device::Device`], like the rest.
        foreign_source,
        /// Host Hellos refused as older than the adopted session (answered, not adopted).
        stale_hellos,
        /// Commands refused with WrongSession (another session than the adopted one).
        wrong_session,
        /// Commands refused as Stale (older than the last command of the session).
        stale_commands,
        /// Resumes refused with WrongStop (not naming the current stop).
        wrong_stop,
        /// Commands refused as NotPermitted (go to neutral during an emergency stop).
        not_permitted,
    }
}

/// The device's report: mode, last applied sequence number, counters, and the positions of
/// one page of at most [`MAX_CHANNELS`] channels (`PROTOCOL.md` §5.8).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Telemetry {
    /// Device mode code (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub mode: u8,
    /// Sequence number of the last applied stream message, `None` if none was applied yet.
    pub last_applied_seq: Option<u16>,
    /// The device's current stop id, the one a Resume must name (`PROTOCOL.md` §13).
    pub stop_id: u32,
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
    pub const FIXED_LEN: usize = 8 + 4 * TelemetryCounters::COUNT + 3;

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
        w.u32(self.stop_id)?;
        self.counters.write(&mut w)?;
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
        let stop_id = r.u32()?;
        let counters = TelemetryCounters::read(&mut r)?;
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
            stop_id,
            counters,
            channel_count,
            first_channel,
            positions,
        })
    }
}
