//! The simulated head: the host-side head of [`crate::head`] (the device core of
//! `fapstream_protocol::device`, exactly what firmware runs) with simulated servos as its
//! driver ([`SimServos`]), behind the link's real receiver; Telemetry is sent back at the
//! profile's rate; the firmware's `Device` (session, Hello with identity, Heartbeat,
//! Telemetry pages) is what answers the host.
//!
//! With [`HeadOptions::key`] the device holds a signing key (`PROTOCOL.md` §10.3): it accepts
//! Hello, FapFrame, ChannelTargets, Command and TimeSyncReply only signed with it, counts
//! every rejection, and signs what it sends ([`SimHead::encode_reply`]); with
//! [`HeadOptions::floor_file`] it keeps its replay floor in that file (§10.4 P4), so a
//! restarted head rejects a replay of what it accepted before. With
//! [`HeadOptions::time_sync`] it runs the clock exchange of §11.1 (capability bit 4).
//!
//! - `servo` ([`SimServos`]): first-order lag, speed and acceleration limits and dead band of each
//!   actuator, and [`SimServos`], the driver that integrates them.
//!
//! Every message comes with its link-level sender ([`Delivery::peer`], a
//! [`Source`]) for the device core's sender binding (`PROTOCOL.md` §13.4). The answer to a
//! message goes to its sender; what the head sends on its own (Telemetry, Heartbeat, time
//! sync) goes to its reply address, which moves only where the core says so
//! ([`Handled::moves_reply`]); the `_addressed` methods give each message with where it goes
//! ([`Addressed`]).
//!
//! The calibration profile is [`crate::head::Profile`].

mod servo;

use fapstream_protocol::Error;
use fapstream_protocol::device::{Device, Handled, Head, Mode, Source};
use fapstream_protocol::message::{Identity, MAX_CHANNELS, Message, links};
use serde::Serialize;

use super::link::{Decoder, Delivery, Payload, Transport};
use crate::head::{HeadOptions, HeadSettings, HostHead, Profile, ProfileError};
pub use servo::{Servo, SimServos};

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
        /// What the device core did with it (boxed: a Telemetry answer makes it large).
        handled: Box<Handled>,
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

/// A message the head sends and the host end it goes to (`None`: no host bound yet).
#[derive(Clone, Debug, PartialEq)]
pub struct Addressed {
    /// The message.
    pub message: Message,
    /// Where it goes: the sender of the message it answers, or the head's reply address.
    pub to: Option<Source>,
}

/// Where a [`SimHead`] puts the messages it sends: a `Vec<Message>` for a link with one
/// host (the address is dropped), a `Vec<Addressed>` to keep it.
trait Replies {
    /// Takes one message the head sends, for `to`.
    fn push_to(&mut self, message: Message, to: Option<Source>);
}

impl Replies for Vec<Message> {
    fn push_to(&mut self, message: Message, _to: Option<Source>) {
        self.push(message);
    }
}

impl Replies for Vec<Addressed> {
    fn push_to(&mut self, message: Message, to: Option<Source>) {
        self.push(Addressed { message, to });
    }
}

/// Vendor id the simulated head announces (0x5A17: "SIM").
pub const SIM_VENDOR_ID: u16 = 0x5A17;

/// A simulated head (see the module docs).
#[derive(Debug)]
pub struct SimHead {
    head: HostHead<SimServos>,
    decoder: Decoder,
    rejections: Rejections,
    decoded: Vec<Result<(Message, Vec<u8>), Error>>,
    /// Where what the head sends on its own goes (`PROTOCOL.md` §13.4).
    reply_to: Option<Source>,
    /// What the host-side head sent in one call, before it is addressed.
    sent: Vec<Message>,
}

/// The identity a simulated head announces: the sim's vendor id, the channel count as the
/// model, this crate's version as the firmware, and a hash of the profile name as unit id.
pub fn sim_identity(profile: &Profile) -> Identity {
    let version = |s: &str| s.parse::<u8>().unwrap_or(0);
    let unique_id = profile.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    Identity {
        vendor_id: SIM_VENDOR_ID,
        model_id: profile.channels.len() as u16,
        firmware: [
            version(env!("CARGO_PKG_VERSION_MAJOR")),
            version(env!("CARGO_PKG_VERSION_MINOR")),
            version(env!("CARGO_PKG_VERSION_PATCH")),
        ],
        unique_id,
    }
}

impl SimHead {
    /// A head for `profile` behind a receiver for `transport`, every channel at neutral.
    pub fn new(profile: Profile, transport: Transport) -> Result<SimHead, ProfileError> {
        SimHead::with_options(profile, transport, HeadOptions::default())
    }

    /// [`SimHead::new`] with a signing key and / or time sync.
    pub fn with_options(
        profile: Profile,
        transport: Transport,
        options: HeadOptions,
    ) -> Result<SimHead, ProfileError> {
        let mut identity = sim_identity(&profile);
        if let Some(id) = options.unique_id {
            identity.unique_id = id;
        }
        let settings = HeadSettings {
            identity,
            links: match transport {
                Transport::Serial { .. } => links::SERIAL,
                Transport::Datagram { .. } => links::UDP,
                Transport::Can { .. } => links::CAN,
            },
            period_us: SERVO_STEP_US,
            options,
        };
        let servos = SimServos::new(&profile);
        Ok(SimHead {
            head: HostHead::new(profile, servos, settings)?,
            decoder: Decoder::new(transport),
            rejections: Rejections::default(),
            decoded: Vec::new(),
            reply_to: None,
            sent: Vec::new(),
        })
    }

    /// The host-side head this simulation drives (device core, profile, simulated servos).
    pub fn host(&self) -> &HostHead<SimServos> {
        &self.head
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        self.head.profile()
    }

    /// The device core.
    pub fn core(&self) -> &Head<MAX_CHANNELS> {
        self.head.core()
    }

    /// The firmware's protocol side around the core (session, Hello, Telemetry).
    pub fn device(&self) -> &Device<MAX_CHANNELS> {
        self.head.device()
    }

    /// The servos, in channel order.
    pub fn servos(&self) -> &[Servo] {
        self.head.driver().servos()
    }

    /// Frames the receiver rejected so far.
    pub fn rejections(&self) -> Rejections {
        self.rejections
    }

    /// Telemetry messages sent so far.
    pub fn telemetry_sent(&self) -> u64 {
        self.head.counters().telemetry_sent
    }

    /// Messages the device rejected by signature checking (its Telemetry `auth_rejected`).
    pub fn auth_rejected(&self) -> u64 {
        self.head.counters().auth_rejected
    }

    /// Encodes a message this head sends (from `replies`), signed when it holds a key
    /// ([`HostHead::encode_reply`]).
    pub fn encode_reply(&mut self, m: &Message) -> Result<Vec<u8>, Error> {
        self.head.encode_reply(m)
    }

    /// Failed writes of the replay floor file.
    pub fn floor_errors(&self) -> u64 {
        self.head.counters().floor_errors
    }

    /// The head's current mode.
    pub fn mode(&self) -> Mode {
        self.head.mode()
    }

    /// Where what the head sends on its own goes: the source of the last message the device
    /// core let move it ([`Handled::moves_reply`]); `None` before any.
    pub fn reply_address(&self) -> Option<Source> {
        self.reply_to
    }

    /// Takes one delivered unit at its arrival time from its sender
    /// ([`Delivery::peer`], [`Source::PointToPoint`] if none): moves everything up to then,
    /// decodes, and hands every complete message to the device (the firmware's `Device`
    /// around the core); its answers (its Hello to a host Hello, command acknowledgements)
    /// go to `replies`.
    pub fn receive(
        &mut self,
        delivery: &Delivery,
        events: &mut Vec<HeadEvent>,
        replies: &mut Vec<Message>,
    ) {
        let source = delivery.peer.unwrap_or(Source::PointToPoint);
        let (payload, at_us) = (&delivery.payload, delivery.arrival_us);
        self.receive_into(payload, source, at_us, events, replies);
    }

    /// [`SimHead::receive`], each message the head sends with where it goes: an answer to
    /// the delivery's sender, the rest to the reply address.
    pub fn receive_addressed(
        &mut self,
        delivery: &Delivery,
        events: &mut Vec<HeadEvent>,
        replies: &mut Vec<Addressed>,
    ) {
        let source = delivery.peer.unwrap_or(Source::PointToPoint);
        let (payload, at_us) = (&delivery.payload, delivery.arrival_us);
        self.receive_into(payload, source, at_us, events, replies);
    }

    /// [`SimHead::receive`] for a payload arriving at `at_us` on a point-to-point link.
    pub fn receive_payload(
        &mut self,
        payload: &Payload,
        at_us: u64,
        events: &mut Vec<HeadEvent>,
        replies: &mut Vec<Message>,
    ) {
        self.receive_into(payload, Source::PointToPoint, at_us, events, replies);
    }

    fn receive_into<R: Replies>(
        &mut self,
        payload: &Payload,
        source: Source,
        at_us: u64,
        events: &mut Vec<HeadEvent>,
        replies: &mut R,
    ) {
        self.advance_into(at_us, replies);
        let mut decoded = std::mem::take(&mut self.decoded);
        decoded.clear();
        self.decoder.push_with_bytes(payload, at_us, &mut decoded);
        for r in decoded.drain(..) {
            // The firmware's receive path: the signature is checked on the bytes as they
            // arrived (PROTOCOL.md §10.2), then the message is handled. `Device::receive_from`
            // counts its own link errors; the decoder's are noted here.
            let r = match r {
                Ok((message, bytes)) => self
                    .receive_bytes(&bytes, source, at_us, replies)
                    .map(|handled| (message, handled)),
                Err(error) => {
                    self.head.note_link_error(&error);
                    Err(error)
                }
            };
            match r {
                Ok((message, handled)) => events.push(HeadEvent::Decoded {
                    message: Box::new(message),
                    handled: Box::new(handled),
                    at_us,
                }),
                Err(error) => {
                    self.rejections.count(&error);
                    events.push(HeadEvent::Rejected { error, at_us });
                }
            }
        }
        self.decoded = decoded;
    }

    /// One message's bytes from `source` to the device: its answer (the last message the
    /// host-side head pushes) to `source`, anything sent on its own before it to the reply
    /// address, which then moves to `source` if the core allows.
    fn receive_bytes<R: Replies>(
        &mut self,
        bytes: &[u8],
        source: Source,
        at_us: u64,
        replies: &mut R,
    ) -> Result<Handled, Error> {
        let mut sent = std::mem::take(&mut self.sent);
        sent.clear();
        let r = self.head.receive(bytes, source, at_us, &mut sent);
        let answer = match &r {
            Ok(handled) if handled.reply().is_some() => sent.pop(),
            _ => None,
        };
        for m in sent.drain(..) {
            replies.push_to(m, self.reply_to);
        }
        if let Some(m) = answer {
            replies.push_to(m, Some(source));
        }
        if r.as_ref().is_ok_and(Handled::moves_reply) {
            self.reply_to = Some(source);
        }
        self.sent = sent;
        r
    }

    /// Advances the device and the servos to `now_us` in steps of at most
    /// [`SERVO_STEP_US`]; what the device sends on its own (its Hello at start-up,
    /// Heartbeat and Telemetry at their intervals) goes to `replies`.
    pub fn advance(&mut self, now_us: u64, replies: &mut Vec<Message>) {
        self.advance_into(now_us, replies);
    }

    /// [`SimHead::advance`], each message with where it goes (the reply address).
    pub fn advance_addressed(&mut self, now_us: u64, replies: &mut Vec<Addressed>) {
        self.advance_into(now_us, replies);
    }

    fn advance_into<R: Replies>(&mut self, now_us: u64, replies: &mut R) {
        let mut sent = std::mem::take(&mut self.sent);
        sent.clear();
        self.head.advance(now_us, &mut sent);
        for m in sent.drain(..) {
            replies.push_to(m, self.reply_to);
        }
        self.sent = sent;
    }

    /// Commanded positions (the device core's output), channel order.
    pub fn commanded(&self) -> impl Iterator<Item = f32> + '_ {
        self.head.commanded()
    }

    /// Actual positions (the servos), channel order.
    pub fn actual(&self) -> impl Iterator<Item = f32> + '_ {
        self.servos().iter().map(Servo::position)
    }
}
