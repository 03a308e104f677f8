//! What a [`Device`] sends of its own: its Hello, Telemetry pages, Heartbeats and clock
//! exchanges, numbered in the device's sequence spaces (`PROTOCOL.md` §2, §5, §11).

use heapless::Vec;

use super::dispatch::{
    DEVICE_TYPES, Device, TIME_SYNC_FAST_INTERVAL_US, TIME_SYNC_FAST_SAMPLES, TIME_SYNC_INTERVAL_US,
};
use crate::fap_set::FapMask;
use crate::message::{
    Body, Header, Heartbeat, Hello, MAX_CHANNELS, MAX_REPLAY_FLOOR, Message, PROTOCOL_VERSION,
    Telemetry, capabilities,
};

impl<const N: usize, const P: usize> Device<N, P> {
    /// The replay floor the Hello reports (`PROTOCOL.md` §10.4 P4): the one the firmware set
    /// ([`Device::set_replay_floor`]) or the verifier's high water, whichever is higher,
    /// limited to 48 bits.
    fn replay_floor(&self) -> u64 {
        self.replay_floor
            .max(self.auth.replay_floor())
            .min(MAX_REPLAY_FLOOR)
    }

    /// The device's Hello (`PROTOCOL.md` §5.1): its channels, the FAPs its calibration uses,
    /// its identity, rates and intervals, and the session it has adopted.
    pub fn hello(&self) -> Hello {
        let mut faps = FapMask::empty();
        for channel in self.head.channels() {
            for term in channel.config().terms.as_slice() {
                faps.set(usize::from(term.fap), true);
            }
        }
        let playout = if self.playout.config().is_some() {
            capabilities::TIME_SYNC | capabilities::PLAYOUT
        } else {
            0
        };
        Hello {
            min_version: PROTOCOL_VERSION,
            max_version: PROTOCOL_VERSION,
            channel_count: u8::try_from(self.head.channel_count()).unwrap_or(u8::MAX),
            max_rate_hz: self.info.max_rate_hz,
            capabilities: self.info.capabilities
                | playout
                | capabilities::FAP_FRAMES
                | capabilities::CHANNEL_TARGETS
                | capabilities::TELEMETRY
                | capabilities::SIGNING
                | if self.requires_signing() {
                    capabilities::SIGNING_REQUIRED
                } else {
                    0
                },
            faps_supported: faps,
            session: self.session,
            identity: self.info.identity,
            links: self.info.links,
            heartbeat_interval_ms: self.info.heartbeat_interval_ms,
            telemetry_interval_ms: self.info.telemetry_interval_ms,
            playout_delay_ms: self.playout.delay_ms(),
            stop_id: self.stop_id,
            replay_floor: self.replay_floor(),
        }
    }

    /// The next Telemetry page (`PROTOCOL.md` §5.8): mode, counters, and the positions of up
    /// to [`MAX_CHANNELS`] channels; successive calls walk through all channels in pages.
    pub fn telemetry(&mut self) -> Telemetry {
        let count = self.head.channel_count().min(usize::from(u8::MAX));
        let first = usize::from(self.page) * MAX_CHANNELS;
        let first = if first >= count { 0 } else { first };
        let mut positions = Vec::new();
        for p in self.head.positions().skip(first).take(MAX_CHANNELS) {
            // `take` bounds the count to the capacity, so `push` cannot fail.
            let _ = positions.push(p);
        }
        let next = first + MAX_CHANNELS;
        self.page = if next >= count {
            0
        } else {
            u8::try_from(next / MAX_CHANNELS).unwrap_or(0)
        };
        let status = self.head.status();
        Telemetry {
            mode: status.mode.as_u8(),
            last_applied_seq: status.last_applied_seq,
            stop_id: self.stop_id,
            counters: self.counters(),
            channel_count: count as u8,
            first_channel: first as u8,
            positions,
        }
    }

    /// Wraps a body the device sends in a header: its head id, the next sequence number of
    /// the body's sequence space, its clock `now_us` (mod 2^32), `FROM_DEVICE` set.
    pub fn message(&mut self, body: Body, now_us: u64) -> Message {
        let ty = body.msg_type();
        let mut seq = 0;
        for (space, counter) in DEVICE_TYPES.iter().zip(self.tx_seq.iter_mut()) {
            if *space == ty {
                seq = *counter;
                *counter = counter.wrapping_add(1);
            }
        }
        Message::new(
            Header {
                head_id: self.info.head_id,
                seq,
                timestamp_us: now_us as u32,
                from_device: true,
            },
            body,
        )
    }

    /// Gives the head every held stream message due by `now_us` (each at its due time),
    /// advances the head to `now_us` and returns the next message the device is due to send
    /// on its own, if any: its Hello once at start-up (so a host learns of a restart), then
    /// Heartbeat, TimeSyncRequest and Telemetry at their intervals. Call until it returns
    /// `None`.
    pub fn poll(&mut self, now_us: u64) -> Option<Message> {
        self.playout.release(&mut self.head, now_us, None);
        let mode = self.head.tick(now_us);
        self.playout.note_trips(&self.head);
        let start = *self.started_us.get_or_insert(now_us);
        if !self.announced {
            self.announced = true;
            self.next_heartbeat_us = now_us;
            self.next_telemetry_us = now_us;
            self.last_sync_us = None;
            let hello = self.hello();
            return Some(self.message(Body::Hello(hello), now_us));
        }
        let hb = u64::from(self.info.heartbeat_interval_ms) * 1000;
        if hb > 0 && now_us >= self.next_heartbeat_us {
            self.next_heartbeat_us = now_us.saturating_add(hb);
            let uptime_ms = (now_us.saturating_sub(start) / 1000) as u32;
            let body = Body::Heartbeat(Heartbeat {
                state: mode.as_u8(),
                uptime_ms,
            });
            return Some(self.message(body, now_us));
        }
        let syncs = self.info.capabilities & capabilities::TIME_SYNC != 0 || self.playout.active();
        let taken = self
            .time_sync
            .counters()
            .samples
            .wrapping_sub(self.sync_base);
        let interval = if taken < TIME_SYNC_FAST_SAMPLES {
            TIME_SYNC_FAST_INTERVAL_US
        } else {
            TIME_SYNC_INTERVAL_US
        };
        let sync_due = self
            .last_sync_us
            .is_none_or(|last| now_us >= last.saturating_add(interval));
        if syncs && sync_due {
            self.last_sync_us = Some(now_us);
            let body = Body::TimeSyncRequest(self.time_sync.request(now_us));
            return Some(self.message(body, now_us));
        }
        let tm = u64::from(self.info.telemetry_interval_ms) * 1000;
        if tm > 0 && now_us >= self.next_telemetry_us {
            self.next_telemetry_us = now_us.saturating_add(tm);
            let body = Body::Telemetry(self.telemetry());
            return Some(self.message(body, now_us));
        }
        None
    }
}
