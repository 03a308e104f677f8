//! The simulated head: the device core of `fapstream_protocol::device` (exactly what
//! firmware runs) behind the link's real receiver, with servo dynamics after it and
//! Telemetry sent back at the profile's rate.
//!
//! - [`profile`]: the calibration profile (TOML) with errors that name field and line;
//! - [`servo`]: first-order lag, speed and acceleration limits and dead band of each actuator.

pub mod profile;
pub mod servo;

use fapstream_protocol::device::{Head, Mode};
use fapstream_protocol::device_map::{self, Handled};
use fapstream_protocol::{Body, Error, Header, MAX_CHANNELS, Message};
use serde::Serialize;

use super::link::{Decoder, Delivery, Payload, Transport};
pub use profile::{ChannelProfile, Profile, ProfileError};
pub use servo::{Servo, ServoModel};

/// Longest servo integration step, µs.
pub const SERVO_STEP_US: u64 = 1000;

/// Messages the head's receiver threw away, by cause.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Rejections {
    /// Failed the CRC-32C.
    pub crc: u64,
    /// Malformed COBS or a frame longer than any message (serial).
    pub framing: u64,
    /// Broke CAN segmentation (lost, repeated or damaged frames; bad identifier).
    pub can: u64,
    /// Any other check of `PROTOCOL.md` §4 (length, version, flags, type, fields).
    pub other: u64,
}

impl Rejections {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.crc + self.framing + self.can + self.other
    }

    fn count(&mut self, e: &Error) {
        match e {
            Error::BadCrc => self.crc += 1,
            Error::Cobs | Error::FrameTooLong => self.framing += 1,
            Error::Can(_) => self.can += 1,
            _ => self.other += 1,
        }
    }
}

/// What became of one received unit.
#[derive(Clone, Debug, PartialEq)]
pub enum HeadEvent {
    /// A message passed every check and was handed to the device core.
    Decoded {
        /// The message as decoded.
        message: Box<Message>,
        /// What the device core did with it.
        handled: Handled,
        /// When, µs.
        at_us: u64,
    },
    /// The receiver rejected a frame.
    Rejected {
        /// Why.
        error: Error,
        /// When, µs.
        at_us: u64,
    },
}

/// A simulated head (see the module docs).
#[derive(Clone, Debug)]
pub struct SimHead {
    profile: Profile,
    head: Head<MAX_CHANNELS>,
    servos: Vec<Servo>,
    decoder: Decoder,
    telemetry_period_us: u64,
    next_telemetry_us: u64,
    clock_us: Option<u64>,
    seq: u16,
    rejections: Rejections,
    telemetry_sent: u64,
    decoded: Vec<Result<Message, Error>>,
}

impl SimHead {
    /// A head for `profile` behind a receiver for `transport`, every channel at neutral.
    pub fn new(profile: Profile, transport: Transport) -> Result<SimHead, ProfileError> {
        let head = Head::new(&profile.channel_configs(), profile.head_config()).map_err(|e| {
            ProfileError {
                path: profile.name.clone(),
                line: 0,
                message: e.to_string(),
            }
        })?;
        let servos = profile
            .channels
            .iter()
            .map(|c| Servo::new(c.servo, c.config.range.neutral))
            .collect();
        let telemetry_period_us = (1e6 / profile.telemetry_hz).round().max(1.0) as u64;
        Ok(SimHead {
            profile,
            head,
            servos,
            decoder: Decoder::new(transport),
            telemetry_period_us,
            next_telemetry_us: telemetry_period_us,
            clock_us: None,
            seq: 0,
            rejections: Rejections::default(),
            telemetry_sent: 0,
            decoded: Vec::new(),
        })
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The device core.
    pub fn core(&self) -> &Head<MAX_CHANNELS> {
        &self.head
    }

    /// The servos, in channel order.
    pub fn servos(&self) -> &[Servo] {
        &self.servos
    }

    /// Frames the receiver rejected so far.
    pub fn rejections(&self) -> Rejections {
        self.rejections
    }

    /// Telemetry messages sent so far.
    pub fn telemetry_sent(&self) -> u64 {
        self.telemetry_sent
    }

    /// The head's current mode.
    pub fn mode(&self) -> Mode {
        self.head.mode()
    }

    fn reply_header(&mut self, now_us: u64) -> Header {
        let h = Header {
            head_id: self.profile.head_id,
            seq: self.seq,
            timestamp_us: now_us as u32,
            from_device: true,
        };
        self.seq = self.seq.wrapping_add(1);
        h
    }

    /// Takes one delivered unit at its arrival time: moves everything up to then, decodes,
    /// and hands every complete message to the device core. A host Hello is answered with
    /// the head's own Hello (its identity) in `replies`.
    pub fn receive(
        &mut self,
        delivery: &Delivery,
        events: &mut Vec<HeadEvent>,
        replies: &mut Vec<Message>,
    ) {
        self.receive_payload(&delivery.payload, delivery.arrival_us, events, replies);
    }

    /// [`SimHead::receive`] for a payload arriving at `at_us`.
    pub fn receive_payload(
        &mut self,
        payload: &Payload,
        at_us: u64,
        events: &mut Vec<HeadEvent>,
        replies: &mut Vec<Message>,
    ) {
        self.advance(at_us, replies);
        let mut decoded = std::mem::take(&mut self.decoded);
        decoded.clear();
        self.decoder.push(payload, &mut decoded);
        for r in decoded.drain(..) {
            match r {
                Ok(message) => {
                    let handled =
                        device_map::handle(&mut self.head, self.profile.head_id, &message, at_us);
                    if handled == Handled::Hello {
                        let hello = device_map::device_hello(&self.head, self.profile.max_rate_hz);
                        let header = self.reply_header(at_us);
                        replies.push(Message::new(header, Body::Hello(hello)));
                    }
                    events.push(HeadEvent::Decoded {
                        message: Box::new(message),
                        handled,
                        at_us,
                    });
                }
                Err(error) => {
                    self.rejections.count(&error);
                    if error == Error::BadCrc {
                        self.head.note_crc_error();
                    }
                    events.push(HeadEvent::Rejected { error, at_us });
                }
            }
        }
        self.decoded = decoded;
    }

    /// Advances the device core and the servos to `now_us` and queues any Telemetry due.
    pub fn advance(&mut self, now_us: u64, replies: &mut Vec<Message>) {
        let Some(mut t) = self.clock_us else {
            self.head.tick(now_us);
            self.clock_us = Some(now_us);
            self.next_telemetry_us = now_us + self.telemetry_period_us;
            return;
        };
        while t < now_us {
            let next = (t + SERVO_STEP_US)
                .min(now_us)
                .min(self.next_telemetry_us.max(t + 1));
            self.head.tick(next);
            let dt_s = (next - t) as f32 * 1e-6;
            for (servo, channel) in self.servos.iter_mut().zip(self.head.channels()) {
                servo.step(channel.position(), dt_s);
            }
            t = next;
            if t >= self.next_telemetry_us {
                let header = self.reply_header(t);
                replies.push(device_map::telemetry_message(&self.head, header));
                self.telemetry_sent += 1;
                self.next_telemetry_us += self.telemetry_period_us;
            }
        }
        self.clock_us = Some(t.max(now_us));
    }

    /// Commanded positions (the device core's output), channel order.
    pub fn commanded(&self) -> impl Iterator<Item = f32> + '_ {
        self.head.positions()
    }

    /// Actual positions (the servos), channel order.
    pub fn actual(&self) -> impl Iterator<Item = f32> + '_ {
        self.servos.iter().map(Servo::position)
    }
}
