//! An emulated Pololu Maestro on the master side of a real pseudo-terminal, written from the
//! Maestro User's Guide (§4.b channel settings, §4.e errors, §5.c–5.e serial commands), not
//! from the driver:
//!
//! - compact (`cmd data...`) and Pololu (`AA device cmd&7F data...`) protocols; a Pololu
//!   command for another device number is skipped whole;
//! - Set Target `84`, Set Speed `87`, Set Acceleration `89`, Get Position `90`, Set Multiple
//!   Targets `9F` (Mini only: the Micro takes it as a protocol error), Get Errors `A1` (which
//!   clears the word), Go Home `A2`;
//! - optional CRC-7 (a wrong one sets the CRC error bit and the command is dropped);
//! - a data byte where a command byte was due, or a command byte inside a command, sets the
//!   protocol error bit;
//! - the serial timeout: the timeout period elapsing without a valid command (counted from
//!   power-up, i.e. the emulator's start, and from each valid command) sets the serial
//!   timeout bit, once per silence (the bit stays set until Get Errors); an error sends every
//!   channel to its "on startup or error" home;
//! - positions move toward targets at the channel's speed (quarter-µs per 10 ms; 0 =
//!   instantly), updated every 10 ms.
//!
//! Every target the board took is recorded with its time, for the caller to check.

use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serialport::{SerialPort, TTYPort};

use super::{Served, lock, open_pty};

/// Error bits (User's Guide §4.e): serial protocol error.
pub const ERR_PROTOCOL: u16 = 1 << 4;
/// Serial CRC error.
pub const ERR_CRC: u16 = 1 << 3;
/// Serial timeout.
pub const ERR_TIMEOUT: u16 = 1 << 5;
/// Serial signal error (a framing error on the line).
pub const ERR_SIGNAL: u16 = 1 << 0;

/// The board's stored settings (what the Control Center would have written).
#[derive(Clone, Debug)]
pub struct BoardConfig {
    /// Channel count (6 = Micro: no Set Multiple Targets).
    pub channels: usize,
    /// Device number for the Pololu protocol.
    pub device: u8,
    /// Whether CRC-7 is required.
    pub crc: bool,
    /// Serial timeout, ms (0 = off).
    pub serial_timeout_ms: u64,
    /// Each channel's "on startup or error" target, quarter-µs (0 = off).
    pub home: Vec<u16>,
}

impl BoardConfig {
    /// A board of `channels` answering as `device`, with or without CRC-7, a 500 ms serial
    /// timeout, and each channel's "on startup or error" target at `neutral_us` (µs, as a
    /// head profile gives neutrals).
    pub fn homed(
        channels: usize,
        device: u8,
        crc: bool,
        neutral_us: impl IntoIterator<Item = f32>,
    ) -> BoardConfig {
        BoardConfig {
            channels,
            device,
            crc,
            serial_timeout_ms: 500,
            home: neutral_us.into_iter().map(|n| (n * 4.0) as u16).collect(),
        }
    }
}

/// One target the board took.
#[derive(Clone, Copy, Debug)]
pub struct TargetEvent {
    /// When (since the emulator started).
    pub at: Duration,
    /// Channel.
    pub channel: usize,
    /// Target, quarter-µs (0 = off).
    pub target: u16,
    /// Whether the board set it itself (home after an error).
    pub by_board: bool,
}

/// The board's state.
#[derive(Debug, Default)]
pub struct Board {
    /// Current targets.
    pub targets: Vec<u16>,
    /// Current positions.
    pub positions: Vec<f64>,
    /// Speeds, quarter-µs per 10 ms.
    pub speeds: Vec<u16>,
    /// Accelerations (taken, kept; positions follow speed only).
    pub accelerations: Vec<u16>,
    /// The error word (cleared by Get Errors).
    pub errors: u16,
    /// Every error bit ever raised.
    pub errors_ever: u16,
    /// When the serial timeout fired (once per silence), since the emulator started.
    pub timeouts: Vec<Duration>,
    /// Every target taken, in order.
    pub history: Vec<TargetEvent>,
    /// Commands taken, by command byte.
    pub commands: std::collections::BTreeMap<u8, u64>,
    /// Bytes received.
    pub bytes_in: u64,
    /// Error bits for the board to raise at its next 10 ms update, as a fault on the line
    /// would (e.g. a serial signal error from noise): set by a test.
    pub inject: u16,
}

impl Board {
    /// The targets the host sent to `channel` (not the board's own homing), in order.
    pub fn host_targets(&self, channel: usize) -> impl Iterator<Item = &TargetEvent> {
        (self.history.iter()).filter(move |e| e.channel == channel && !e.by_board)
    }

    /// When the host's first target arrived (`None`: it sent none).
    pub fn first_host_target(&self) -> Option<Duration> {
        self.history.iter().find(|e| !e.by_board).map(|e| e.at)
    }
}

/// A running emulated Maestro: its thread serves the pty until the value is dropped.
pub struct Maestro {
    /// The slave's path, for `maestro://PATH`.
    pub path: String,
    /// The instant [`TargetEvent::at`] counts from.
    pub origin: Instant,
    served: Served<Board>,
}

impl Maestro {
    /// Starts a board with `config` on a new pty pair. Fails when no pty pair can be opened,
    /// or when `config` has no channel or a home for other than each channel.
    pub fn start(config: BoardConfig) -> io::Result<Maestro> {
        let n = config.channels;
        if n == 0 || config.home.len() != n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "an emulated Maestro needs one home per channel: {} homes for {n} channels",
                    config.home.len()
                ),
            ));
        }
        let (master, slave, path) = open_pty(Duration::from_millis(100))?;
        let board = Board {
            targets: config.home.clone(),
            positions: config.home.iter().map(|&h| f64::from(h)).collect(),
            speeds: vec![0; n],
            accelerations: vec![0; n],
            ..Board::default()
        };
        let origin = Instant::now();
        let served = Served::spawn("maestro emulator", board, slave, move |board, stop| {
            run(master, config, board, stop, origin)
        })?;
        Ok(Maestro {
            path,
            origin,
            served,
        })
    }

    /// The board's state, locked.
    pub fn board(&self) -> MutexGuard<'_, Board> {
        self.served.state()
    }

    /// Stops the board (its thread joined) and returns what it recorded.
    pub fn stop(self) -> Board {
        self.served.finish()
    }
}

/// Data bytes a command takes after its command byte, given the data so far (`None`: not
/// known yet, or not a command this board has).
fn data_len(cmd: u8, data: &[u8], multiple: bool) -> Option<Result<usize, ()>> {
    Some(Ok(match cmd {
        0x84 | 0x87 | 0x89 => 3,
        0x90 => 1,
        0xA1 | 0xA2 => 0,
        0x9F if multiple => match data.first() {
            None => return None,
            Some(&count) => 2 + 2 * usize::from(count),
        },
        _ => return Some(Err(())),
    }))
}

/// The board's CRC-7 (User's Guide §5.d), written again here from the manual on purpose:
/// the emulator shares no code with the driver (`servo::maestro::wire::crc7`), so a misreading
/// of the manual in one is caught by the other.
fn crc7(bytes: &[u8]) -> u8 {
    let mut crc = 0u8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            if crc & 1 != 0 {
                crc ^= 0x91;
            }
            crc >>= 1;
        }
    }
    crc
}

struct Emulator {
    config: BoardConfig,
    board: Arc<Mutex<Board>>,
    origin: Instant,
    last_valid: Instant,
    /// Whether the serial timeout fired since the last valid command.
    timed_out: bool,
    /// Bytes of the command so far (from its first byte: `AA` or the command byte).
    packet: Vec<u8>,
}

impl Emulator {
    fn raise(&self, b: &mut Board, bits: u16) {
        b.errors |= bits;
        b.errors_ever |= bits;
        // An error sends every channel to its "on startup or error" setting.
        for ch in 0..self.config.channels {
            let home = self.config.home[ch];
            if b.targets[ch] != home {
                b.targets[ch] = home;
                b.history.push(TargetEvent {
                    at: self.origin.elapsed(),
                    channel: ch,
                    target: home,
                    by_board: true,
                });
            }
        }
    }

    /// Feeds one byte; the answer of a completed query goes to `reply`.
    fn feed(&mut self, byte: u8, reply: &mut Vec<u8>) {
        let board = self.board.clone();
        let mut b = lock(&board);
        b.bytes_in += 1;
        if byte & 0x80 != 0 {
            if !self.packet.is_empty() {
                // A command byte inside a command: the partial one is dropped.
                self.packet.clear();
                self.raise(&mut b, ERR_PROTOCOL);
            }
        } else if self.packet.is_empty() {
            // A data byte where a command byte was due.
            self.raise(&mut b, ERR_PROTOCOL);
            return;
        }
        self.packet.push(byte);
        self.try_complete(&mut b, reply);
    }

    /// The command byte, the device it is for and where its data start, once known.
    fn header(packet: &[u8]) -> Option<(u8, Option<u8>, usize)> {
        if packet[0] == 0xAA {
            (packet.len() >= 3).then(|| (packet[2] | 0x80, Some(packet[1]), 3))
        } else {
            Some((packet[0], None, 1))
        }
    }

    fn try_complete(&mut self, b: &mut Board, reply: &mut Vec<u8>) {
        let Some((cmd, device, start)) = Self::header(&self.packet) else {
            return;
        };
        let multiple = self.config.channels > 6;
        let need = match data_len(cmd, &self.packet[start..], multiple) {
            None => return,
            Some(Ok(n)) => n,
            Some(Err(())) => {
                self.packet.clear();
                self.raise(b, ERR_PROTOCOL);
                return;
            }
        };
        let total = start + need + usize::from(self.config.crc);
        if self.packet.len() < total {
            return;
        }
        let packet = std::mem::take(&mut self.packet);
        if device.is_some_and(|d| d != self.config.device) {
            return; // for another board on the chain
        }
        if self.config.crc && crc7(&packet[..total - 1]) != packet[total - 1] {
            self.raise(b, ERR_CRC);
            return;
        }
        self.last_valid = Instant::now();
        self.timed_out = false;
        *b.commands.entry(cmd).or_default() += 1;
        self.execute(b, cmd, &packet[start..start + need], reply);
    }

    fn execute(&self, b: &mut Board, cmd: u8, data: &[u8], reply: &mut Vec<u8>) {
        let v14 = |lo: u8, hi: u8| u16::from(lo) | (u16::from(hi) << 7);
        let n = self.config.channels;
        let at = self.origin.elapsed();
        let set = |b: &mut Board, ch: usize, target: u16| {
            if ch < n {
                b.targets[ch] = target;
                b.history.push(TargetEvent {
                    at,
                    channel: ch,
                    target,
                    by_board: false,
                });
            }
        };
        match cmd {
            0x84 => set(b, usize::from(data[0]), v14(data[1], data[2])),
            0x9F => {
                let first = usize::from(data[1]);
                for (k, pair) in data[2..].chunks(2).enumerate() {
                    set(b, first + k, v14(pair[0], pair[1]));
                }
            }
            0x87 if usize::from(data[0]) < n => {
                b.speeds[usize::from(data[0])] = v14(data[1], data[2])
            }
            0x89 if usize::from(data[0]) < n => {
                b.accelerations[usize::from(data[0])] = v14(data[1], data[2])
            }
            0x90 => {
                let ch = usize::from(data[0]).min(n.saturating_sub(1));
                reply.extend_from_slice(&(b.positions[ch].round() as u16).to_le_bytes());
            }
            0xA1 => {
                reply.extend_from_slice(&b.errors.to_le_bytes());
                b.errors = 0;
            }
            0xA2 => {
                for ch in 0..n {
                    set(b, ch, self.config.home[ch]);
                }
            }
            _ => {}
        }
    }

    /// The 10 ms servo update and the serial timeout.
    fn tick(&mut self) {
        let board = self.board.clone();
        let mut b = lock(&board);
        for ch in 0..self.config.channels {
            let target = f64::from(b.targets[ch]);
            let speed = f64::from(b.speeds[ch]);
            let off = b.targets[ch] == 0;
            let p = &mut b.positions[ch];
            // Off, no speed limit, or within one step: there at once.
            if off || speed == 0.0 || (*p - target).abs() <= speed {
                *p = target;
            } else {
                *p += speed * (target - *p).signum();
            }
        }
        if b.inject != 0 {
            let bits = std::mem::take(&mut b.inject);
            self.raise(&mut b, bits);
        }
        let timeout = self.config.serial_timeout_ms;
        if timeout > 0
            && !self.timed_out
            && self.last_valid.elapsed() >= Duration::from_millis(timeout)
        {
            self.timed_out = true;
            let at = self.origin.elapsed();
            b.timeouts.push(at);
            self.raise(&mut b, ERR_TIMEOUT);
        }
    }
}

fn run(
    mut master: TTYPort,
    config: BoardConfig,
    board: Arc<Mutex<Board>>,
    stop: Arc<AtomicBool>,
    origin: Instant,
) {
    let mut emu = Emulator {
        config,
        board,
        origin,
        last_valid: Instant::now(),
        timed_out: false,
        packet: Vec::new(),
    };
    let mut next_tick = Instant::now();
    let mut buf = [0u8; 512];
    let mut reply = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let n = master.bytes_to_read().unwrap_or(0) as usize;
        if n > 0
            && let Ok(got) = master.read(&mut buf[..n.min(512)])
        {
            for &byte in &buf[..got] {
                emu.feed(byte, &mut reply);
            }
            if !reply.is_empty() {
                let _ = master.write_all(&reply);
                reply.clear();
            }
        }
        if Instant::now() >= next_tick {
            next_tick += Duration::from_millis(10);
            emu.tick();
        }
        std::thread::sleep(Duration::from_micros(500));
    }
}
