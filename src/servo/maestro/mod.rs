//! `maestro:///dev/ttyACM0?profile=FILE`: a Pololu Maestro servo controller driven from the
//! host, a [`HeadDriver`] under the device core ([`crate::head::HostHead`]).
//!
//! - **Targets.** Each control tick the channels' commanded positions (µs of pulse width, the
//!   profile's units) go to the board as quarter-µs targets: one Set Multiple Targets per
//!   run of consecutive board channels on a Mini Maestro, one Set Target per channel on the
//!   Micro. A tick whose targets did not change sends nothing unless the keep-alive is due
//!   (a quarter of the board's serial timeout, at most 100 ms), so an idle face does not
//!   load the line and the board's serial timeout never fires while the host lives.
//! - **Start.** The port is opened when the head engages (the sink's open, once the model is
//!   ready, right before the head's control loop starts writing, so the board is never left
//!   silent by an open port): a Get Errors must be answered within [`ANSWER_TIMEOUT`] (else a
//!   clear error: wrong port, baud, device number or CRC setting), then each channel's Set
//!   Speed and Set Acceleration where the profile sets them. What that first Get Errors
//!   returns was raised before this host spoke (a board with a serial timeout raises it after
//!   power-up, or after the previous session, while nobody talks to it): it is reported in
//!   [`HeadDriver::faults`] as such, not counted as this run's faults.
//! - **Read-back.** One Get Position per tick, channel by channel, gives the actual
//!   positions (which follow the board's own speed and acceleration limits); Get Errors every
//!   `error_poll_ms`. Answers are matched to queries in order. Each error word the board
//!   reports is kept (sticky, in [`crate::head::Feedback::controller_faults`]), counted by
//!   bit and returned as a driver error so it reaches the head's counters and the summary.
//!   A board that stops answering for [`ANSWER_TIMEOUT`] is an error too.
//! - **Torque.** Released by target 0 on every channel (no more pulses: the servos go limp),
//!   which the head does only after every channel reached neutral.
//! - **Failsafe.** The board's serial timeout ([`MaestroSettings`]) is the last line of defence: the
//!   host's watchdog returns the face to neutral when the performer stops; if the host itself
//!   dies, the board stops hearing commands, raises its serial-timeout error and sends every
//!   channel to its "on startup or error" position.

mod settings;
pub mod wire;

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use serialport::SerialPort;

use crate::head::{Capabilities, DriverError, Feedback, HeadDriver};
use crate::sink::{Address, Sink, SinkError, SinkFactory};

pub use settings::{DEFAULT_BAUD, DEFAULT_ERROR_POLL_MS, MaestroChannel, MaestroSettings, Model};
use wire::{ERROR_BITS, error_names};

/// How long the board may take to answer a query before it counts as silent.
pub const ANSWER_TIMEOUT: Duration = Duration::from_millis(500);
/// The longest gap between two writes of the targets, whatever the serial timeout.
const MAX_KEEPALIVE_US: u64 = 100_000;
/// Queries in flight beyond which no new Get Position is asked.
const MAX_PENDING: usize = 4;

/// A query sent and not yet answered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Query {
    Errors,
    /// The Get Errors sent on opening: what the board raised before this host spoke to it.
    ErrorsAtOpen,
    /// Get Position of the profile's channel `index`.
    Position(usize),
}

/// A Maestro on one serial port (see the module docs).
pub struct MaestroDriver {
    path: PathBuf,
    describe: String,
    settings: MaestroSettings,
    port: Option<Box<dyn SerialPort>>,
    out: Vec<u8>,
    rx: Vec<u8>,
    pending: VecDeque<(Query, Instant)>,
    sent: Vec<u16>,
    released: bool,
    last_write_us: Option<u64>,
    last_error_poll_us: Option<u64>,
    next_position: usize,
    positions: Vec<f32>,
    errors_seen: u16,
    errors_at_open: u16,
    error_counts: [u32; ERROR_BITS.len()],
    bytes_written: u64,
}

impl std::fmt::Debug for MaestroDriver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MaestroDriver")
            .field("describe", &self.describe)
            .field("settings", &self.settings)
            .field("open", &self.port.is_some())
            .finish()
    }
}

impl MaestroDriver {
    /// A driver for the board at `path` with `settings`; the port opens when torque is
    /// engaged (the head's start).
    pub fn new(path: PathBuf, settings: MaestroSettings) -> MaestroDriver {
        let n = settings.channels.len();
        MaestroDriver {
            describe: format!("maestro://{}", path.display()),
            path,
            settings,
            port: None,
            out: Vec::with_capacity(256),
            rx: Vec::with_capacity(64),
            pending: VecDeque::new(),
            sent: vec![u16::MAX; n],
            released: true,
            last_write_us: None,
            last_error_poll_us: None,
            next_position: 0,
            positions: vec![f32::NAN; n],
            errors_seen: 0,
            errors_at_open: 0,
            error_counts: [0; ERROR_BITS.len()],
            bytes_written: 0,
        }
    }

    /// The settings read from the profile.
    pub fn settings(&self) -> &MaestroSettings {
        &self.settings
    }

    /// Bytes written to the board so far.
    pub fn bytes_written(&self) -> u64 {
        self.bytes_written
    }

    /// Every error bit the board reported while this host drove it (its Get Errors words,
    /// or-ed), not counting [`MaestroDriver::errors_at_open`].
    pub fn errors_seen(&self) -> u16 {
        self.errors_seen
    }

    /// The error word the board answered when the port was opened: what it raised before
    /// this host spoke to it (a serial timeout after power-up or after the last session,
    /// most often). Reported in [`HeadDriver::faults`], not counted as this run's faults.
    pub fn errors_at_open(&self) -> u16 {
        self.errors_at_open
    }

    fn io_error(&self, source: std::io::Error) -> DriverError {
        DriverError::Io {
            driver: self.describe.clone(),
            source,
        }
    }

    fn controller_error(&self, message: impl Into<String>) -> DriverError {
        DriverError::Controller {
            driver: self.describe.clone(),
            message: message.into(),
        }
    }

    fn open(&mut self) -> Result<(), DriverError> {
        let port = serialport::new(self.path.to_string_lossy(), self.settings.baud)
            .timeout(Duration::from_millis(50))
            .open()
            .map_err(|e| self.io_error(std::io::Error::other(e)))?;
        let _ = port.clear(serialport::ClearBuffer::All);
        self.port = Some(port);
        self.pending.clear();
        self.rx.clear();
        self.out.clear();
        self.settings.framing.get_errors(&mut self.out);
        self.flush_out()?;
        self.pending
            .push_back((Query::ErrorsAtOpen, Instant::now()));
        let deadline = Instant::now() + ANSWER_TIMEOUT;
        while !self.pending.is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
            self.receive()?;
            self.resolve(&mut None);
        }
        if !self.pending.is_empty() {
            self.port = None;
            return Err(self.controller_error(format!(
                "no answer to Get Errors within {} ms (is it a Maestro, at this baud, with \
                 this protocol, device number and CRC setting?)",
                ANSWER_TIMEOUT.as_millis()
            )));
        }
        for (i, c) in self.settings.channels.iter().enumerate() {
            let ch = c.channel;
            if let Some(s) = c.speed {
                self.settings.framing.set_speed(&mut self.out, ch, s);
            }
            if let Some(a) = c.acceleration {
                self.settings.framing.set_acceleration(&mut self.out, ch, a);
            }
            self.sent[i] = u16::MAX;
        }
        self.flush_out()
    }

    fn flush_out(&mut self) -> Result<(), DriverError> {
        if self.out.is_empty() {
            return Ok(());
        }
        let Some(port) = self.port.as_mut() else {
            self.out.clear();
            return Err(self.controller_error("the port is not open"));
        };
        let r = port.write_all(&self.out).and_then(|()| port.flush());
        self.bytes_written += self.out.len() as u64;
        self.out.clear();
        r.map_err(|e| self.io_error(e))
    }

    /// Appends the targets' commands to `out` (one Set Multiple Targets per run of
    /// consecutive board channels, or Set Target each on the Micro).
    fn push_targets(&mut self, quarters: &[u16]) {
        let framing = self.settings.framing;
        let chans = &self.settings.channels;
        if !self.settings.model.multiple_targets() {
            for (c, &q) in chans.iter().zip(quarters) {
                framing.set_target(&mut self.out, c.channel, q);
            }
            return;
        }
        let mut order: Vec<usize> = (0..chans.len()).collect();
        order.sort_by_key(|&i| chans[i].channel);
        let mut run: Vec<u16> = Vec::with_capacity(chans.len());
        let mut first = 0u8;
        for (k, &i) in order.iter().enumerate() {
            if k > 0 && chans[i].channel != chans[order[k - 1]].channel + 1 {
                framing.set_multiple_targets(&mut self.out, first, &run);
                run.clear();
            }
            if run.is_empty() {
                first = chans[i].channel;
            }
            run.push(quarters[i]);
        }
        if !run.is_empty() {
            framing.set_multiple_targets(&mut self.out, first, &run);
        }
    }

    fn keepalive_us(&self) -> u64 {
        (u64::from(self.settings.serial_timeout_ms) * 1000 / 4).min(MAX_KEEPALIVE_US)
    }

    fn push_queries(&mut self, now_us: u64) {
        let framing = self.settings.framing;
        let poll_us = u64::from(self.settings.error_poll_ms) * 1000;
        if self
            .last_error_poll_us
            .is_none_or(|t| now_us.saturating_sub(t) >= poll_us)
        {
            self.last_error_poll_us = Some(now_us);
            framing.get_errors(&mut self.out);
            self.pending.push_back((Query::Errors, Instant::now()));
        }
        let n = self.settings.channels.len();
        if n > 0 && self.pending.len() < MAX_PENDING {
            let i = self.next_position % n;
            self.next_position = (i + 1) % n;
            framing.get_position(&mut self.out, self.settings.channels[i].channel);
            self.pending.push_back((Query::Position(i), Instant::now()));
        }
    }

    /// Reads whatever the board has sent, without waiting.
    fn receive(&mut self) -> Result<(), DriverError> {
        let Some(port) = self.port.as_mut() else {
            return Ok(());
        };
        let available = port.bytes_to_read().map_err(std::io::Error::other);
        let n = match available {
            Ok(n) => n as usize,
            Err(e) => return Err(self.io_error(e)),
        };
        if n == 0 {
            return Ok(());
        }
        let start = self.rx.len();
        self.rx.resize(start + n, 0);
        match port.read(&mut self.rx[start..]) {
            Ok(got) => {
                self.rx.truncate(start + got);
                Ok(())
            }
            Err(e) => {
                self.rx.truncate(start);
                Err(self.io_error(e))
            }
        }
    }

    /// Matches complete two-byte answers to the queries in flight; returns a new error word
    /// when one arrived. With `feedback`, positions go there too.
    fn resolve(&mut self, feedback: &mut Option<&mut Feedback>) -> u16 {
        let mut new_errors = 0u16;
        let mut used = 0;
        while self.rx.len() - used >= 2 {
            let Some((query, _)) = self.pending.pop_front() else {
                // Bytes nobody asked for: drop them.
                used = self.rx.len();
                break;
            };
            let value = u16::from_le_bytes([self.rx[used], self.rx[used + 1]]);
            used += 2;
            match query {
                Query::Errors => {
                    new_errors |= value;
                    self.note_errors(value);
                }
                Query::ErrorsAtOpen => self.errors_at_open |= value,
                Query::Position(i) => self.positions[i] = f32::from(value) / 4.0,
            }
        }
        self.rx.drain(..used);
        if let Some(f) = feedback {
            for (dst, &p) in f.actual.iter_mut().zip(&self.positions) {
                *dst = p;
            }
            f.controller_faults = u32::from(self.errors_seen);
        }
        new_errors
    }

    fn note_errors(&mut self, word: u16) {
        self.errors_seen |= word;
        for (count, (bit, _)) in self.error_counts.iter_mut().zip(ERROR_BITS) {
            if word & bit != 0 {
                *count += 1;
            }
        }
    }
}

/// Quarter-µs target of a position in µs, within the 14-bit range (0 stays for "off").
fn quarters(us: f32) -> u16 {
    if us.is_nan() {
        return 0;
    }
    (us * 4.0).round().clamp(1.0, f32::from(wire::MAX_14BIT)) as u16
}

impl HeadDriver for MaestroDriver {
    fn describe(&self) -> &str {
        &self.describe
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            reads_positions: true,
            torque_control: true,
            own_failsafe: true,
        }
    }

    fn write(&mut self, targets: &[f32], now_us: u64) -> Result<(), DriverError> {
        if self.port.is_none() || self.released {
            return Ok(());
        }
        let q: Vec<u16> = targets.iter().map(|&t| quarters(t)).collect();
        let due = self
            .last_write_us
            .is_none_or(|t| now_us.saturating_sub(t) >= self.keepalive_us());
        if due || q != self.sent {
            self.push_targets(&q);
            self.sent = q;
            self.last_write_us = Some(now_us);
        }
        self.push_queries(now_us);
        self.flush_out()
    }

    fn read(&mut self, _now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        self.receive()?;
        let word = self.resolve(&mut Some(feedback));
        if word != 0 {
            return Err(self.controller_error(format!("Get Errors: {}", error_names(word))));
        }
        if let Some((q, at)) = self.pending.front()
            && at.elapsed() > ANSWER_TIMEOUT
        {
            let q = *q;
            self.pending.clear();
            return Err(self.controller_error(format!(
                "no answer to {} for {} ms",
                match q {
                    Query::Errors | Query::ErrorsAtOpen => "Get Errors",
                    Query::Position(_) => "Get Position",
                },
                ANSWER_TIMEOUT.as_millis()
            )));
        }
        Ok(())
    }

    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        if engaged {
            if self.port.is_none() {
                self.open()?;
            }
            self.released = false;
            self.last_write_us = None;
            return Ok(());
        }
        // Target 0 on every channel: no more pulses.
        let off = vec![0u16; self.settings.channels.len()];
        self.push_targets(&off);
        self.sent = off;
        self.released = true;
        self.flush_out()
    }

    fn faults(&self) -> Option<String> {
        let parts: Vec<String> = self
            .error_counts
            .iter()
            .zip(ERROR_BITS)
            .filter(|(n, _)| **n > 0)
            .map(|(n, (_, name))| format!("{name} x{n}"))
            .collect();
        let during = (!parts.is_empty()).then(|| format!("board errors: {}", parts.join(", ")));
        let before = (self.errors_at_open != 0).then(|| {
            format!(
                "board errors raised before the port was opened: {}",
                error_names(self.errors_at_open)
            )
        });
        match (during, before) {
            (Some(d), Some(b)) => Some(format!("{d}; {b}")),
            (d, b) => d.or(b),
        }
    }
}

/// `maestro:///dev/ttyACM0?profile=FILE`.
pub struct MaestroFactory;

impl SinkFactory for MaestroFactory {
    fn scheme(&self) -> &'static str {
        "maestro"
    }

    fn usage(&self) -> &'static str {
        "maestro:///dev/ttyACM0?profile=FILE  Pololu Maestro servo controller (profile's [controller]: model, protocol, device, crc, baud, serial_timeout_ms)"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        address
            .expect_keys(&["profile"])
            .map_err(SinkError::Address)?;
        let path = PathBuf::from(address.target());
        if address.target().is_empty() {
            return Err(SinkError::Address(address.bad_value(
                "path",
                "",
                "a Maestro address names its serial port: maestro:///dev/ttyACM0?profile=FILE",
            )));
        }
        let profile = super::load_profile(address)?;
        let settings = MaestroSettings::from_profile(&profile)
            .map_err(|e| SinkError::NotFound(e.to_string()))?;
        let unique_id = super::path_id(address.target());
        super::servo_head_sink(
            address,
            profile,
            MaestroDriver::new(path, settings),
            unique_id,
        )
    }
}
