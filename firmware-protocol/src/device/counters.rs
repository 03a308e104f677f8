//! Telemetry counters of the device core.
//!
//! All counters are `u32` and wrap around (modulo 2^32) like SNMP `Counter32`: a reader
//! takes differences between two reports with `wrapping_sub`. They never saturate or panic.

/// Counts of what the device did with the traffic it saw. Carried by the Telemetry message.
///
/// Invariant: `frames_received == frames_applied + stale_dropped + duplicates_dropped
/// + ignored_estop + ignored_parked` (modulo 2^32).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Counters {
    /// FAP frames handed to [`Head::apply`](super::Head::apply), whatever became of them.
    pub frames_received: u32,
    /// Frames that changed the targets (newer sequence number, normal operation).
    pub frames_applied: u32,
    /// Frames dropped because their sequence number was older than the last applied one
    /// (reordered or late deliveries).
    pub stale_dropped: u32,
    /// Frames dropped because their sequence number equalled the last applied one.
    pub duplicates_dropped: u32,
    /// Forward jumps in the stream's sequence space: an applied frame whose number is not
    /// the newest seen + 1. The frames in between were lost, or are late (a late frame then
    /// counts as stale).
    pub out_of_order: u32,
    /// Total stream sequence numbers jumped over by those forward jumps (`PROTOCOL.md` §2:
    /// Heartbeats and Commands have sequence spaces of their own and never count here).
    pub frames_missed: u32,
    /// Frames the framing layer rejected for a bad CRC ([`Head::note_crc_error`](super::Head::note_crc_error)).
    pub crc_errors: u32,
    /// Times the watchdog fired (frame silence while following) and sent the head to neutral.
    pub watchdog_trips: u32,
    /// Frames received, counted and not applied while the emergency stop was active.
    pub ignored_estop: u32,
    /// Frames received, counted and not applied while parked by "go to neutral".
    pub ignored_parked: u32,
}

/// Adds one to a wrapping counter.
pub(crate) fn bump(counter: &mut u32) {
    *counter = counter.wrapping_add(1);
}
