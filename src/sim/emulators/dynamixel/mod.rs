//! An emulated Dynamixel X-series bus on a real pseudo-terminal, written from ROBOTIS'
//! Protocol 2.0 and X-series e-manuals: servos with a control table answer Ping, Read,
//! Write, Sync Read and Sync Write with status packets; a servo moves its Present Position
//! towards Goal Position at its Profile Velocity while torque is on; a hardware error sets
//! the status's alert bit and switches torque off; Bus Watchdog (address 98, 20 ms units)
//! stops a servo whose torque is on when no instruction packet reached it in time, reads
//! −1 (0xFF) after, and keeps Goal Position from changing until it is written 0.
//!
//! Every Goal Position taken or refused, every torque switch and every watchdog firing is
//! recorded with its time ([`Event`]), for the caller to check. [`packet`] is the servo
//! side's view of the packets.

pub mod packet;

use std::io::{self, Read, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serialport::TTYPort;

use super::{Served, lock, open_pty};
use packet::{Packet, Taken, status, take};

/// Control table address (X series): Model Number, 2 bytes.
pub const MODEL_NUMBER: usize = 0;
/// Control table address: Firmware Version, 1 byte.
pub const FIRMWARE: usize = 6;
/// Control table address: ID, 1 byte.
pub const ID: usize = 7;
/// Control table address: Return Delay Time (2 µs units), 1 byte.
pub const RETURN_DELAY_TIME: usize = 9;
/// Control table address: Operating Mode (3 = position), 1 byte.
pub const OPERATING_MODE: usize = 11;
/// Control table address: Max Position Limit, 4 bytes.
pub const MAX_POSITION_LIMIT: usize = 48;
/// Control table address: Min Position Limit, 4 bytes.
pub const MIN_POSITION_LIMIT: usize = 52;
/// Control table address: Torque Enable (RAM starts here), 1 byte.
pub const TORQUE_ENABLE: usize = 64;
/// Control table address: Hardware Error Status, 1 byte.
pub const HARDWARE_ERROR_STATUS: usize = 70;
/// Control table address: Bus Watchdog (20 ms units), 1 byte.
pub const BUS_WATCHDOG: usize = 98;
/// Control table address: Profile Velocity (0.229 rev/min units), 4 bytes.
pub const PROFILE_VELOCITY: usize = 112;
/// Control table address: Goal Position, 4 bytes.
pub const GOAL_POSITION: usize = 116;
/// Control table address: Present Position, 4 bytes.
pub const PRESENT_POSITION: usize = 132;
/// The control table's length.
const TABLE: usize = 147;

/// Status error numbers.
const ERR_INSTRUCTION: u8 = 0x02;
const ERR_DATA_LENGTH: u8 = 0x05;
const ERR_ACCESS: u8 = 0x07;

/// An event on the bus, with its time.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Goal Position of `id` set to `goal` (accepted).
    Goal {
        /// The servo.
        id: u8,
        /// The goal, ticks.
        goal: i32,
    },
    /// A Goal Position refused (out of the position limits, or the watchdog fired).
    GoalRefused {
        /// The servo.
        id: u8,
        /// The goal refused, ticks.
        goal: i32,
    },
    /// Torque switched on or off; `present` at that moment.
    Torque {
        /// The servo.
        id: u8,
        /// Whether torque is now on.
        on: bool,
        /// Present Position then, ticks.
        present: i32,
    },
    /// The Bus Watchdog of `id` fired, `silent` after the last instruction packet.
    WatchdogFired {
        /// The servo.
        id: u8,
        /// How long the servo had heard nothing.
        silent: Duration,
    },
}

/// One servo.
#[derive(Clone, Debug)]
pub struct Servo {
    /// Its control table.
    pub table: [u8; TABLE],
    present: f64,
    last_heard: Option<Instant>,
}

impl Servo {
    /// A servo `id` of `model` at `present`, limits `min..=max`, factory settings
    /// otherwise (position mode, return delay 0 as a face bus sets it).
    pub fn new(id: u8, model: u16, present: i32, min: i32, max: i32) -> Servo {
        let mut table = [0u8; TABLE];
        table[MODEL_NUMBER..MODEL_NUMBER + 2].copy_from_slice(&model.to_le_bytes());
        table[FIRMWARE] = 52;
        table[ID] = id;
        table[OPERATING_MODE] = 3;
        table[MAX_POSITION_LIMIT..MAX_POSITION_LIMIT + 4].copy_from_slice(&max.to_le_bytes());
        table[MIN_POSITION_LIMIT..MIN_POSITION_LIMIT + 4].copy_from_slice(&min.to_le_bytes());
        let mut s = Servo {
            table,
            present: f64::from(present),
            last_heard: None,
        };
        s.set_i32(GOAL_POSITION, present);
        s.set_i32(PRESENT_POSITION, present);
        s
    }

    /// The 4-byte value of the table at `address` (`None` past the table's end).
    pub fn i32_at(&self, address: usize) -> Option<i32> {
        let bytes = self.table.get(address..address.checked_add(4)?)?;
        Some(i32::from_le_bytes(bytes.try_into().ok()?))
    }

    /// A 4-byte value at one of the table's own addresses (the constants above).
    fn field(&self, address: usize) -> i32 {
        self.i32_at(address).unwrap_or(0)
    }

    fn set_i32(&mut self, address: usize, v: i32) {
        self.table[address..address + 4].copy_from_slice(&v.to_le_bytes());
    }

    /// Raises a hardware error (Hardware Error Status bits): as the factory Shutdown mask
    /// does, torque goes off and every status carries the alert bit.
    pub fn raise_hardware_error(&mut self, bits: u8) {
        self.table[HARDWARE_ERROR_STATUS] |= bits;
        self.table[TORQUE_ENABLE] = 0;
    }

    /// Its id.
    pub fn id(&self) -> u8 {
        self.table[ID]
    }

    /// Whether torque is on.
    pub fn torque(&self) -> bool {
        self.table[TORQUE_ENABLE] == 1
    }

    fn error_byte(&self, error: u8) -> u8 {
        error
            | if self.table[HARDWARE_ERROR_STATUS] != 0 {
                0x80
            } else {
                0
            }
    }

    /// Moves for `dt`; fires the watchdog when due.
    fn step(&mut self, now: Instant, dt: f64, events: &mut Vec<(Instant, Event)>) {
        let wd = self.table[BUS_WATCHDOG];
        if self.torque() && (1..=127).contains(&wd) {
            let silent = self.last_heard.map_or(Duration::ZERO, |t| now - t);
            if silent > Duration::from_millis(20 * u64::from(wd)) {
                // Stop where it is; Goal Position read-only until cleared.
                self.table[BUS_WATCHDOG] = 0xFF;
                let p = self.present.round() as i32;
                self.set_i32(GOAL_POSITION, p);
                let id = self.id();
                events.push((now, Event::WatchdogFired { id, silent }));
            }
        }
        if !self.torque() {
            return;
        }
        let goal = f64::from(self.field(GOAL_POSITION));
        // Profile Velocity is unsigned: its bits, read as the table holds them.
        let v = self.field(PROFILE_VELOCITY) as u32;
        // Profile Velocity in 0.229 rev/min; 0 = the motor's top speed (about 60 rev/min).
        let speed = if v == 0 {
            4096.0
        } else {
            f64::from(v) * 0.229 * 4096.0 / 60.0
        };
        let d = goal - self.present;
        let stepped = d.clamp(-speed * dt, speed * dt);
        self.present += stepped;
        let p = self.present.round() as i32;
        self.set_i32(PRESENT_POSITION, p);
    }

    /// Writes `data` at `address`; the status error number.
    fn write(
        &mut self,
        address: usize,
        data: &[u8],
        now: Instant,
        events: &mut Vec<(Instant, Event)>,
    ) -> u8 {
        if address.saturating_add(data.len()) > TABLE {
            return ERR_ACCESS;
        }
        // EEPROM (below 64) is writable only with torque off.
        if address < TORQUE_ENABLE && self.torque() {
            return ERR_ACCESS;
        }
        if address == GOAL_POSITION
            && let Ok(bytes) = <[u8; 4]>::try_from(data)
        {
            let goal = i32::from_le_bytes(bytes);
            let (min, max) = (
                self.field(MIN_POSITION_LIMIT),
                self.field(MAX_POSITION_LIMIT),
            );
            let id = self.id();
            if self.table[BUS_WATCHDOG] == 0xFF || !(min..=max).contains(&goal) {
                events.push((now, Event::GoalRefused { id, goal }));
                return ERR_ACCESS;
            }
            events.push((now, Event::Goal { id, goal }));
        }
        let was_on = self.torque();
        if address == BUS_WATCHDOG && data.len() == 1 && data[0] != 0 && data[0] > 127 {
            return ERR_ACCESS;
        }
        self.table[address..address + data.len()].copy_from_slice(data);
        if self.torque() != was_on {
            let (id, present) = (self.id(), self.present.round() as i32);
            events.push((
                now,
                Event::Torque {
                    id,
                    on: self.torque(),
                    present,
                },
            ));
        }
        0
    }
}

/// What the emulated bus holds, shared with its caller.
#[derive(Debug, Default)]
pub struct State {
    /// The servos.
    pub servos: Vec<Servo>,
    /// What happened, in order.
    pub events: Vec<(Instant, Event)>,
    /// Instruction packets received, by instruction.
    pub instructions: std::collections::BTreeMap<u8, u64>,
    /// Packets with a bad CRC.
    pub bad_crc: u64,
}

impl State {
    /// The servo with `id`, if the bus has one.
    pub fn servo(&self, id: u8) -> Option<&Servo> {
        self.servos.iter().find(|s| s.id() == id)
    }

    /// The servo with `id`, mutably (e.g. to raise a hardware error).
    pub fn servo_mut(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.id() == id)
    }

    fn handle(&mut self, p: &Packet, now: Instant) -> Vec<u8> {
        *self.instructions.entry(p.instruction).or_default() += 1;
        let mut out = Vec::new();
        let events = &mut self.events;
        match p.instruction {
            // Sync Read: addr(2) len(2) id...
            0x82 if p.params.len() >= 4 => {
                let addr = usize::from(u16::from_le_bytes([p.params[0], p.params[1]]));
                let len = usize::from(u16::from_le_bytes([p.params[2], p.params[3]]));
                for &id in &p.params[4..] {
                    if let Some(s) = self.servos.iter_mut().find(|s| s.id() == id) {
                        s.last_heard = Some(now);
                        if let Some(data) = s.table.get(addr..addr + len) {
                            out.extend(status(id, s.error_byte(0), data));
                        }
                    }
                }
            }
            // Sync Write: addr(2) len(2) then (id, data[len])...
            0x83 if p.params.len() >= 4 => {
                let addr = usize::from(u16::from_le_bytes([p.params[0], p.params[1]]));
                let len = usize::from(u16::from_le_bytes([p.params[2], p.params[3]]));
                for chunk in p.params[4..].chunks(len + 1) {
                    if chunk.len() != len + 1 {
                        break;
                    }
                    if let Some(s) = self.servos.iter_mut().find(|s| s.id() == chunk[0]) {
                        s.last_heard = Some(now);
                        s.write(addr, &chunk[1..], now, events);
                    }
                }
            }
            _ => {
                if p.id == 0xFE {
                    // Broadcast ping and the rest are not needed by the driver.
                    return out;
                }
                let Some(s) = self.servos.iter_mut().find(|s| s.id() == p.id) else {
                    return out; // no servo with that id: silence
                };
                s.last_heard = Some(now);
                match p.instruction {
                    0x01 => {
                        let mut params = s.table[MODEL_NUMBER..MODEL_NUMBER + 2].to_vec();
                        params.push(s.table[FIRMWARE]);
                        out.extend(status(p.id, s.error_byte(0), &params));
                    }
                    0x02 if p.params.len() == 4 => {
                        let addr = usize::from(u16::from_le_bytes([p.params[0], p.params[1]]));
                        let len = usize::from(u16::from_le_bytes([p.params[2], p.params[3]]));
                        if let Some(data) = s.table.get(addr..addr + len) {
                            out.extend(status(p.id, s.error_byte(0), data));
                        } else {
                            out.extend(status(p.id, s.error_byte(ERR_ACCESS), &[]));
                        }
                    }
                    0x03 if p.params.len() > 2 => {
                        let addr = usize::from(u16::from_le_bytes([p.params[0], p.params[1]]));
                        let e = s.write(addr, &p.params[2..], now, events);
                        out.extend(status(p.id, s.error_byte(e), &[]));
                    }
                    0x02 | 0x03 => out.extend(status(p.id, s.error_byte(ERR_DATA_LENGTH), &[])),
                    _ => out.extend(status(p.id, s.error_byte(ERR_INSTRUCTION), &[])),
                }
            }
        }
        out
    }
}

/// An emulated bus: the pty's master, served by a thread until the value is dropped.
pub struct DynamixelBus {
    /// The slave's path, for the driver (`/dev/pts/N`).
    pub slave: PathBuf,
    /// When the bus started (the events' times are instants after it).
    pub origin: Instant,
    served: Served<State>,
}

impl DynamixelBus {
    /// A bus with `servos` on a fresh pty; fails when no pty pair can be opened.
    pub fn start(servos: Vec<Servo>) -> io::Result<DynamixelBus> {
        let (master, slave, path) = open_pty(Duration::from_millis(1))?;
        let state = State {
            servos,
            ..State::default()
        };
        let served = Served::spawn("dynamixel emulator", state, slave, move |state, stop| {
            serve(master, state, stop)
        })?;
        Ok(DynamixelBus {
            slave: PathBuf::from(path),
            origin: Instant::now(),
            served,
        })
    }

    /// The bus's state now.
    pub fn state(&self) -> MutexGuard<'_, State> {
        self.served.state()
    }

    /// Stops the bus (its thread joined) and returns what it recorded.
    pub fn stop(self) -> State {
        self.served.finish()
    }
}

/// Serves the bus: reads what the driver wrote (waiting up to the master's 1 ms timeout),
/// answers each whole packet, and moves the servos for the time that passed.
fn serve(mut master: TTYPort, state: Arc<Mutex<State>>, stop: Arc<AtomicBool>) {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    let mut last = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match master.read(&mut chunk) {
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            // Nothing within the wait.
            Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
            // Anything else (no slave open: EIO): wait, and look again.
            Err(_) => std::thread::sleep(Duration::from_millis(2)),
        }
        let now = Instant::now();
        let mut st = lock(&state);
        loop {
            match take(&buf) {
                Taken::Incomplete => break,
                Taken::Garbage(n) => {
                    buf.drain(..n);
                }
                Taken::BadCrc(n) => {
                    st.bad_crc += 1;
                    buf.drain(..n);
                }
                Taken::Packet(p, n) => {
                    buf.drain(..n);
                    let reply = st.handle(&p, now);
                    if !reply.is_empty() {
                        let _ = master.write_all(&reply);
                    }
                }
            }
        }
        let dt = (now - last).as_secs_f64();
        last = now;
        let State { servos, events, .. } = &mut *st;
        for s in servos.iter_mut() {
            s.step(now, dt, events);
        }
    }
}
