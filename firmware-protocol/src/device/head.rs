//! [`Head`]: a calibration table, the held FAP state, one slew-limited follower per channel,
//! the watchdog and the emergency stop.

use heapless::Vec;

use super::calibration::{CalibrationError, ChannelConfig, validate_table};
use super::command::{ApplyOutcome, DeviceCommand, Mode};
use super::counters::{Counters, bump};
use super::follower::{Motion, follow};
use super::watchdog::{DEFAULT_FRAME_PERIOD_US, clamp_timeout_ms, period_for_rate_hz, timeout_us};
use crate::fap_set::{FAP_COUNT, FapMask, FapValues};
use crate::message::{SeqOrder, seq_newer, seq_order};

/// Settings of a head that are not per channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct HeadConfig {
    /// Nominal frame period of the incoming stream, µs (the watchdog rule uses it).
    pub frame_period_us: u32,
    /// Explicit watchdog timeout, ms (clamped to 100..=60 000); `None` = the rule
    /// `max(3 frame periods, 100 ms)`.
    pub watchdog_timeout_ms: Option<u32>,
}

impl Default for HeadConfig {
    fn default() -> Self {
        HeadConfig {
            frame_period_us: DEFAULT_FRAME_PERIOD_US,
            watchdog_timeout_ms: None,
        }
    }
}

/// One channel: its calibration, current target and commanded motion.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Channel {
    config: ChannelConfig,
    target: f32,
    motion: Motion,
}

impl Channel {
    /// The channel's calibration.
    pub fn config(&self) -> &ChannelConfig {
        &self.config
    }

    /// Where the channel is heading, device units (always inside its travel range).
    pub fn target(&self) -> f32 {
        self.target
    }

    /// Commanded position now, device units (what to write to the servo).
    pub fn position(&self) -> f32 {
        self.motion.position
    }

    /// Commanded velocity now, device units per second.
    pub fn velocity(&self) -> f32 {
        self.motion.velocity
    }
}

/// A snapshot for the Telemetry message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Status {
    /// Operating mode.
    pub mode: Mode,
    /// Sequence number of the last applied frame (`None` before the first).
    pub last_applied_seq: Option<u16>,
    /// Sender timestamp (µs) of the last applied frame (0 before the first).
    pub last_sender_timestamp_us: u32,
    /// Watchdog timeout in force, ms.
    pub watchdog_timeout_ms: u32,
    /// The counters.
    pub counters: Counters,
}

/// The device core of one head with room for `N` channels.
///
/// The head owns its channel storage (`N` is a capacity; the calibration may use fewer
/// channels), so it can live in a `static` or an RTIC resource on firmware and be moved
/// into a simulator thread, with no lifetimes and no allocation.
///
/// Time is the caller's monotonic clock in µs (`now_us`), passed to every call; the first
/// call starts the clock. A clock that goes backwards is treated as standing still.
#[derive(Clone, Debug)]
pub struct Head<const N: usize> {
    channels: Vec<Channel, N>,
    faps: [i32; FAP_COUNT],
    known: FapMask,
    seq_ref: Option<u16>,
    seen_ref: Option<u16>,
    last_applied_seq: Option<u16>,
    last_sender_timestamp_us: u32,
    mode: Mode,
    clock_us: Option<u64>,
    last_applied_us: u64,
    frame_period_us: u32,
    watchdog_override_ms: Option<u32>,
    /// The configuration it was built with: what a new host session returns to.
    config: HeadConfig,
    counters: Counters,
}

impl<const N: usize> Head<N> {
    /// A head for a validated calibration table; every channel starts at rest at neutral,
    /// in [`Mode::Idle`].
    pub fn new(channels: &[ChannelConfig], config: HeadConfig) -> Result<Self, CalibrationError> {
        validate_table(channels, N)?;
        let mut table = Vec::new();
        for config in channels {
            let channel = Channel {
                config: *config,
                target: config.range.neutral,
                motion: Motion {
                    position: config.range.neutral,
                    velocity: 0.0,
                },
            };
            table
                .push(channel)
                .map_err(|_| CalibrationError::TooManyChannels {
                    count: channels.len(),
                    capacity: N,
                })?;
        }
        Ok(Head {
            channels: table,
            faps: [0; FAP_COUNT],
            known: FapMask::empty(),
            seq_ref: None,
            seen_ref: None,
            last_applied_seq: None,
            last_sender_timestamp_us: 0,
            mode: Mode::Idle,
            clock_us: None,
            last_applied_us: 0,
            frame_period_us: config.frame_period_us,
            watchdog_override_ms: config.watchdog_timeout_ms.map(clamp_timeout_ms),
            config,
            counters: Counters::default(),
        })
    }

    /// Offers one decoded FAP frame (sequence number, sender timestamp, values) at `now_us`.
    ///
    /// Motion is first advanced to `now_us` (so the result does not depend on how often
    /// [`Head::tick`] runs). During an emergency stop or while parked the frame is counted
    /// and ignored. Otherwise a frame whose sequence number is not newer than the last
    /// applied one (serial-number arithmetic, see [`crate::message::seq_order`]) is dropped and
    /// counted. A newer frame updates the held value of every FAP 3..=68 in its mask — FAPs
    /// outside the mask keep their last value ("hold") — recomputes every channel's target
    /// and feeds the watchdog.
    pub fn apply(
        &mut self,
        seq: u16,
        sender_timestamp_us: u32,
        frame: &FapValues,
        now_us: u64,
    ) -> ApplyOutcome {
        if let Err(outcome) = self.admit(seq, now_us) {
            return outcome;
        }
        let low_level = FapMask::low_level().bits();
        for (index, (held, new)) in self.faps.iter_mut().zip(frame.values.iter()).enumerate() {
            let fap = index + 1;
            if fap >= 3 && frame.mask.contains(fap) {
                *held = *new;
            }
        }
        let known = self.known.bits() | (frame.mask.bits() & low_level);
        self.known = FapMask::from_bits(known).unwrap_or(self.known);
        self.retarget();
        self.commit(seq, sender_timestamp_us, now_us)
    }

    /// Offers calibrated targets (device units) for channels `first_channel ..`, e.g. from a
    /// ChannelTargets message, at `now_us`.
    ///
    /// Same rules as [`Head::apply`] (modes, sequence numbers, counters, watchdog). Each
    /// target is clamped into its channel's travel (no gain, offset or inversion: the values
    /// are already device positions); a non-finite value, and every channel the message does
    /// not cover, keeps its current target. Channel indices beyond the table are ignored.
    /// The held FAP values are untouched, so the next FAP frame recomputes every channel.
    pub fn apply_targets(
        &mut self,
        seq: u16,
        sender_timestamp_us: u32,
        first_channel: usize,
        targets: &[f32],
        now_us: u64,
    ) -> ApplyOutcome {
        if let Err(outcome) = self.admit(seq, now_us) {
            return outcome;
        }
        let channels = self.channels.iter_mut().skip(first_channel);
        for (channel, &target) in channels.zip(targets) {
            if target.is_finite() {
                let range = channel.config.range;
                channel.target = target.max(range.min).min(range.max);
            }
        }
        self.commit(seq, sender_timestamp_us, now_us)
    }

    /// Advances every channel to `now_us` within its limits (and fires the watchdog if the
    /// silence ran out on the way); returns the mode afterwards.
    pub fn tick(&mut self, now_us: u64) -> Mode {
        self.advance_to(now_us);
        self.mode
    }

    /// Carries out a command at `now_us` (see [`DeviceCommand`]); returns the mode afterwards.
    pub fn command(&mut self, command: DeviceCommand, now_us: u64) -> Mode {
        self.advance_to(now_us);
        match command {
            DeviceCommand::GoNeutral => {
                if self.mode != Mode::EmergencyStop {
                    self.mode = Mode::Parked;
                    self.forget_values();
                    self.target_neutral();
                }
            }
            DeviceCommand::EmergencyStop => {
                self.mode = Mode::EmergencyStop;
                for channel in self.channels.iter_mut() {
                    channel.motion.velocity = 0.0;
                    channel.target = channel.motion.position;
                }
            }
            DeviceCommand::Resume => match self.mode {
                Mode::EmergencyStop => {
                    self.mode = Mode::Following;
                    self.forget_values();
                    self.last_applied_us = self.clock_us.unwrap_or(now_us);
                }
                Mode::Parked => {
                    self.mode = Mode::Idle;
                    self.forget_values();
                }
                Mode::Idle | Mode::Following | Mode::Watchdog => {}
            },
            DeviceCommand::SetWatchdogTimeout { ms } => {
                self.watchdog_override_ms = Some(clamp_timeout_ms(ms));
            }
        }
        self.mode
    }

    /// Counts a frame the framing layer rejected for a bad CRC.
    pub fn note_crc_error(&mut self) {
        bump(&mut self.counters.crc_errors);
    }

    /// Forgets the stream's sequence history (on a new host session, `PROTOCOL.md` §9), so
    /// the next frame is accepted whatever its number. A watchdog trip clears it itself;
    /// "go to neutral" and Resume keep it (a frame older than one already seen is never
    /// applied after a stop, §13.6).
    pub fn reset_sequence(&mut self) {
        self.seq_ref = None;
        self.seen_ref = None;
    }

    /// Returns the session-scoped settings to the head's configuration (on a new host
    /// session, `PROTOCOL.md` §13.7): the frame period and the watchdog timeout a command
    /// set.
    pub fn reset_session_settings(&mut self) {
        self.frame_period_us = self.config.frame_period_us;
        self.watchdog_override_ms = self.config.watchdog_timeout_ms.map(clamp_timeout_ms);
    }

    /// Sets the sender's nominal frame period, µs (used by the watchdog rule unless a
    /// timeout was set explicitly).
    pub fn set_frame_period_us(&mut self, period_us: u32) {
        self.frame_period_us = period_us;
    }

    /// Sets the sender's nominal frame rate, frames per second (from its Hello); 0 is ignored.
    pub fn set_frame_rate_hz(&mut self, rate_hz: u32) {
        if let Some(period) = period_for_rate_hz(rate_hz) {
            self.frame_period_us = period;
        }
    }

    /// Seeds channel `index` with a measured position (clamped into its travel, velocity 0),
    /// e.g. a servo's present position at boot. Returns false for an unknown channel or a
    /// non-finite position. During an emergency stop the target follows, so nothing moves.
    pub fn seed_position(&mut self, index: usize, position: f32) -> bool {
        let estop = self.mode == Mode::EmergencyStop;
        match self.channels.get_mut(index) {
            Some(channel) if position.is_finite() => {
                let range = channel.config.range;
                channel.motion = Motion {
                    position: position.max(range.min).min(range.max),
                    velocity: 0.0,
                };
                if estop {
                    channel.target = channel.motion.position;
                }
                true
            }
            _ => false,
        }
    }

    /// The channels, in calibration order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Channel `index`, if it exists.
    pub fn channel(&self, index: usize) -> Option<&Channel> {
        self.channels.get(index)
    }

    /// Number of channels in the calibration.
    pub fn channel_count(&self) -> usize {
        self.channels.len()
    }

    /// Commanded positions now, in channel order.
    pub fn positions(&self) -> impl Iterator<Item = f32> + '_ {
        self.channels.iter().map(Channel::position)
    }

    /// Writes the commanded positions into `out`; returns how many were written
    /// (`min(out.len(), channel_count())`).
    pub fn write_positions(&self, out: &mut [f32]) -> usize {
        let mut written = 0;
        for (slot, position) in out.iter_mut().zip(self.positions()) {
            *slot = position;
            written += 1;
        }
        written
    }

    /// The held value of FAP `fap` (3..=68), if one was received since the last reset.
    pub fn held_fap(&self, fap: usize) -> Option<i32> {
        if (3..=FAP_COUNT).contains(&fap) && self.known.contains(fap) {
            self.faps.get(fap.wrapping_sub(1)).copied()
        } else {
            None
        }
    }

    /// Operating mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Sequence number of the last applied frame.
    pub fn last_applied_seq(&self) -> Option<u16> {
        self.last_applied_seq
    }

    /// The counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Watchdog timeout in force, µs.
    pub fn watchdog_timeout_us(&self) -> u64 {
        timeout_us(self.frame_period_us, self.watchdog_override_ms)
    }

    /// Everything the Telemetry message reports except the positions.
    pub fn status(&self) -> Status {
        let ms = self.watchdog_timeout_us() / 1000;
        Status {
            mode: self.mode,
            last_applied_seq: self.last_applied_seq,
            last_sender_timestamp_us: self.last_sender_timestamp_us,
            watchdog_timeout_ms: u32::try_from(ms).unwrap_or(u32::MAX),
            counters: self.counters,
        }
    }

    /// The common entry of a frame: counts it, advances motion, and rejects it (with the
    /// outcome, counted) during an emergency stop, while parked, or if not newer.
    fn admit(&mut self, seq: u16, now_us: u64) -> Result<(), ApplyOutcome> {
        bump(&mut self.counters.frames_received);
        self.advance_to(now_us);
        match self.mode {
            Mode::EmergencyStop => {
                bump(&mut self.counters.ignored_estop);
                self.follow_order(seq);
                return Err(ApplyOutcome::EmergencyStopped);
            }
            Mode::Parked => {
                bump(&mut self.counters.ignored_parked);
                self.follow_order(seq);
                return Err(ApplyOutcome::Parked);
            }
            Mode::Idle | Mode::Following | Mode::Watchdog => {}
        }
        if let Some(last) = self.seq_ref {
            match seq_order(seq, last) {
                SeqOrder::Duplicate => {
                    bump(&mut self.counters.duplicates_dropped);
                    return Err(ApplyOutcome::Duplicate);
                }
                SeqOrder::Older => {
                    bump(&mut self.counters.stale_dropped);
                    return Err(ApplyOutcome::Stale);
                }
                SeqOrder::Newer { .. } => {}
            }
        }
        self.observe(seq);
        Ok(())
    }

    /// The common exit of an applied frame: sequence bookkeeping, mode, watchdog feed.
    fn commit(&mut self, seq: u16, sender_timestamp_us: u32, now_us: u64) -> ApplyOutcome {
        self.seq_ref = Some(seq);
        self.last_applied_seq = Some(seq);
        self.last_sender_timestamp_us = sender_timestamp_us;
        self.mode = Mode::Following;
        self.last_applied_us = self.clock_us.unwrap_or(now_us);
        bump(&mut self.counters.frames_applied);
        ApplyOutcome::Applied
    }

    /// While stopped or parked: a newer number (ignored, not applied) still moves the order
    /// references, so after Resume nothing older than what was seen applies and the gap
    /// count does not see the ignored messages as lost (`PROTOCOL.md` §13.6).
    fn follow_order(&mut self, seq: u16) {
        if self.seq_ref.is_none_or(|last| seq_newer(seq, last)) {
            self.seq_ref = Some(seq);
        }
        if self.seen_ref.is_none_or(|seen| seq_newer(seq, seen)) {
            self.seen_ref = Some(seq);
        }
    }

    /// Gap accounting against the newest sequence number seen on the link.
    fn observe(&mut self, seq: u16) {
        if let Some(seen) = self.seen_ref {
            match seq_order(seq, seen) {
                SeqOrder::Newer { skipped } => {
                    if skipped > 0 {
                        bump(&mut self.counters.out_of_order);
                        self.counters.frames_missed =
                            self.counters.frames_missed.wrapping_add(u32::from(skipped));
                    }
                }
                SeqOrder::Duplicate | SeqOrder::Older => return,
            }
        }
        self.seen_ref = Some(seq);
    }

    /// Advances the clock and the motion to `now_us`, firing the watchdog at its exact
    /// deadline if that falls inside the interval.
    fn advance_to(&mut self, now_us: u64) {
        let Some(mut clock) = self.clock_us else {
            self.clock_us = Some(now_us);
            return;
        };
        if now_us <= clock {
            return;
        }
        if self.mode == Mode::Following {
            let deadline = self
                .last_applied_us
                .saturating_add(self.watchdog_timeout_us());
            if now_us >= deadline {
                if deadline > clock {
                    self.move_channels(deadline.saturating_sub(clock));
                    clock = deadline;
                }
                self.trip_watchdog();
            }
        }
        self.move_channels(now_us.saturating_sub(clock));
        self.clock_us = Some(now_us);
    }

    /// Moves every channel for `dt_us` toward its target (nothing during an emergency stop).
    fn move_channels(&mut self, dt_us: u64) {
        if self.mode == Mode::EmergencyStop || dt_us == 0 {
            return;
        }
        let dt_s = dt_us as f32 * 1.0e-6;
        for channel in self.channels.iter_mut() {
            let config = &channel.config;
            let mut motion = follow(channel.motion, channel.target, config.limits, dt_s);
            let (min, max) = (config.range.min, config.range.max);
            if !(motion.position >= min && motion.position <= max) {
                // Last line of defence; the follower never leaves the range by itself.
                motion.position = motion.position.max(min).min(max);
                motion.velocity = 0.0;
            }
            channel.motion = motion;
        }
    }

    fn trip_watchdog(&mut self) {
        bump(&mut self.counters.watchdog_trips);
        self.mode = Mode::Watchdog;
        self.forget_stream();
        self.target_neutral();
    }

    /// Forgets the held FAP values and the sequence history (a watchdog trip).
    fn forget_stream(&mut self) {
        self.forget_values();
        self.reset_sequence();
    }

    /// Forgets the held FAP values (a park or a resume): the next frame sets afresh what it
    /// carries; its number must still be newer than the last one seen.
    fn forget_values(&mut self) {
        self.known = FapMask::empty();
        self.faps = [0; FAP_COUNT];
    }

    fn target_neutral(&mut self) {
        for channel in self.channels.iter_mut() {
            channel.target = channel.config.range.neutral;
        }
    }

    /// Recomputes every target from the held FAP values; channels none of whose FAPs is
    /// known rest at neutral.
    fn retarget(&mut self) {
        for channel in self.channels.iter_mut() {
            channel.target = channel
                .config
                .target(&self.faps, self.known)
                .unwrap_or(channel.config.range.neutral);
        }
    }
}
