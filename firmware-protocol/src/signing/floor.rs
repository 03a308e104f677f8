//! The replay floor a device keeps across restarts (`PROTOCOL.md` §10.4 P4): a small
//! non-volatile store ([`FloorStore`]) and the lease rule that bounds its writes
//! ([`FloorLease`]).

use core::convert::Infallible;

use super::TIMESTAMP_MAX;

/// The lease of P4: what a device stores above its highest accepted timestamp, 10 minutes in
/// signature units, so it writes its store at most once per 10 minutes of signed traffic.
pub const FLOOR_LEASE: u64 = 60_000_000;

/// Non-volatile storage for one replay floor (a flash word, an EEPROM cell, a file).
///
/// [`FloorStore::load`] is called once at start, before any message is verified;
/// [`FloorStore::store`] whenever the lease rule asks (at most once per [`FLOOR_LEASE`] of
/// signed traffic). A store that fails is reported to the caller, who decides (the device
/// keeps the floor in RAM either way).
pub trait FloorStore {
    /// Why the store could not be read or written.
    type Error;
    /// The stored floor, `None` if nothing was ever stored (a new device).
    fn load(&mut self) -> Result<Option<u64>, Self::Error>;
    /// Stores `floor`, replacing the previous value; durable when it returns `Ok`.
    fn store(&mut self, floor: u64) -> Result<(), Self::Error>;
}

/// A floor kept in RAM only: for tests, and for a device that is never restarted without
/// being re-provisioned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryFloor {
    /// What was stored last.
    pub floor: Option<u64>,
    /// How many times it was written.
    pub writes: u32,
}

impl FloorStore for MemoryFloor {
    type Error = Infallible;

    fn load(&mut self) -> Result<Option<u64>, Infallible> {
        Ok(self.floor)
    }

    fn store(&mut self, floor: u64) -> Result<(), Infallible> {
        self.floor = Some(floor);
        self.writes = self.writes.wrapping_add(1);
        Ok(())
    }
}

/// The lease rule of P4: the stored mark, and when a new one is due.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FloorLease {
    stored: u64,
}

impl FloorLease {
    /// A lease whose stored mark is `stored` (what [`FloorStore::load`] gave, 0 for none).
    pub const fn new(stored: u64) -> FloorLease {
        FloorLease { stored }
    }

    /// The mark in the store.
    pub const fn stored(&self) -> u64 {
        self.stored
    }

    /// The mark to store now, if the highest accepted timestamp `high_water` has passed the
    /// stored one: `high_water + FLOOR_LEASE` (at most [`super::TIMESTAMP_MAX`]).
    pub const fn due(&self, high_water: u64) -> Option<u64> {
        if high_water > self.stored {
            let mark = high_water.saturating_add(FLOOR_LEASE);
            Some(if mark > TIMESTAMP_MAX {
                TIMESTAMP_MAX
            } else {
                mark
            })
        } else {
            None
        }
    }

    /// `mark` is now in the store.
    pub fn stored_mark(&mut self, mark: u64) {
        self.stored = self.stored.max(mark);
    }
}
