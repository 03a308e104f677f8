//! The simulated link: one direction of a link that misbehaves the way real ones do.
//!
//! A [`SimLink`] takes messages at the sender's clock, encodes them with the protocol crate's
//! real framing, sends the units back to back at the link's bit rate (start
//! and stop bits, COBS, CAN stuff bits and tails counted), holds at most
//! [`LinkSpec::queue`] messages waiting for the transmitter (a new message beyond that
//! pushes out the oldest waiting one, counted as dropped at the sender: nothing queues without
//! bound), and then, per unit, applies loss, bit errors, latency and jitter
//! (first in, first out), and per message reordering and duplication; units in flight
//! across a scheduled disconnect are lost. [`SimLink::poll`] hands out every unit that has
//! arrived by a given time, in arrival order.
//!
//! Time is the caller's µs clock: the same link runs in virtual time (trials, where a 10 s
//! trial takes milliseconds) and in real time (the loopback link and the `sim --listen`
//! bridge pass a monotonic clock). Every random choice comes from one ChaCha8 stream per
//! link, seeded by the caller, drawn in a fixed order: the same seed and the same calls give
//! the same deliveries, bit for bit.

mod faults;
mod framing;
mod spec;

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use fapstream_protocol::Error;
use fapstream_protocol::device::Source;
use fapstream_protocol::message::{Body, Message};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

pub use framing::{
    CAN_HOST_NODE, DATAGRAM_OVERHEAD_BYTES, Decoder, Payload, Unit, encode_bytes_units,
    encode_units,
};
pub use spec::{
    DEFAULT_CAN_BITRATE, DEFAULT_FD_DATA_BITRATE, DEFAULT_REORDER_DELAY_US, LinkSpec, Outage,
    SpecError, Transport,
};

/// Per-message counters of one link direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounts {
    /// Messages the sender offered.
    pub offered: u64,
    /// Pushed out of the full sender queue before their transmission began.
    pub dropped_at_sender: u64,
    /// Transmitted (offered less dropped at the sender, less those still waiting).
    pub transmitted: u64,
    /// With at least one unit lost on the link (loss, or a destroyed CAN frame).
    pub lost: u64,
    /// With at least one unit lost to a scheduled disconnect.
    pub lost_disconnected: u64,
    /// With at least one delivered unit carrying flipped bits.
    pub damaged: u64,
    /// Delivered twice.
    pub duplicated: u64,
    /// Held back so that later messages overtook them.
    pub reordered: u64,
}

/// Counters of one link direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LinkStats {
    /// Every message.
    pub messages: LinkCounts,
    /// FapFrame messages only.
    pub fap_frames: LinkCounts,
    /// Units put on the wire (serial frames, datagrams, CAN frames), duplicates included.
    pub units_sent: u64,
    /// Units delivered to the receiver.
    pub units_delivered: u64,
    /// Bits flipped in delivered units.
    pub bits_flipped: u64,
    /// Bits on the wire, framing overhead included.
    pub wire_bits: u64,
}

/// One unit arriving at the receiver.
#[derive(Clone, Debug, PartialEq)]
pub struct Delivery {
    /// Arrival time, µs on the caller's clock.
    pub arrival_us: u64,
    /// What arrived (possibly damaged).
    pub payload: Payload,
    /// The host end of the message it belongs to, as the real link behind named it: its
    /// sender on the way to the head, where it goes on the way back (`None`: the head has
    /// bound no host yet). [`Source::PointToPoint`] unless the sender said otherwise.
    pub peer: Option<Source>,
}

/// What [`SimLink::send`] did with a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SendOutcome {
    /// Its transmission began at once.
    Transmitting,
    /// It waits for the transmitter.
    Queued,
    /// It waits; the oldest waiting message was dropped to make room.
    QueuedDroppedOldest,
    /// The queue holds nothing (`queue=0`) and the transmitter is busy: dropped.
    Dropped,
}

#[derive(Clone, Debug)]
struct Waiting {
    units: Vec<Unit>,
    offered_us: u64,
    is_frame: bool,
    peer: Option<Source>,
}

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct InFlight {
    arrival_us: u64,
    order: u64,
    payload: PayloadKey,
}

/// Payloads are kept in a side table so the heap orders by time only.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct PayloadKey(usize);

/// One direction of a simulated link (see the module docs).
#[derive(Clone, Debug)]
pub struct SimLink {
    spec: LinkSpec,
    rng: ChaCha8Rng,
    tx_free_us: f64,
    waiting: VecDeque<Waiting>,
    heap: BinaryHeap<Reverse<InFlight>>,
    payloads: Vec<Option<(Payload, Option<Source>)>>,
    free_slots: Vec<usize>,
    fifo_arrival_us: u64,
    order: u64,
    started: bool,
    stats: LinkStats,
}

impl SimLink {
    /// A link behaving as `spec`, its random choices drawn from ChaCha8 seeded with `seed`
    /// on stream `stream` (give the two directions of one link different streams).
    pub fn new(spec: LinkSpec, seed: u64, stream: u64) -> SimLink {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        SimLink {
            spec,
            rng,
            tx_free_us: 0.0,
            waiting: VecDeque::new(),
            heap: BinaryHeap::new(),
            payloads: Vec::new(),
            free_slots: Vec::new(),
            fifo_arrival_us: 0,
            order: 0,
            started: false,
            stats: LinkStats::default(),
        }
    }

    /// The link's behaviour.
    pub fn spec(&self) -> &LinkSpec {
        &self.spec
    }

    /// The counters so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Messages waiting for the transmitter.
    pub fn queued(&self) -> usize {
        self.waiting.len()
    }

    /// Units on their way.
    pub fn in_flight(&self) -> usize {
        self.heap.len()
    }

    /// Offers `msg` to the link at `now_us` (calls must not go back in time).
    pub fn send(&mut self, msg: &Message, now_us: u64) -> Result<SendOutcome, Error> {
        self.pump(now_us);
        let serial = matches!(self.spec.transport, Transport::Serial { .. });
        let units = encode_units(msg, self.spec.transport, serial && !self.started)?;
        self.started = true;
        let is_frame = matches!(msg.body, Body::FapFrame(_));
        Ok(self.offer(units, is_frame, Some(Source::PointToPoint), now_us))
    }

    /// [`SimLink::send`] for an encoded message (a signed one included): its bytes as they
    /// are, `is_frame` for the FapFrame counters, `priority` its CAN priority.
    pub fn send_bytes(
        &mut self,
        bytes: &[u8],
        is_frame: bool,
        priority: u8,
        now_us: u64,
    ) -> Result<SendOutcome, Error> {
        self.send_bytes_for(
            bytes,
            is_frame,
            priority,
            Some(Source::PointToPoint),
            now_us,
        )
    }

    /// [`SimLink::send_bytes`] with the host end the message is from or for (its units'
    /// [`Delivery::peer`]).
    pub fn send_bytes_for(
        &mut self,
        bytes: &[u8],
        is_frame: bool,
        priority: u8,
        peer: Option<Source>,
        now_us: u64,
    ) -> Result<SendOutcome, Error> {
        self.pump(now_us);
        let serial = matches!(self.spec.transport, Transport::Serial { .. });
        let units = encode_bytes_units(
            bytes,
            priority,
            self.spec.transport,
            serial && !self.started,
        )?;
        self.started = true;
        Ok(self.offer(units, is_frame, peer, now_us))
    }

    /// Queues or starts one message's units.
    fn offer(
        &mut self,
        units: Vec<Unit>,
        is_frame: bool,
        peer: Option<Source>,
        now_us: u64,
    ) -> SendOutcome {
        self.count(is_frame, |c| c.offered += 1);
        let w = Waiting {
            units,
            offered_us: now_us,
            is_frame,
            peer,
        };
        if self.waiting.is_empty() && self.tx_free_us <= now_us as f64 {
            self.transmit(w);
            return SendOutcome::Transmitting;
        }
        if self.spec.queue == 0 {
            self.count(is_frame, |c| c.dropped_at_sender += 1);
            return SendOutcome::Dropped;
        }
        self.waiting.push_back(w);
        if self.waiting.len() > self.spec.queue {
            if let Some(old) = self.waiting.pop_front() {
                self.count(old.is_frame, |c| c.dropped_at_sender += 1);
            }
            return SendOutcome::QueuedDroppedOldest;
        }
        SendOutcome::Queued
    }

    /// Moves every unit that has arrived by `now_us` into `out`, in arrival order.
    pub fn poll(&mut self, now_us: u64, out: &mut Vec<Delivery>) {
        self.pump(now_us);
        while let Some(Reverse(top)) = self.heap.peek() {
            if top.arrival_us > now_us {
                break;
            }
            let Some(Reverse(item)) = self.heap.pop() else {
                break;
            };
            let slot = item.payload.0;
            if let Some((payload, peer)) = self.payloads.get_mut(slot).and_then(Option::take) {
                self.free_slots.push(slot);
                out.push(Delivery {
                    arrival_us: item.arrival_us,
                    payload,
                    peer,
                });
            }
        }
    }

    /// The next time something happens on the link (an arrival or the start of a waiting
    /// message's transmission), if anything is pending.
    pub fn next_event_us(&self) -> Option<u64> {
        let arrival = self.heap.peek().map(|Reverse(i)| i.arrival_us);
        let start = (!self.waiting.is_empty()).then(|| self.tx_free_us.ceil() as u64);
        match (arrival, start) {
            (Some(a), Some(s)) => Some(a.min(s)),
            (a, s) => a.or(s),
        }
    }

    fn count(&mut self, is_frame: bool, f: impl Fn(&mut LinkCounts)) {
        f(&mut self.stats.messages);
        if is_frame {
            f(&mut self.stats.fap_frames);
        }
    }

    /// Starts the transmission of waiting messages whose turn came by `now_us`.
    fn pump(&mut self, now_us: u64) {
        while self.tx_free_us <= now_us as f64 {
            let Some(w) = self.waiting.pop_front() else {
                break;
            };
            self.transmit(w);
        }
    }

    fn store(&mut self, payload: (Payload, Option<Source>)) -> PayloadKey {
        if let Some(slot) = self.free_slots.pop() {
            self.payloads[slot] = Some(payload);
            PayloadKey(slot)
        } else {
            self.payloads.push(Some(payload));
            PayloadKey(self.payloads.len() - 1)
        }
    }

    /// Puts one message's units on the wire and decides the fate of each.
    fn transmit(&mut self, w: Waiting) {
        let mut t = self.tx_free_us.max(w.offered_us as f64);
        let spec = &self.spec;
        let (loss, ber, jitter, latency) = (spec.loss, spec.ber, spec.jitter_us, spec.latency_us);
        let serial = matches!(spec.transport, Transport::Serial { .. });
        let reorder = spec.reorder > 0.0 && self.rng.random::<f64>() < spec.reorder;
        let dup = spec.dup > 0.0 && self.rng.random::<f64>() < spec.dup;
        let hold_us = if reorder {
            self.rng.random_range(1..=spec.reorder_delay_us.max(1))
        } else {
            0
        };
        let (mut lost, mut lost_down, mut damaged) = (false, false, false);
        for unit in &w.units {
            let start = t;
            t += unit.wire_us;
            self.stats.wire_bits += unit.wire_bits;
            for copy in 0..=usize::from(dup) {
                self.stats.units_sent += 1;
                let mut payload = unit.payload.clone();
                let is_lost = loss > 0.0 && self.rng.random::<f64>() < loss;
                let d = faults::damage(&mut self.rng, ber, serial, &mut payload, unit.wire_bits);
                let jitter_us = if jitter > 0 {
                    self.rng.random_range(0..=jitter)
                } else {
                    0
                };
                // A copy follows its original after one more unit time.
                let end = t + copy as f64 * unit.wire_us;
                let mut arrival = end.ceil() as u64 + latency + jitter_us;
                if reorder {
                    arrival += hold_us;
                } else {
                    arrival = arrival.max(self.fifo_arrival_us);
                    self.fifo_arrival_us = arrival;
                }
                if self.spec.down_during(start.floor() as u64, arrival) {
                    lost_down = true;
                } else if is_lost || d.destroyed {
                    lost = true;
                } else {
                    if d.flipped > 0 {
                        damaged = true;
                        self.stats.bits_flipped += u64::from(d.flipped);
                    }
                    self.stats.units_delivered += 1;
                    let key = self.store((payload, w.peer));
                    self.order += 1;
                    self.heap.push(Reverse(InFlight {
                        arrival_us: arrival,
                        order: self.order,
                        payload: key,
                    }));
                }
            }
        }
        self.tx_free_us = t;
        self.count(w.is_frame, |c| {
            c.transmitted += 1;
            c.lost += u64::from(lost);
            c.lost_disconnected += u64::from(lost_down);
            c.damaged += u64::from(damaged);
            c.duplicated += u64::from(dup);
            c.reordered += u64::from(reorder);
        });
    }
}
