//! A source's figures: [`SourceCounters`] (atomics its I/O thread and the clock's feed
//! update) and [`SourceStatus`] (a snapshot of them, serialised in `relay --json`).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

use fapstream_protocol::playout::PlayoutCounters;
use serde::Serialize;

/// Why received messages were not relayed, one count per reason (each message counted once).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Rejections {
    /// Datagrams that are not a whole protocol message (bad CRC, truncated, oversized,
    /// unknown type: what the protocol crate's decoder refuses).
    pub malformed: u64,
    /// Messages refused by signature checking (unsigned where a key is required, unknown
    /// key, replayed, bad tag).
    pub unauthenticated: u64,
    /// FAP frames not newer than the last accepted one (reordered or late).
    pub stale: u64,
    /// FAP frames repeating the last accepted one.
    pub duplicate: u64,
    /// FAP frames received during an upstream emergency stop or "go to neutral".
    pub stopped: u64,
    /// Stream messages a relay cannot forward (ChannelTargets: calibrated positions of a
    /// head it does not know).
    pub unsupported: u64,
    /// Messages for another head, of a type only a host receives, from a sender that is not
    /// the session's (`PROTOCOL.md` §13.4), or a Hello older than the session (§13.5).
    pub ignored: u64,
}

/// What the jitter buffer did (the protocol's playout rules, `PROTOCOL.md` §11.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct JitterStatus {
    /// The delay frames are held for, beyond the fastest transit seen, ms.
    pub delay_ms: u64,
    /// Frames taken in (held back until due, or released at once when late).
    pub queued: u64,
    /// Frames released to the clock at their due time.
    pub released: u64,
    /// Frames late on arrival within tolerance, released at once.
    pub late_released: u64,
    /// Frames late beyond tolerance, dropped.
    pub late_dropped: u64,
    /// Frames not newer than the last released one, dropped.
    pub stale_dropped: u64,
    /// Frames with the number of a held one, dropped.
    pub duplicates_dropped: u64,
    /// Frames forced out early because the buffer was full.
    pub overflow_forced: u64,
    /// Frames whose due time was pulled in to the limit ahead.
    pub pulled_in: u64,
    /// Held frames dropped (a new upstream session, an upstream stop, a watchdog trip).
    pub cleared: u64,
    /// Frames held at the moment of the snapshot.
    pub holding: u64,
}

impl JitterStatus {
    /// Frames the buffer dropped, by any rule.
    pub fn dropped(&self) -> u64 {
        self.late_dropped + self.stale_dropped + self.duplicates_dropped + self.cleared
    }
}

/// A snapshot of a source's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SourceStatus {
    /// The address it was opened with.
    pub address: String,
    /// Whether its I/O is still running (a file source: until its last frame was shown).
    pub running: bool,
    /// Who sends (a UDP source: the host's address and session, from its Hello).
    pub sender: Option<String>,
    /// Datagrams received (a file source: frames in the file).
    pub received: u64,
    /// Of them, whole protocol messages (a file source: frames decoded).
    pub decoded: u64,
    /// FAP frames accepted (authenticated, in the session, newer than the last).
    pub frames: u64,
    /// What was not relayed, by reason.
    pub rejected: Rejections,
    /// Frames late on arrival (released at once or dropped by the jitter buffer).
    pub late: u64,
    /// Frames the jitter buffer held back until their due time.
    pub held: u64,
    /// The jitter buffer's counts (`None`: frames are handed over on arrival).
    pub jitter: Option<JitterStatus>,
    /// Frames handed over to the clock thread.
    pub handed_over: u64,
    /// Of them, replaced by a newer one before the clock took them (the clock's rate below
    /// the source's, or a burst).
    pub overwritten: u64,
    /// Frames the clock took (each relayed to every sink at one tick).
    pub taken: u64,
    /// Ticks at which no new frame was there (the last one was repeated, holding the face).
    pub repeated_ticks: u64,
    /// Times upstream silence tripped the source's watchdog: the face is handed over at
    /// neutral, as a head would go (`PROTOCOL.md` §5.6).
    pub watchdog_neutral: u64,
    /// Messages sent back to the sender (Hello, Heartbeat, Telemetry, CommandAck).
    pub replies_sent: u64,
    /// Socket errors (receiving or sending), counted, not fatal.
    pub io_errors: u64,
    /// The last error, if any.
    pub last_error: Option<String>,
    /// The upstream mode the source's device core is in (`idle`, `following`, `watchdog`,
    /// `parked`, `emergency_stop`), when it has one.
    pub mode: Option<String>,
}

/// A source's live counters (shared by its I/O thread, its clock feed and status readers).
#[derive(Debug, Default)]
pub struct SourceCounters {
    pub(crate) running: AtomicBool,
    pub(crate) received: AtomicU64,
    pub(crate) decoded: AtomicU64,
    pub(crate) frames: AtomicU64,
    pub(crate) malformed: AtomicU64,
    pub(crate) unauthenticated: AtomicU64,
    pub(crate) stale: AtomicU64,
    pub(crate) duplicate: AtomicU64,
    pub(crate) stopped: AtomicU64,
    pub(crate) unsupported: AtomicU64,
    pub(crate) ignored: AtomicU64,
    pub(crate) handed_over: AtomicU64,
    pub(crate) overwritten: AtomicU64,
    pub(crate) taken: AtomicU64,
    pub(crate) repeated_ticks: AtomicU64,
    pub(crate) watchdog_neutral: AtomicU64,
    pub(crate) replies_sent: AtomicU64,
    pub(crate) io_errors: AtomicU64,
    /// The last frame's arrival, ns on the engine clock (0: none yet).
    pub(crate) last_frame_ns: AtomicU64,
    jitter: [AtomicU64; 11],
    has_jitter: AtomicBool,
    /// Written rarely (a Hello, an error, a mode change), never on the clock thread.
    text: Mutex<Texts>,
}

#[derive(Debug, Default)]
struct Texts {
    sender: Option<String>,
    last_error: Option<String>,
    mode: Option<String>,
}

/// Adds one to `counter`.
#[inline]
pub(crate) fn bump(counter: &AtomicU64) {
    counter.fetch_add(1, Relaxed);
}

impl SourceCounters {
    /// Stores the jitter buffer's counters (the buffer's own u32s, as of now), its delay
    /// and how many frames it holds.
    pub(crate) fn store_jitter(&self, delay_ms: u64, c: &PlayoutCounters, holding: usize) {
        let values = [
            delay_ms,
            u64::from(c.queued),
            u64::from(c.released),
            u64::from(c.late_released),
            u64::from(c.late_dropped),
            u64::from(c.stale_dropped),
            u64::from(c.duplicates_dropped),
            u64::from(c.overflow_forced),
            u64::from(c.pulled_in),
            u64::from(c.cleared),
            holding as u64,
        ];
        for (slot, v) in self.jitter.iter().zip(values) {
            slot.store(v, Relaxed);
        }
        self.has_jitter.store(true, Relaxed);
    }

    fn jitter(&self) -> Option<JitterStatus> {
        if !self.has_jitter.load(Relaxed) {
            return None;
        }
        let j: Vec<u64> = self.jitter.iter().map(|a| a.load(Relaxed)).collect();
        Some(JitterStatus {
            delay_ms: j[0],
            queued: j[1],
            released: j[2],
            late_released: j[3],
            late_dropped: j[4],
            stale_dropped: j[5],
            duplicates_dropped: j[6],
            overflow_forced: j[7],
            pulled_in: j[8],
            cleared: j[9],
            holding: j[10],
        })
    }

    fn texts(&self) -> std::sync::MutexGuard<'_, Texts> {
        self.text.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Records who sends.
    pub(crate) fn set_sender(&self, sender: String) {
        self.texts().sender = Some(sender);
    }

    /// Counts an I/O error and keeps its text.
    pub(crate) fn io_error(&self, error: String) {
        bump(&self.io_errors);
        self.texts().last_error = Some(error);
    }

    /// Keeps `text` as the last error without counting it (a reader's warnings).
    pub(crate) fn note(&self, text: String) {
        self.texts().last_error = Some(text);
    }

    /// Records the upstream mode when it changed.
    pub(crate) fn set_mode(&self, mode: &str) {
        let mut t = self.texts();
        if t.mode.as_deref() != Some(mode) {
            t.mode = Some(mode.to_string());
        }
    }

    /// A snapshot, under `address`.
    pub fn snapshot(&self, address: &str) -> SourceStatus {
        let get = |a: &AtomicU64| a.load(Relaxed);
        let jitter = self.jitter();
        let texts = self.texts();
        SourceStatus {
            address: address.to_string(),
            running: self.running.load(Relaxed),
            sender: texts.sender.clone(),
            received: get(&self.received),
            decoded: get(&self.decoded),
            frames: get(&self.frames),
            rejected: Rejections {
                malformed: get(&self.malformed),
                unauthenticated: get(&self.unauthenticated),
                stale: get(&self.stale),
                duplicate: get(&self.duplicate),
                stopped: get(&self.stopped),
                unsupported: get(&self.unsupported),
                ignored: get(&self.ignored),
            },
            late: jitter.map_or(0, |j| j.late_released + j.late_dropped),
            held: jitter.map_or(0, |j| j.queued - j.late_released.min(j.queued)),
            jitter,
            handed_over: get(&self.handed_over),
            overwritten: get(&self.overwritten),
            taken: get(&self.taken),
            repeated_ticks: get(&self.repeated_ticks),
            watchdog_neutral: get(&self.watchdog_neutral),
            replies_sent: get(&self.replies_sent),
            io_errors: get(&self.io_errors),
            last_error: texts.last_error.clone(),
            mode: texts.mode.clone(),
        }
    }
}
