//! Time synchronisation: the device learns how the host's clock (the u32 µs `timestamp_us` of
//! every header, wrapping every 71.6 min) maps to its own monotonic u64 µs clock, so it can
//! apply frames at their intended time (`PROTOCOL.md` §11, [`crate::playout`]).
//!
//! The exchange is NTP's, started by the device, which is the side that needs the answer:
//!
//! 1. the device sends [`TimeSyncRequest`] with its clock `t1` ([`TimeSync::request`]);
//! 2. the host stamps its clock when the request arrives (`t2`) and when the reply leaves
//!    (`t3`) and sends [`TimeSyncReply`] `{t1, t2, t3}`;
//! 3. the device stamps the reply's arrival `t4` ([`TimeSync::on_reply`]). Offset (device minus
//!    host) `((t1 - t2) + (t4 - t3)) / 2`, round trip `(t4 - t1) - (t3 - t2)`.
//!
//! [`TimeSync`] keeps the last `W` samples and answers with the one of least round trip
//! (its offset error is at most half its round trip, whatever the jitter of the others),
//! corrected for the clocks' drift measured across the window ([`ClockMap`]).

use crate::cursor::{Reader, Writer};
use crate::error::Error;

/// Device to host: "stamp this and send it back".
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TimeSyncRequest {
    /// `t1`: the device's clock when it sent the request, µs.
    pub device_send_us: u64,
}

impl TimeSyncRequest {
    /// Body bytes.
    pub const BODY_LEN: usize = 8;

    /// Writes the body into `out`; returns [`Self::BODY_LEN`] or [`Error::BufferTooSmall`].
    pub fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        let mut w = Writer::new(out);
        w.put(&self.device_send_us.to_le_bytes())?;
        Ok(w.len())
    }

    /// Reads a body of exactly [`Self::BODY_LEN`] bytes ([`Error::BadLength`] otherwise).
    pub fn decode_body(body: &[u8]) -> Result<Self, Error> {
        let mut r = Reader::new(body);
        let device_send_us = u64::from_le_bytes(r.take()?);
        r.finish()?;
        Ok(TimeSyncRequest { device_send_us })
    }
}

/// Host to device: the request's `t1` echoed, with the host's receive and send times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TimeSyncReply {
    /// `t1`, copied from the request (the device matches the reply to it).
    pub device_send_us: u64,
    /// `t2`: the host's clock (the header clock, µs mod 2^32) when the request arrived.
    pub host_receive_us: u32,
    /// `t3`: the host's clock when it sent this reply.
    pub host_send_us: u32,
}

impl TimeSyncReply {
    /// Body bytes.
    pub const BODY_LEN: usize = 16;
    /// The longest the host may hold a request (`t3 - t2`), µs; a longer hold is
    /// [`Error::InvalidField`] `"host_send_us"`.
    pub const MAX_HOLD_US: u32 = 1_000_000;

    /// Writes the body into `out`; returns [`Self::BODY_LEN`]. Errors: [`Error::BufferTooSmall`],
    /// or [`Error::InvalidField`] if `t3 - t2` (mod 2^32) exceeds [`Self::MAX_HOLD_US`].
    pub fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        self.validate()?;
        let mut w = Writer::new(out);
        w.put(&self.device_send_us.to_le_bytes())?;
        w.u32(self.host_receive_us)?;
        w.u32(self.host_send_us)?;
        Ok(w.len())
    }

    /// Reads a body of exactly [`Self::BODY_LEN`] bytes ([`Error::BadLength`] otherwise), with
    /// the hold check of [`Self::encode_body`].
    pub fn decode_body(body: &[u8]) -> Result<Self, Error> {
        let mut r = Reader::new(body);
        let reply = TimeSyncReply {
            device_send_us: u64::from_le_bytes(r.take()?),
            host_receive_us: r.u32()?,
            host_send_us: r.u32()?,
        };
        r.finish()?;
        reply.validate()?;
        Ok(reply)
    }

    /// How long the host held the request, `t3 - t2` (mod 2^32), µs.
    pub const fn hold_us(&self) -> u32 {
        self.host_send_us.wrapping_sub(self.host_receive_us)
    }

    fn validate(&self) -> Result<(), Error> {
        if self.hold_us() > Self::MAX_HOLD_US {
            Err(Error::InvalidField("host_send_us"))
        } else {
            Ok(())
        }
    }
}

/// One completed exchange.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sample {
    /// The device time the offset refers to: halfway between `t1` and `t4`, µs.
    pub device_us: u64,
    /// Device clock minus host clock, mod 2^32, µs.
    pub offset_us: u32,
    /// Round trip without the host's hold, µs: twice the bound of this sample's offset error.
    pub rtt_us: u32,
}

/// Why [`TimeSync::on_reply`] discarded a reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SyncReject {
    /// No request outstanding, or the echoed `t1` is not the outstanding request's (a late,
    /// duplicated or foreign reply).
    Unexpected,
    /// The round trip exceeds [`TimeSyncConfig::max_rtt_us`].
    RoundTripTooLong,
    /// The times contradict each other: `t4` before `t1`, or the host's hold longer than the
    /// whole round trip beyond what drift explains.
    Inconsistent,
}

/// Limits of the estimator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TimeSyncConfig {
    /// Replies whose round trip exceeds this are discarded, µs.
    pub max_rtt_us: u32,
    /// Samples older than this (device time) are no longer used, µs; with none left the
    /// estimator reports no mapping.
    pub sample_lifetime_us: u64,
    /// The largest clock drift believed, parts per million; measured drift is clamped to it.
    pub max_skew_ppm: u32,
    /// Drift is measured only over samples at least this far apart, µs.
    pub min_skew_span_us: u64,
}

impl Default for TimeSyncConfig {
    /// 250 ms round trips (Wi-Fi), 60 s sample lifetime, ±500 ppm drift measured over ≥ 2 s.
    fn default() -> Self {
        TimeSyncConfig {
            max_rtt_us: 250_000,
            sample_lifetime_us: 60_000_000,
            max_skew_ppm: 500,
            min_skew_span_us: 2_000_000,
        }
    }
}

/// Counts of the estimator (u32, wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct TimeSyncCounters {
    /// Requests made.
    pub requests: u32,
    /// Replies taken as samples.
    pub samples: u32,
    /// Replies discarded as [`SyncReject::Unexpected`].
    pub unexpected: u32,
    /// Replies discarded as [`SyncReject::RoundTripTooLong`].
    pub rtt_too_long: u32,
    /// Replies discarded as [`SyncReject::Inconsistent`].
    pub inconsistent: u32,
}

/// A snapshot of the estimate: maps host header timestamps to device time and back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ClockMap {
    /// Device time of the sample the offset was taken from, µs.
    pub reference_device_us: u64,
    /// Device minus host at `reference_device_us`, mod 2^32, µs.
    pub offset_us: u32,
    /// Drift of the device clock against the host's, parts per billion (positive: the device
    /// clock runs faster).
    pub skew_ppb: i32,
    /// Round trip of the reference sample, µs (the offset is good to half of it).
    pub rtt_us: u32,
}

impl ClockMap {
    /// Device minus host at device time `device_us`, mod 2^32.
    pub fn offset_at(&self, device_us: u64) -> u32 {
        // f32 (the M4F's FPU): integer division by a variable would bring a panic path, and
        // the drift is good to far below a µs either way. Elapsed is capped at ±2^32 µs.
        const CAP: u64 = 1 << 32;
        let r = self.reference_device_us;
        let elapsed = if device_us >= r {
            (device_us - r).min(CAP) as f32
        } else {
            -((r - device_us).min(CAP) as f32)
        };
        let drift = libm::roundf(elapsed * self.skew_ppb as f32 * 1e-9);
        self.offset_us.wrapping_add(drift as i64 as u32)
    }

    /// The device time of host timestamp `host_us`, taken as the instance of it (mod 2^32)
    /// nearest to `device_now_us` (within ±35 min, wrap-safe). Saturates at 0. The offset is
    /// taken at the mapped time itself (one refinement step), so a timestamp seconds away is
    /// not off by the drift over those seconds.
    pub fn host_to_device(&self, host_us: u32, device_now_us: u64) -> u64 {
        let near = |at: u64| {
            let low = host_us.wrapping_add(self.offset_at(at));
            let delta = low.wrapping_sub(device_now_us as u32) as i32;
            device_now_us.saturating_add_signed(i64::from(delta))
        };
        near(near(device_now_us))
    }

    /// The host clock (mod 2^32) at device time `device_us`.
    pub fn device_to_host(&self, device_us: u64) -> u32 {
        (device_us as u32).wrapping_sub(self.offset_at(device_us))
    }
}

/// The device's time-sync estimator over the last `W` samples (min-round-trip filter with
/// drift correction). Fixed size, no allocation, never panics.
#[derive(Clone, Debug)]
pub struct TimeSync<const W: usize> {
    config: TimeSyncConfig,
    samples: [Option<Sample>; W],
    next: usize,
    outstanding: Option<u64>,
    counters: TimeSyncCounters,
}

impl<const W: usize> TimeSync<W> {
    /// An estimator with no samples.
    pub const fn new(config: TimeSyncConfig) -> Self {
        TimeSync {
            config,
            samples: [None; W],
            next: 0,
            outstanding: None,
            counters: TimeSyncCounters {
                requests: 0,
                samples: 0,
                unexpected: 0,
                rtt_too_long: 0,
                inconsistent: 0,
            },
        }
    }

    /// The request to send now (at device time `now_us`); it replaces any outstanding one.
    pub fn request(&mut self, now_us: u64) -> TimeSyncRequest {
        self.outstanding = Some(now_us);
        self.counters.requests = self.counters.requests.wrapping_add(1);
        TimeSyncRequest {
            device_send_us: now_us,
        }
    }

    /// Takes the host's reply, received at device time `now_us` (`t4`). On success the
    /// sample is stored (replacing the oldest when `W` are held) and returned.
    pub fn on_reply(&mut self, reply: &TimeSyncReply, now_us: u64) -> Result<Sample, SyncReject> {
        let result = self.sample_of(reply, now_us);
        let c = &mut self.counters;
        match result {
            Ok(_) => c.samples = c.samples.wrapping_add(1),
            Err(SyncReject::Unexpected) => c.unexpected = c.unexpected.wrapping_add(1),
            Err(SyncReject::RoundTripTooLong) => c.rtt_too_long = c.rtt_too_long.wrapping_add(1),
            Err(SyncReject::Inconsistent) => c.inconsistent = c.inconsistent.wrapping_add(1),
        }
        let sample = result?;
        if let Some(slot) = self.samples.get_mut(self.next) {
            *slot = Some(sample);
        }
        self.next = if self.next + 1 >= W { 0 } else { self.next + 1 };
        Ok(sample)
    }

    fn sample_of(&mut self, reply: &TimeSyncReply, t4: u64) -> Result<Sample, SyncReject> {
        let t1 = reply.device_send_us;
        if self.outstanding != Some(t1) {
            return Err(SyncReject::Unexpected);
        }
        self.outstanding = None;
        let whole = t4.checked_sub(t1).ok_or(SyncReject::Inconsistent)?;
        let hold = u64::from(reply.hold_us());
        // The host's clock may run up to max_skew faster than ours during its hold.
        let slack = libm::ceilf(hold as f32 * self.config.max_skew_ppm as f32 * 1e-6) as u64 + 1;
        if whole.saturating_add(slack) < hold {
            return Err(SyncReject::Inconsistent);
        }
        let rtt = whole.saturating_sub(hold);
        if rtt > u64::from(self.config.max_rtt_us) {
            return Err(SyncReject::RoundTripTooLong);
        }
        let up = (t1 as u32).wrapping_sub(reply.host_receive_us);
        Ok(Sample {
            device_us: t1 + whole / 2,
            offset_us: up.wrapping_add((rtt / 2) as u32),
            rtt_us: rtt as u32,
        })
    }

    /// The samples still usable at `now_us`.
    fn live(&self, now_us: u64) -> impl Iterator<Item = &Sample> + '_ {
        let lifetime = self.config.sample_lifetime_us;
        self.samples
            .iter()
            .flatten()
            .filter(move |s| now_us.saturating_sub(s.device_us) <= lifetime)
    }

    /// The least-round-trip sample among `candidates` (the newest of equals).
    fn best<'a>(candidates: impl Iterator<Item = &'a Sample>) -> Option<&'a Sample> {
        candidates.min_by_key(|s| (s.rtt_us, u64::MAX - s.device_us))
    }

    /// The estimate at device time `now_us`, `None` before the first sample or when every
    /// sample is older than [`TimeSyncConfig::sample_lifetime_us`].
    pub fn clock_map(&self, now_us: u64) -> Option<ClockMap> {
        let best = Self::best(self.live(now_us))?;
        Some(ClockMap {
            reference_device_us: best.device_us,
            offset_us: best.offset_us,
            skew_ppb: self.skew_ppb(now_us),
            rtt_us: best.rtt_us,
        })
    }

    /// The drift measured across the live samples, parts per billion: the offset change
    /// between the two samples at least [`TimeSyncConfig::min_skew_span_us`] apart whose
    /// error bound `(rtt_a + rtt_b) / 2 / span` is least (the newer pair of equals); 0 if there is no such pair or that
    /// bound exceeds [`TimeSyncConfig::max_skew_ppm`]; clamped to ±`max_skew_ppm`.
    pub fn skew_ppb(&self, now_us: u64) -> i32 {
        // f32 throughout: no integer division by a variable (no panic path on any target).
        let max = (self.config.max_skew_ppm as f32 * 1000.0).min(i32::MAX as f32);
        let min_span = self.config.min_skew_span_us.max(1);
        let mut best: Option<(f32, &Sample, &Sample, f32)> = None;
        for a in self.live(now_us) {
            for b in self.live(now_us) {
                let span = b.device_us.saturating_sub(a.device_us);
                if span < min_span {
                    continue;
                }
                let span = span as f32;
                // The skew's error bound in ppb: half the two round trips over the span.
                let bound = (a.rtt_us as f32 + b.rtt_us as f32) * 0.5e9 / span;
                // Ties: the newer pair (later b, then later a), whatever the slot order.
                let newer = |pa: &Sample, pb: &Sample| {
                    (b.device_us, a.device_us) > (pb.device_us, pa.device_us)
                };
                if best.is_none_or(|(x, pa, pb, _)| bound < x || (bound == x && newer(pa, pb))) {
                    best = Some((bound, a, b, span));
                }
            }
        }
        let Some((bound, a, b, span)) = best else {
            return 0;
        };
        if bound > max {
            return 0;
        }
        let change = b.offset_us.wrapping_sub(a.offset_us) as i32 as f32;
        libm::roundf(change * 1e9 / span).clamp(-max, max) as i32
    }

    /// Forgets every sample and the outstanding request (after the host restarted: its clock
    /// starts anew).
    pub fn reset(&mut self) {
        self.samples = [None; W];
        self.next = 0;
        self.outstanding = None;
    }

    /// The counters so far.
    pub const fn counters(&self) -> TimeSyncCounters {
        self.counters
    }

    /// The configuration in force.
    pub const fn config(&self) -> TimeSyncConfig {
        self.config
    }
}

#[cfg(test)]
mod tests;
