//! An optional playout delay: frames are held and applied at the device time their host
//! timestamp maps to plus a fixed delay, instead of on arrival, so network jitter does not
//! reach the face (`PROTOCOL.md` §11.2). Fixed capacity `N`, no allocation, generic over
//! the payload (the device core stores FAP values).
//!
//! Rules, each counted in [`PlayoutCounters`]:
//!
//! - **Due time**: `due = host_to_device(timestamp) + delay` ([`crate::time_sync::ClockMap`]);
//!   without a clock map (not synchronised yet) a frame is due `delay` after its arrival, so
//!   the first clock sample moves due times by the one-way latency only, instead of opening
//!   a gap of about the delay (which would trip the watchdog).
//! - **Order**: frames leave in sequence order (RFC 1982 on the u16 `seq`), never by due time
//!   alone; a frame not newer than the last released one is stale, one equal to a held one is
//!   a duplicate; both are dropped.
//! - **Late**: a frame whose due time has passed on arrival is released at once if it is late
//!   by at most [`PlayoutConfig::late_tolerance_us`], dropped otherwise.
//! - **Too early**: a due time more than [`PlayoutConfig::max_ahead_us`] ahead (a wrong
//!   offset or a host clock jump) is pulled in to that limit, so the buffer cannot stall.
//! - **Overflow**: a frame arriving when `N` are held forces the oldest out at once (it is
//!   returned to be applied early, not lost); choose `N` ≥ frame rate × (delay + jitter).

use crate::message::seq_newer;
use crate::time_sync::ClockMap;

/// Delay and limits of a [`PlayoutBuffer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PlayoutConfig {
    /// Added to every frame's mapped host time, µs (the end-to-end latency budget).
    pub delay_us: u32,
    /// A frame late by at most this on arrival is released at once; later, it is dropped, µs.
    pub late_tolerance_us: u32,
    /// Due times more than this ahead of arrival are pulled in to it, µs.
    pub max_ahead_us: u32,
}

impl Default for PlayoutConfig {
    /// 100 ms delay; frames up to 50 ms late released at once; due at most 2 s ahead.
    fn default() -> Self {
        PlayoutConfig {
            delay_us: 100_000,
            late_tolerance_us: 50_000,
            max_ahead_us: 2_000_000,
        }
    }
}

/// Counts of a [`PlayoutBuffer`] (u32, wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PlayoutCounters {
    /// Frames taken into the buffer (including late ones released at once).
    pub queued: u32,
    /// Frames released by [`PlayoutBuffer::pop_due`].
    pub released: u32,
    /// Frames late on arrival but within tolerance, released at once.
    pub late_released: u32,
    /// Frames late beyond tolerance, dropped.
    pub late_dropped: u32,
    /// Frames not newer than the last released one, dropped.
    pub stale_dropped: u32,
    /// Frames with the sequence number of a held frame, dropped.
    pub duplicates_dropped: u32,
    /// Frames forced out early because the buffer was full.
    pub overflow_forced: u32,
    /// Frames whose due time was pulled in to `max_ahead_us`.
    pub pulled_in: u32,
    /// Frames queued without a clock map (due on arrival plus the delay).
    pub unsynced: u32,
    /// Held frames dropped by [`PlayoutBuffer::clear`] (in the device core: a new host
    /// session, an emergency stop, go to neutral).
    pub cleared: u32,
}

/// A frame leaving the buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Released<P> {
    /// Its sequence number.
    pub seq: u16,
    /// The device time it was due at, µs.
    pub due_us: u64,
    /// The payload.
    pub payload: P,
}

/// What [`PlayoutBuffer::push`] did with a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Pushed<P> {
    /// Held until `due_us` (which is the arrival time for a late or unsynchronised frame).
    Queued {
        /// The device time it will be released at, µs.
        due_us: u64,
    },
    /// Taken, but the buffer was full: the oldest of the held frames and the new one was
    /// forced out and is returned (it may be the new frame itself); apply it now.
    Overflow {
        /// The new frame's due time, µs.
        due_us: u64,
        /// The frame forced out.
        forced: Released<P>,
    },
    /// Dropped: late beyond tolerance.
    DroppedLate,
    /// Dropped: not newer than the last released frame.
    DroppedStale,
    /// Dropped: a frame of the same sequence number is held.
    DroppedDuplicate,
}

#[derive(Clone, Copy, Debug)]
struct Entry<P> {
    seq: u16,
    due_us: u64,
    payload: P,
}

/// Frames waiting for their due time, in sequence order. Holds at most `N`.
#[derive(Clone, Debug)]
pub struct PlayoutBuffer<P, const N: usize> {
    config: PlayoutConfig,
    /// Frames stay in their slot while held; only their indices move.
    slots: [Option<Entry<P>>; N],
    /// `order[..len]`: indices of the held slots, oldest sequence number first.
    order: [usize; N],
    len: usize,
    last_released: Option<u16>,
    counters: PlayoutCounters,
}

impl<P, const N: usize> PlayoutBuffer<P, N> {
    /// An empty buffer.
    pub fn new(config: PlayoutConfig) -> Self {
        PlayoutBuffer {
            config,
            slots: core::array::from_fn(|_| None),
            order: [0; N],
            len: 0,
            last_released: None,
            counters: PlayoutCounters::default(),
        }
    }

    /// The configuration in force.
    pub const fn config(&self) -> PlayoutConfig {
        self.config
    }

    /// Changes the delay and limits (held frames keep their due times).
    pub fn set_config(&mut self, config: PlayoutConfig) {
        self.config = config;
    }

    /// Frames held.
    pub const fn len(&self) -> usize {
        self.len
    }

    /// True if no frame is held.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The counters so far.
    pub const fn counters(&self) -> PlayoutCounters {
        self.counters
    }

    /// The sequence number of the last released frame.
    pub const fn last_released(&self) -> Option<u16> {
        self.last_released
    }

    /// The due time of the next frame to leave, if any (a device may sleep until then).
    pub fn next_due(&self) -> Option<u64> {
        self.held().next().map(|e| e.due_us)
    }

    /// The held frames, oldest sequence number first.
    fn held(&self) -> impl Iterator<Item = &Entry<P>> + '_ {
        let order = self.order.get(..self.len).unwrap_or(&[]);
        order
            .iter()
            .filter_map(|&i| self.slots.get(i).and_then(Option::as_ref))
    }

    /// The due time of a frame with host timestamp `host_timestamp_us` arriving at `now_us`,
    /// and whether it was pulled in (before the late rule).
    fn due_of(&self, host_timestamp_us: u32, now_us: u64, map: Option<&ClockMap>) -> (u64, bool) {
        let meant = match map {
            Some(map) => map.host_to_device(host_timestamp_us, now_us),
            None => now_us,
        };
        let due = meant.saturating_add(u64::from(self.config.delay_us));
        let limit = now_us.saturating_add(u64::from(self.config.max_ahead_us));
        if due > limit {
            (limit, true)
        } else {
            (due, false)
        }
    }

    /// Offers one frame (its header `seq` and `timestamp_us`) arriving at device time
    /// `now_us`, with the current clock map (`None` while not synchronised).
    pub fn push(
        &mut self,
        seq: u16,
        host_timestamp_us: u32,
        payload: P,
        now_us: u64,
        map: Option<&ClockMap>,
    ) -> Pushed<P> {
        if self.last_released.is_some_and(|last| !seq_newer(seq, last)) {
            let c = &mut self.counters;
            c.stale_dropped = c.stale_dropped.wrapping_add(1);
            return Pushed::DroppedStale;
        }
        if self.held().any(|e| e.seq == seq) {
            let c = &mut self.counters;
            c.duplicates_dropped = c.duplicates_dropped.wrapping_add(1);
            return Pushed::DroppedDuplicate;
        }
        // Its place: before the first held frame newer than it. The one before it must be
        // older (not so when exactly half the sequence space apart: that one is stale).
        let at = self
            .held()
            .position(|e| seq_newer(e.seq, seq))
            .unwrap_or(self.len);
        let before = at.checked_sub(1).and_then(|i| self.held().nth(i));
        if before.is_some_and(|e| !seq_newer(seq, e.seq)) {
            let c = &mut self.counters;
            c.stale_dropped = c.stale_dropped.wrapping_add(1);
            return Pushed::DroppedStale;
        }
        let (mut due, pulled_in) = self.due_of(host_timestamp_us, now_us, map);
        let c = &mut self.counters;
        if due < now_us {
            if now_us - due > u64::from(self.config.late_tolerance_us) {
                c.late_dropped = c.late_dropped.wrapping_add(1);
                return Pushed::DroppedLate;
            }
            c.late_released = c.late_released.wrapping_add(1);
            due = now_us;
        }
        if pulled_in {
            c.pulled_in = c.pulled_in.wrapping_add(1);
        }
        if map.is_none() {
            c.unsynced = c.unsynced.wrapping_add(1);
        }
        c.queued = c.queued.wrapping_add(1);
        let entry = Entry {
            seq,
            due_us: due,
            payload,
        };
        if self.len < N {
            self.insert(at, entry);
            return Pushed::Queued { due_us: due };
        }
        // Full: the oldest of the N + 1 frames leaves at once.
        c.overflow_forced = c.overflow_forced.wrapping_add(1);
        let forced = if at == 0 {
            c.released = c.released.wrapping_add(1);
            self.last_released = Some(seq);
            Released {
                seq,
                due_us: due,
                payload: entry.payload,
            }
        } else {
            match self.pop_front() {
                Some(front) => {
                    self.insert(at - 1, entry);
                    front
                }
                // Unreachable (full with N > 0 means a front exists); nothing is lost.
                None => Released {
                    seq,
                    due_us: due,
                    payload: entry.payload,
                },
            }
        };
        Pushed::Overflow {
            due_us: due,
            forced,
        }
    }

    /// Inserts at position `at` of the order (the caller checked the order and that
    /// `len < N`). Shifts indices with swaps, not `rotate`, whose length checks could panic.
    fn insert(&mut self, at: usize, entry: Entry<P>) {
        let Some(free) = self.slots.iter().position(Option::is_none) else {
            return;
        };
        let Some(tail) = self.order.get_mut(at..=self.len) else {
            return;
        };
        if let Some(slot) = self.slots.get_mut(free) {
            *slot = Some(entry);
        }
        let mut carry = free;
        for i in tail.iter_mut() {
            core::mem::swap(i, &mut carry);
        }
        self.len += 1;
    }

    fn pop_front(&mut self) -> Option<Released<P>> {
        let order = self.order.get_mut(..self.len)?;
        let front = *order.first()?;
        let entry = self.slots.get_mut(front)?.take()?;
        let mut carry = front;
        for i in order.iter_mut().rev() {
            core::mem::swap(i, &mut carry);
        }
        self.len -= 1;
        self.last_released = Some(entry.seq);
        self.counters.released = self.counters.released.wrapping_add(1);
        Some(Released {
            seq: entry.seq,
            due_us: entry.due_us,
            payload: entry.payload,
        })
    }

    /// The next frame if it is due at `now_us` (call until `None`). Frames leave in sequence
    /// order: a due frame waits behind an older one that is not due yet.
    pub fn pop_due(&mut self, now_us: u64) -> Option<Released<P>> {
        if self.next_due()? > now_us {
            return None;
        }
        self.pop_front()
    }

    /// Drops every held frame and the sequence history (a new host session, an emergency
    /// stop, go to neutral); returns how many were dropped (counted in
    /// [`PlayoutCounters::cleared`]).
    pub fn clear(&mut self) -> usize {
        let n = self.len;
        for e in self.slots.iter_mut() {
            *e = None;
        }
        self.len = 0;
        self.last_released = None;
        let c = &mut self.counters;
        c.cleared = c.cleared.wrapping_add(n as u32);
        n
    }

    /// Forgets the sequence history only (after a watchdog trip, which clears the device
    /// core's): held frames stay and leave at their due times, and the next frame is taken
    /// whatever its number (a restarted host's stream is not dropped as stale for long).
    pub fn forget_history(&mut self) {
        self.last_released = None;
    }
}

#[cfg(test)]
mod tests;
