//! The simulated head: the device core of `fapstream_protocol::device` (exactly what
//! firmware runs) behind the link's real receiver, with servo dynamics after it and
//! Telemetry sent back at the profile's rate; the firmware's `Device` (session, Hello with
//! identity, Heartbeat, Telemetry pages) is what answers the host.
//!
//! With [`HeadOptions::key`] the device holds a signing key (`PROTOCOL.md` §10.3): it accepts
//! Hello, FapFrame, ChannelTargets, Command and TimeSyncReply only signed with it, counts
//! every rejection, and signs what it sends ([`SimHead::encode_reply`]); with
//! [`HeadOptions::floor_file`] it keeps its replay floor in that file (§10.4 P4), so a
//! restarted head rejects a replay of what it accepted before. With
//! [`HeadOptions::time_sync`] it runs the clock exchange of §11.1 (capability bit 4).
//!
//! - [`profile`]: the calibration profile (TOML) with errors that name field and line;
//! - [`servo`]: first-order lag, speed and acceleration limits and dead band of each actuator.

pub mod profile;
pub mod servo;

use fapstream_protocol::Error;
use fapstream_protocol::device::{Device, DeviceInfo, Handled, Head, Mode};
use fapstream_protocol::message::{
    AckResult, Body, Identity, MAX_CHANNELS, MAX_SIGNED_MESSAGE_LEN, Message, capabilities, links,
};
use fapstream_protocol::signing::SigningKey;
use serde::Serialize;

use super::floor_file::FileFloor;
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

/// What a simulated head does beyond its profile.
#[derive(Clone, Debug, Default)]
pub struct HeadOptions {
    /// A provisioned signing key (`PROTOCOL.md` §10.4; from a key file with
    /// `fapstream::link::keyfile::load(..).signing_key()`): the device then requires
    /// signing (§10.3) and signs its own messages.
    pub key: Option<SigningKey>,
    /// Run the time-sync exchange (`PROTOCOL.md` §11.1, capability bit 4).
    pub time_sync: bool,
    /// Where a keyed head keeps its replay floor (`PROTOCOL.md` §10.4 P4): loaded at start,
    /// rewritten by the lease rule. `None`: in RAM only (a restart forgets it).
    pub floor_file: Option<std::path::PathBuf>,
}

/// Vendor id the simulated head announces (0x5A17: "SIM").
pub const SIM_VENDOR_ID: u16 = 0x5A17;

/// A simulated head (see the module docs).
#[derive(Clone, Debug)]
pub struct SimHead {
    profile: Profile,
    device: Device<MAX_CHANNELS>,
    servos: Vec<Servo>,
    decoder: Decoder,
    clock_us: Option<u64>,
    rejections: Rejections,
    telemetry_sent: u64,
    auth_rejected: u64,
    floor: Option<FileFloor>,
    floor_errors: u64,
    decoded: Vec<Result<(Message, Vec<u8>), Error>>,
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
        let mut info = DeviceInfo::new(profile.head_id);
        info.identity = sim_identity(&profile);
        info.max_rate_hz = profile.max_rate_hz;
        info.telemetry_interval_ms =
            (1e3 / profile.telemetry_hz).round().clamp(1.0, 65_535.0) as u16;
        info.links = match transport {
            Transport::Serial { .. } => links::SERIAL,
            Transport::Datagram { .. } => links::UDP,
            Transport::Can { .. } => links::CAN,
        };
        if options.time_sync {
            info.capabilities |= capabilities::TIME_SYNC;
        }
        let mut device = Device::new(head, info);
        if let Some(key) = &options.key {
            // A fresh device has room for DEVICE_KEYS keys.
            device.add_key(key.clone(), 0).map_err(|_| ProfileError {
                path: profile.name.clone(),
                line: 0,
                message: "the device's key table is full".to_string(),
            })?;
        }
        let mut floor = options.floor_file.map(FileFloor::new);
        if let Some(store) = floor.as_mut() {
            device.load_floor(store).map_err(|e| ProfileError {
                path: profile.name.clone(),
                line: 0,
                message: e.to_string(),
            })?;
        }
        Ok(SimHead {
            profile,
            device,
            servos,
            decoder: Decoder::new(transport),
            clock_us: None,
            rejections: Rejections::default(),
            telemetry_sent: 0,
            auth_rejected: 0,
            floor,
            floor_errors: 0,
            decoded: Vec::new(),
        })
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// The device core.
    pub fn core(&self) -> &Head<MAX_CHANNELS> {
        self.device.head()
    }

    /// The firmware's protocol side around the core (session, Hello, Telemetry).
    pub fn device(&self) -> &Device<MAX_CHANNELS> {
        &self.device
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

    /// Messages the device rejected by signature checking (its Telemetry `auth_rejected`).
    pub fn auth_rejected(&self) -> u64 {
        self.auth_rejected
    }

    /// Encodes a message this head sends (from `replies`) as the device core does
    /// (`Device::encode`): signed when it holds a key, with the device's timestamp rule
    /// (`PROTOCOL.md` §10.1, S4), except a CommandAck with result Unauthenticated, so a host
    /// without the right key learns why it is refused.
    pub fn encode_reply(&mut self, m: &Message) -> Result<Vec<u8>, Error> {
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = self.device.encode(m, &mut buf)?;
        self.persist_floor();
        Ok(buf[..n].to_vec())
    }

    /// Writes the replay floor file when the lease rule asks; a failed write is counted
    /// ([`SimHead::floor_errors`]) and the floor kept in RAM.
    fn persist_floor(&mut self) {
        if let Some(store) = self.floor.as_mut()
            && self.device.persist_floor(store).is_err()
        {
            self.floor_errors += 1;
        }
    }

    /// Failed writes of the replay floor file.
    pub fn floor_errors(&self) -> u64 {
        self.floor_errors
    }

    /// The head's current mode.
    pub fn mode(&self) -> Mode {
        self.device.head().mode()
    }

    /// Takes one delivered unit at its arrival time: moves everything up to then, decodes,
    /// and hands every complete message to the device (the firmware's `Device` around the
    /// core); its answers (its Hello to a host Hello, command acknowledgements) go to
    /// `replies`.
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
        self.decoder.push_with_bytes(payload, at_us, &mut decoded);
        for r in decoded.drain(..) {
            // The firmware's receive path: the signature is checked on the bytes as they
            // arrived (PROTOCOL.md §10.2), then the message is handled. `Device::receive`
            // counts its own link errors; the decoder's are noted here.
            let r = match r {
                Ok((message, bytes)) => self
                    .device
                    .receive(&bytes, at_us)
                    .map(|handled| (message, handled)),
                Err(error) => {
                    self.device.note_link_error(&error);
                    Err(error)
                }
            };
            match r {
                Ok((message, handled)) => {
                    self.persist_floor();
                    let refused = match &handled {
                        Handled::Unauthenticated(_) | Handled::HelloRefused { .. } => true,
                        Handled::Command { ack, .. } => ack.result == AckResult::Unauthenticated,
                        _ => false,
                    };
                    if refused {
                        self.auth_rejected += 1;
                    }
                    if let Some(body) = handled.reply() {
                        self.send(body, at_us, replies);
                    }
                    events.push(HeadEvent::Decoded {
                        message: Box::new(message),
                        handled,
                        at_us,
                    });
                }
                Err(error) => {
                    self.rejections.count(&error);
                    events.push(HeadEvent::Rejected { error, at_us });
                }
            }
        }
        self.decoded = decoded;
    }

    fn send(&mut self, body: Body, at_us: u64, replies: &mut Vec<Message>) {
        let m = self.device.message(body, at_us);
        self.count(&m);
        replies.push(m);
    }

    fn count(&mut self, m: &Message) {
        if matches!(m.body, Body::Telemetry(_)) {
            self.telemetry_sent += 1;
        }
    }

    /// Advances the device and the servos to `now_us` in steps of at most
    /// [`SERVO_STEP_US`]; what the device sends on its own (its Hello at start-up,
    /// Heartbeat and Telemetry at their intervals) goes to `replies`.
    pub fn advance(&mut self, now_us: u64, replies: &mut Vec<Message>) {
        let mut t = *self.clock_us.get_or_insert(now_us);
        loop {
            while let Some(m) = self.device.poll(t) {
                self.count(&m);
                replies.push(m);
            }
            if t >= now_us {
                break;
            }
            let next = (t + SERVO_STEP_US).min(now_us);
            self.device.head_mut().tick(next);
            let dt_s = (next - t) as f32 * 1e-6;
            for (servo, channel) in self.servos.iter_mut().zip(self.device.head().channels()) {
                servo.step(channel.position(), dt_s);
            }
            t = next;
        }
        self.clock_us = Some(t);
    }

    /// Commanded positions (the device core's output), channel order.
    pub fn commanded(&self) -> impl Iterator<Item = f32> + '_ {
        self.device.head().positions()
    }

    /// Actual positions (the servos), channel order.
    pub fn actual(&self) -> impl Iterator<Item = f32> + '_ {
        self.servos.iter().map(Servo::position)
    }
}
