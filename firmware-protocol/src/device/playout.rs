//! The playout delay of [`Device`](super::Device) (`PROTOCOL.md` §11.2): stream messages
//! (FapFrame, ChannelTargets) wait in a [`PlayoutBuffer`] of fixed capacity `P` and reach the
//! device core at their due time, not on arrival. No allocation, no panic path.
//!
//! What the core does with a released message is what it does with an arriving one without a
//! delay (sequence check, counters, watchdog feed, slew limits), at the message's due time:
//! playout changes only *when*. Around it:
//!
//! - during an emergency stop or while parked, stream messages go to the core at once (which
//!   counts and ignores them), so Telemetry shows them;
//! - an emergency stop, go to neutral and a new host session drop every held message and
//!   the buffer's sequence history ([`PlayoutBuffer::clear`]), so Resume finds it empty;
//! - a watchdog trip clears the core's sequence history, so it clears the buffer's too
//!   ([`PlayoutBuffer::forget_history`]); held messages stay (they are the stream after the
//!   silence) and leave at their due times.

use core::fmt;

use heapless::Vec;

use super::command::{ApplyOutcome, Mode};
use super::head::Head;
use crate::fap_set::FapValues;
use crate::message::MAX_CHANNELS;
use crate::playout::{PlayoutBuffer, PlayoutConfig, PlayoutCounters, Pushed, Released};
use crate::time_sync::ClockMap;

/// The longest playout delay a device can have, µs: the Hello announces it in a u16 of ms
/// (`PROTOCOL.md` §5.1), so 65 535 ms.
pub const MAX_PLAYOUT_DELAY_US: u32 = u16::MAX as u32 * 1000;

/// Why [`Device::set_playout`](super::Device::set_playout) refused a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PlayoutError {
    /// A delay was asked for, but the device was built with no room for held messages (its
    /// capacity `P` is 0).
    NoCapacity,
    /// The delay is above [`MAX_PLAYOUT_DELAY_US`].
    DelayTooLong {
        /// The delay asked for, µs.
        delay_us: u32,
    },
    /// `max_ahead_us` is below `delay_us`: every synchronised message would be pulled in
    /// (P4) and the announced delay would not be in force.
    MaxAheadBelowDelay {
        /// The delay asked for, µs.
        delay_us: u32,
        /// The limit given, µs.
        max_ahead_us: u32,
    },
}

impl fmt::Display for PlayoutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlayoutError::NoCapacity => {
                write!(
                    f,
                    "playout delay asked for, but the device holds no messages (P = 0)"
                )
            }
            PlayoutError::DelayTooLong { delay_us } => write!(
                f,
                "playout delay {delay_us} µs is above the {MAX_PLAYOUT_DELAY_US} µs a Hello can announce"
            ),
            PlayoutError::MaxAheadBelowDelay {
                delay_us,
                max_ahead_us,
            } => write!(
                f,
                "playout max_ahead {max_ahead_us} µs is below the delay {delay_us} µs"
            ),
        }
    }
}

impl core::error::Error for PlayoutError {}

/// Why the playout buffer dropped a stream message ([`Handled::PlayoutDropped`](super::Handled::PlayoutDropped)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PlayoutDrop {
    /// Due before its arrival by more than the late tolerance (P3).
    Late,
    /// Not newer than the last message released (P2).
    Stale,
    /// A message of the same sequence number is held (P2).
    Duplicate,
}

/// The body of a held stream message.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Stream {
    /// A FapFrame's values as the head applies them ([`super::head_values`]).
    Faps(FapValues),
    /// ChannelTargets.
    Targets {
        first_channel: u8,
        targets: Vec<f32, MAX_CHANNELS>,
    },
}

/// A held stream message: its sender timestamp and body.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Held {
    timestamp_us: u32,
    body: Stream,
}

/// What became of a stream message offered to [`Playout::offer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Offered {
    /// It reached the core at once, with this outcome.
    Applied(ApplyOutcome),
    /// It is held until `due_us`.
    Held { due_us: u64 },
    /// The buffer dropped it.
    Dropped(PlayoutDrop),
}

/// Gives one stream message to the core at `at_us`.
fn apply<const N: usize>(head: &mut Head<N>, seq: u16, held: &Held, at_us: u64) -> ApplyOutcome {
    match &held.body {
        Stream::Faps(values) => head.apply(seq, held.timestamp_us, values, at_us),
        Stream::Targets {
            first_channel,
            targets,
        } => head.apply_targets(
            seq,
            held.timestamp_us,
            usize::from(*first_channel),
            targets,
            at_us,
        ),
    }
}

/// The playout state of a device with room for `P` held messages.
#[derive(Clone, Debug)]
pub(super) struct Playout<const P: usize> {
    buffer: PlayoutBuffer<Held, P>,
    /// A delay above 0 is configured.
    enabled: bool,
    /// The core's watchdog trips seen so far.
    trips: u32,
}

impl<const P: usize> Playout<P> {
    /// Off: messages go to the core on arrival.
    pub(super) fn new() -> Self {
        Playout {
            buffer: PlayoutBuffer::new(PlayoutConfig {
                delay_us: 0,
                ..PlayoutConfig::default()
            }),
            enabled: false,
            trips: 0,
        }
    }

    /// Sets the delay and limits; a delay of 0 switches playout off. Held messages are
    /// dropped either way.
    pub(super) fn configure(&mut self, config: PlayoutConfig) -> Result<(), PlayoutError> {
        let delay_us = config.delay_us;
        if delay_us > 0 && P == 0 {
            return Err(PlayoutError::NoCapacity);
        }
        if delay_us > MAX_PLAYOUT_DELAY_US {
            return Err(PlayoutError::DelayTooLong { delay_us });
        }
        if config.max_ahead_us < delay_us {
            return Err(PlayoutError::MaxAheadBelowDelay {
                delay_us,
                max_ahead_us: config.max_ahead_us,
            });
        }
        self.buffer.clear();
        self.buffer.set_config(config);
        self.enabled = delay_us > 0;
        Ok(())
    }

    /// Whether stream messages go through the buffer. Constant false for `P` = 0, so a
    /// device built without playout carries none of its code.
    pub(super) fn active(&self) -> bool {
        P > 0 && self.enabled
    }

    /// The configuration in force, `None` when off.
    pub(super) fn config(&self) -> Option<PlayoutConfig> {
        self.active().then(|| self.buffer.config())
    }

    /// The delay the Hello announces, ms (rounded up; 0 when off).
    pub(super) fn delay_ms(&self) -> u16 {
        match self.config() {
            Some(c) => u16::try_from(c.delay_us.div_ceil(1000)).unwrap_or(u16::MAX),
            None => 0,
        }
    }

    /// The buffer's counters.
    pub(super) fn counters(&self) -> PlayoutCounters {
        self.buffer.counters()
    }

    /// Messages held.
    pub(super) fn len(&self) -> usize {
        self.buffer.len()
    }

    /// When the next held message is due, if any.
    pub(super) fn next_due(&self) -> Option<u64> {
        self.buffer.next_due()
    }

    /// Drops every held message and the sequence history.
    pub(super) fn clear(&mut self) {
        if self.active() {
            self.buffer.clear();
        }
    }

    /// Takes note of watchdog trips of the core since the last call: each clears the
    /// buffer's sequence history, as it cleared the core's.
    pub(super) fn note_trips<const N: usize>(&mut self, head: &Head<N>) {
        if !self.active() {
            return;
        }
        let trips = head.counters().watchdog_trips;
        if trips != self.trips {
            self.trips = trips;
            self.buffer.forget_history();
        }
    }

    /// Offers one stream message (header `seq` and `timestamp_us`) arriving at `now_us`, with
    /// the current clock mapping (`None` while not synchronised).
    pub(super) fn offer<const N: usize>(
        &mut self,
        head: &mut Head<N>,
        (seq, timestamp_us): (u16, u32),
        body: Stream,
        now_us: u64,
        map: Option<&ClockMap>,
    ) -> Offered {
        let held = Held { timestamp_us, body };
        // What was due has gone first (the caller released it); a watchdog trip up to now
        // clears the history before this message is judged.
        head.tick(now_us);
        self.note_trips(head);
        if !self.active() || matches!(head.mode(), Mode::EmergencyStop | Mode::Parked) {
            let outcome = apply(head, seq, &held, now_us);
            self.note_trips(head);
            return Offered::Applied(outcome);
        }
        let offered = match self.buffer.push(seq, timestamp_us, held, now_us, map) {
            Pushed::Queued { due_us } => Offered::Held { due_us },
            Pushed::Overflow { due_us, forced } => {
                let own = forced.seq == seq;
                let outcome = self.apply_released(head, forced, now_us);
                if own {
                    return Offered::Applied(outcome);
                }
                Offered::Held { due_us }
            }
            Pushed::DroppedLate => Offered::Dropped(PlayoutDrop::Late),
            Pushed::DroppedStale => Offered::Dropped(PlayoutDrop::Stale),
            Pushed::DroppedDuplicate => Offered::Dropped(PlayoutDrop::Duplicate),
        };
        // Due already (late within tolerance) and first in line: it goes now.
        match self.release(head, now_us, Some(seq)) {
            Some(outcome) => Offered::Applied(outcome),
            None => offered,
        }
    }

    /// Gives every held message due by `now_us` to the core, each at its due time; returns
    /// the outcome of the one numbered `watch`, if it was among them.
    pub(super) fn release<const N: usize>(
        &mut self,
        head: &mut Head<N>,
        now_us: u64,
        watch: Option<u16>,
    ) -> Option<ApplyOutcome> {
        if !self.active() {
            return None;
        }
        let mut watched = None;
        while let Some(r) = self.buffer.pop_due(now_us) {
            let seq = r.seq;
            let outcome = self.apply_released(head, r, now_us);
            if watch == Some(seq) {
                watched = Some(outcome);
            }
        }
        watched
    }

    /// Gives a released message to the core at its due time (at `now_us` if it was forced
    /// out early).
    fn apply_released<const N: usize>(
        &mut self,
        head: &mut Head<N>,
        r: Released<Held>,
        now_us: u64,
    ) -> ApplyOutcome {
        let outcome = apply(head, r.seq, &r.payload, r.due_us.min(now_us));
        self.note_trips(head);
        outcome
    }
}
