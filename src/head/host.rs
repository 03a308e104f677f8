//! [`HostHead`]: the firmware's device core run on the host, with a [`HeadDriver`] behind it.
//!
//! The head owns the loop. [`HostHead::advance`] moves the device core to a time in steps
//! of at most the control period; after each step it writes the core's commanded positions
//! to the driver and, where the driver can, reads actual positions and faults back. What the
//! device sends on its own (its Hello, Heartbeat, Telemetry) and its answers come out as
//! messages, and [`HostHead::encode_reply`] encodes (and signs, with a key) them for a link.
//! Messages come in either as bytes from a link ([`HostHead::receive`], checked exactly as
//! the firmware checks them) or, on the host's own stream, as frames and commands applied
//! directly ([`HostHead::apply_frame`], [`HostHead::command`]).

use fapstream_protocol::Error;
use fapstream_protocol::FapValues;
use fapstream_protocol::device::{
    ApplyOutcome, Device, DeviceCommand, DeviceInfo, Handled, Head, Mode, Source,
};
use fapstream_protocol::message::{
    AckResult, Body, Identity, MAX_CHANNELS, MAX_SIGNED_MESSAGE_LEN, Message, capabilities,
};
use fapstream_protocol::signing::{FLOOR_LEASE, SigningKey};

use super::floor_file::FileFloor;
use serde::Serialize;

use super::driver::{Capabilities, DriverError, Feedback, HeadDriver};
use super::profile::Profile;
use super::profile_error::ProfileError;

/// What a head does beyond its profile.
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
    /// The unit's `unique_id` (its identity, which signatures cover, `PROTOCOL.md` §10.1
    /// S3), in place of the one the head would announce: e.g. several simulated heads of one
    /// key group. `None`: the head's own.
    pub unique_id: Option<u64>,
}

/// The floor a host-side head provisions its key with (`PROTOCOL.md` §10.2 V6, "the
/// provisioning time"): this machine's wall clock less one lease (§10.4 P4), so a host whose
/// clock is up to 10 minutes behind is still taken, a replay recorded before that is not, and
/// the head's own signatures (from a counter: it keeps no calendar clock of its own) start
/// there instead of at the 2015 epoch, whose floor, once stored, would refuse every
/// wall-clock host as too far ahead (V6) after a restart. The clock is the one hosts sign
/// with ([`crate::link::session::signing_clock`]).
pub(super) fn provisioning_floor() -> u64 {
    crate::link::session::signing_clock().saturating_sub(FLOOR_LEASE)
}

/// How a [`HostHead`] presents itself and how often it runs its driver.
#[derive(Clone, Debug)]
pub struct HeadSettings {
    /// The identity its Hello announces.
    pub identity: Identity,
    /// The Hello's `links` bits (`PROTOCOL.md` §5.1).
    pub links: u8,
    /// The control period: the longest step of the device core between two driver writes,
    /// µs (at least 1).
    pub period_us: u64,
    /// Signing key and time sync.
    pub options: HeadOptions,
}

/// What a host-side head did so far, beside the device core's own counters.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HostHeadCounters {
    /// Control ticks run (driver writes attempted).
    pub ticks: u64,
    /// Driver calls that failed.
    pub driver_errors: u64,
    /// The last driver error, as text.
    pub last_driver_error: Option<String>,
    /// Telemetry messages the device sent.
    pub telemetry_sent: u64,
    /// Messages the device rejected by signature checking.
    pub auth_rejected: u64,
    /// Failed writes of the replay floor file (the floor is then kept in RAM only).
    pub floor_errors: u64,
    /// Whether the driver's torque is engaged (always false without torque control).
    pub torque_engaged: bool,
}

/// The device core, its profile and a driver, on one clock (see the module docs).
#[derive(Debug)]
pub struct HostHead<D> {
    profile: Profile,
    device: Device<MAX_CHANNELS>,
    driver: D,
    capabilities: Capabilities,
    feedback: Feedback,
    targets: Vec<f32>,
    period_us: u64,
    clock_us: Option<u64>,
    floor: Option<FileFloor>,
    counters: HostHeadCounters,
}

impl<D: HeadDriver> HostHead<D> {
    /// A head for `profile` over `driver`, every channel at neutral. The calibration is built
    /// here, once.
    pub fn new(profile: Profile, driver: D, settings: HeadSettings) -> Result<Self, ProfileError> {
        let head = profile.build_head()?;
        let mut info = DeviceInfo::new(profile.head_id);
        info.identity = settings.identity;
        info.max_rate_hz = profile.max_rate_hz;
        info.telemetry_interval_ms =
            (1e3 / profile.telemetry_hz).round().clamp(1.0, 65_535.0) as u16;
        info.links = settings.links;
        if settings.options.time_sync {
            info.capabilities |= capabilities::TIME_SYNC;
        }
        let mut device = Device::new(head, info);
        // A random first stop id, as firmware would (PROTOCOL.md §13.2): a Resume recorded
        // before a restart names no stop of this run.
        device.set_stop_id(rand::random());
        if let Some(key) = &settings.options.key {
            // A fresh device has room for DEVICE_KEYS keys. Provisioned with a floor
            // (PROTOCOL.md §10.2 V6), so neither its own counter-signed messages nor a floor
            // file they wrote anchor the key at the 2015 epoch.
            device
                .add_key(key.clone(), provisioning_floor())
                .map_err(|_| ProfileError {
                    path: profile.name.clone(),
                    line: 0,
                    message: "the device's key table is full".to_string(),
                })?;
        }
        let mut floor = settings.options.floor_file.map(FileFloor::new);
        if let Some(store) = floor.as_mut() {
            device.load_floor(store).map_err(|e| ProfileError {
                path: profile.name.clone(),
                line: 0,
                message: e.to_string(),
            })?;
        }
        let n = profile.channels.len();
        let capabilities = driver.capabilities();
        Ok(HostHead {
            targets: profile.neutrals(),
            profile,
            device,
            driver,
            capabilities,
            feedback: Feedback::new(n),
            period_us: settings.period_us.max(1),
            clock_us: None,
            floor,
            counters: HostHeadCounters::default(),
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

    /// The driver.
    pub fn driver(&self) -> &D {
        &self.driver
    }

    /// The driver, mutably (e.g. for a test double's controls).
    pub fn driver_mut(&mut self) -> &mut D {
        &mut self.driver
    }

    /// What the driver said it can do (asked once, at construction).
    pub fn capabilities(&self) -> Capabilities {
        self.capabilities
    }

    /// What the driver read back last (positions NaN until it reads).
    pub fn feedback(&self) -> &Feedback {
        &self.feedback
    }

    /// The head's own counters.
    pub fn counters(&self) -> &HostHeadCounters {
        &self.counters
    }

    /// The head's current mode.
    pub fn mode(&self) -> Mode {
        self.device.head().mode()
    }

    /// Commanded positions (the device core's output, what the driver was last told),
    /// channel order.
    pub fn commanded(&self) -> impl Iterator<Item = f32> + '_ {
        self.device.head().positions()
    }

    /// The head's clock: the time it was last advanced to, µs (`None` before the first).
    pub fn now_us(&self) -> Option<u64> {
        self.clock_us
    }

    /// Tells the core the stream's frame rate, as a host's Hello would, so the watchdog's
    /// default timeout (three frame periods, at least 100 ms) follows the stream.
    pub fn set_stream_rate_hz(&mut self, rate_hz: f64) {
        let rate = rate_hz.round().clamp(1.0, f64::from(u16::MAX)) as u32;
        self.device.head_mut().set_frame_rate_hz(rate);
    }

    /// Engages torque where the driver has torque control (call before the first frame).
    pub fn engage(&mut self) -> Result<(), DriverError> {
        self.torque(true)
    }

    /// Releases torque where the driver has torque control. Call only once every channel is
    /// at neutral ([`HostHead::at_neutral`]); [`super::HeadSink`] does so at shutdown.
    pub fn release(&mut self) -> Result<(), DriverError> {
        self.torque(false)
    }

    fn torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        if !self.capabilities.torque_control {
            return Ok(());
        }
        let r = self.driver.set_torque(engaged);
        match &r {
            Ok(()) => self.counters.torque_engaged = engaged,
            Err(e) => self.note_driver_error(e),
        }
        r
    }

    /// Whether every commanded position is within `tolerance` device units of its neutral
    /// and, where the driver reads positions, every known actual position too.
    pub fn at_neutral(&self, tolerance: f32) -> bool {
        let near = |x: f32, n: f32| x.is_nan() || (x - n).abs() <= tolerance;
        let neutrals = self.profile.channels.iter().map(|c| c.config.range.neutral);
        let commanded_ok = self
            .commanded()
            .zip(neutrals.clone())
            .all(|(x, n)| near(x, n));
        let actual_ok = !self.capabilities.reads_positions
            || self
                .feedback
                .actual
                .iter()
                .zip(neutrals)
                .all(|(&x, n)| near(x, n));
        commanded_ok && actual_ok
    }

    /// Hands the bytes of one message, as a link delivered them from `source`, to the device
    /// at `at_us` (after advancing to then): the signature is checked on the bytes as they
    /// arrived (`PROTOCOL.md` §10.2), then the message is handled; the device's answer, if
    /// any, is the last message pushed to `replies` (what the device sent on its own while
    /// advancing comes before it). Errors are the receiver's (counted by the device as link
    /// errors: a bad CRC reaches `crc_errors`).
    ///
    /// `source` is the link-level sender, for the device core's sender binding
    /// (`Device::receive_from`, `PROTOCOL.md` §13.4): the answer goes to it, and
    /// [`Handled::moves_reply`] says whether what the device sends on its own may follow.
    pub fn receive(
        &mut self,
        bytes: &[u8],
        source: Source,
        at_us: u64,
        replies: &mut Vec<Message>,
    ) -> Result<Handled, Error> {
        self.advance(at_us, replies);
        let handled = self.device.receive_from(bytes, source, at_us)?;
        self.persist_floor();
        let refused = match &handled {
            Handled::Unauthenticated(_) | Handled::HelloUnauthenticated { .. } => true,
            Handled::Command { ack, .. } => ack.result == AckResult::Unauthenticated,
            _ => false,
        };
        if refused {
            self.counters.auth_rejected += 1;
        }
        if let Some(body) = handled.reply() {
            let m = self.device.message(body, at_us);
            self.count(&m);
            replies.push(m);
        }
        Ok(handled)
    }

    /// Counts a transmission error the link adapter's receiver found before the device saw
    /// the message.
    pub fn note_link_error(&mut self, error: &Error) {
        self.device.note_link_error(error);
    }

    /// Applies one frame of the host's own stream (no link between: nothing to verify) at
    /// `now_us`, after advancing to then. `seq` orders frames as on the wire.
    pub fn apply_frame(
        &mut self,
        seq: u16,
        values: &FapValues,
        now_us: u64,
        replies: &mut Vec<Message>,
    ) -> ApplyOutcome {
        self.advance(now_us, replies);
        let timestamp = (now_us & u64::from(u32::MAX)) as u32;
        self.device.head_mut().apply(seq, timestamp, values, now_us)
    }

    /// Carries out an operator's command at `now_us`, after advancing to then; returns the
    /// mode afterwards. The host's own operator is entitled to every command.
    pub fn command(
        &mut self,
        command: DeviceCommand,
        now_us: u64,
        replies: &mut Vec<Message>,
    ) -> Mode {
        self.advance(now_us, replies);
        let mode = self.device.head_mut().command(command, now_us);
        self.write_driver(now_us);
        mode
    }

    /// Advances the device core to `now_us` in steps of at most the control period, writing
    /// its commanded positions to the driver after each step (and reading back where the
    /// driver can); what the device sends on its own goes to `replies`. The first call
    /// starts the clock (and writes the neutral positions).
    pub fn advance(&mut self, now_us: u64, replies: &mut Vec<Message>) {
        let mut t = match self.clock_us {
            Some(t) => t,
            None => {
                self.clock_us = Some(now_us);
                self.write_driver(now_us);
                now_us
            }
        };
        loop {
            while let Some(m) = self.device.poll(t) {
                self.count(&m);
                replies.push(m);
            }
            if t >= now_us {
                break;
            }
            let next = (t + self.period_us).min(now_us);
            self.device.head_mut().tick(next);
            self.write_driver(next);
            t = next;
        }
        self.clock_us = Some(t);
    }

    /// One control tick's I/O: the commanded positions to the driver, then the read-back.
    fn write_driver(&mut self, now_us: u64) {
        self.counters.ticks += 1;
        self.device.head().write_positions(&mut self.targets);
        if let Err(e) = self.driver.write(&self.targets, now_us) {
            self.note_driver_error(&e);
        }
        if self.capabilities.reads_positions
            && let Err(e) = self.driver.read(now_us, &mut self.feedback)
        {
            self.note_driver_error(&e);
        }
    }

    fn note_driver_error(&mut self, e: &DriverError) {
        self.counters.driver_errors += 1;
        self.counters.last_driver_error = Some(e.to_string());
    }

    fn count(&mut self, m: &Message) {
        if matches!(m.body, Body::Telemetry(_)) {
            self.counters.telemetry_sent += 1;
        }
    }

    /// Encodes a message this head sends, signed when it holds a key, with the device's
    /// timestamp rule (`PROTOCOL.md` §10.1, S4: above both its last timestamp and the
    /// highest one it accepted from the host). A CommandAck with result Unauthenticated goes
    /// unsigned, so a host without the right key learns why it is refused (it acts on
    /// nothing unsigned when it holds a key).
    pub fn encode_reply(&mut self, m: &Message) -> Result<Vec<u8>, Error> {
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = self.device.encode(m, &mut buf)?;
        self.persist_floor();
        Ok(buf[..n].to_vec())
    }

    /// Writes the replay floor file when the lease rule asks; a failed write is counted
    /// (`floor_errors`) and the floor kept in RAM.
    fn persist_floor(&mut self) {
        if let Some(store) = self.floor.as_mut()
            && self.device.persist_floor(store).is_err()
        {
            self.counters.floor_errors += 1;
        }
    }
}
