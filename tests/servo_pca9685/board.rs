//! An emulated NXP PCA9685 behind a test double of the I²C bus, written from the datasheet
//! (NXP PCA9685 product data sheet, rev. 4, §7.3): the register file and its power-up values,
//! the register pointer with MODE1's auto-increment bit, PRE_SCALE writable only while SLEEP
//! is set, RESTART set when the oscillator is stopped under running PWM and cleared by
//! writing 1, the ALL_LED registers, address acknowledge. Every transaction is logged with
//! its time; every write that completes a full set of outputs is kept as the 16 pulse widths
//! the outputs then carry, in µs of the board's real oscillator.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use embedded_hal::i2c::{ErrorKind, ErrorType, I2c, NoAcknowledgeSource, Operation};

pub const MODE1: u8 = 0x00;
pub const MODE2: u8 = 0x01;
pub const LED0_ON_L: u8 = 0x06;
pub const ALL_LED_ON_L: u8 = 0xFA;
pub const ALL_LED_OFF_L: u8 = 0xFC;
pub const PRE_SCALE: u8 = 0xFE;
pub const RESTART: u8 = 0x80;
pub const AI: u8 = 0x20;
pub const SLEEP: u8 = 0x10;
pub const ALLCALL: u8 = 0x01;
/// Bit 4 of LEDn_ON_H / LEDn_OFF_H: full on / full off.
pub const FULL: u8 = 0x10;

/// One bus transaction as the board saw it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Transfer {
    /// A write: the register pointer then the data.
    Write { at: Duration, bytes: Vec<u8> },
    /// A read of `len` bytes from the pointer `reg`.
    Read { at: Duration, reg: u8, len: usize },
}

/// The 16 outputs after a write, µs of pulse (0 = no pulse).
#[derive(Clone, Copy, Debug)]
pub struct Outputs {
    pub at: Duration,
    pub us: [f64; 16],
}

#[derive(Debug)]
pub struct State {
    pub regs: [u8; 256],
    pub log: Vec<Transfer>,
    pub outputs: Vec<Outputs>,
    /// Writes to PRE_SCALE the board ignored (SLEEP was clear).
    pub blocked_prescale: usize,
    /// Writes to the PWM registers within 500 µs of waking (timing not guaranteed, §7.3.1).
    pub early_pwm_writes: usize,
    /// When SLEEP was last cleared.
    pub woke_at: Option<Duration>,
    /// Restarts (RESTART written 1 while set) and when.
    pub restarts: Vec<Duration>,
    /// From now on every transaction is not acknowledged (a board unplugged).
    pub unplugged: bool,
    pub address: u8,
    pub oscillator_hz: f64,
    pub origin: Instant,
}

/// The bus double with one board on it; clones share the board.
#[derive(Clone, Debug)]
pub struct Board(pub Arc<Mutex<State>>);

/// A bus error, as i2c-dev reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BusError(pub ErrorKind);

impl embedded_hal::i2c::Error for BusError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

impl Board {
    /// A board at `address` just powered up (§7.3: MODE1 0x11, MODE2 0x04, every output
    /// full off, PRE_SCALE 0x1E) whose oscillator really runs at `oscillator_hz`.
    pub fn new(address: u8, oscillator_hz: f64) -> Board {
        let mut regs = [0u8; 256];
        regs[MODE1 as usize] = SLEEP | ALLCALL;
        regs[MODE2 as usize] = 0x04;
        regs[0x02] = 0xE2;
        regs[0x03] = 0xE4;
        regs[0x04] = 0xE8;
        regs[0x05] = 0xE0;
        for ch in 0..16 {
            regs[usize::from(LED0_ON_L) + 4 * ch + 3] = FULL;
        }
        regs[usize::from(ALL_LED_OFF_L) + 1] = FULL;
        regs[PRE_SCALE as usize] = 0x1E;
        Board(Arc::new(Mutex::new(State {
            regs,
            log: Vec::new(),
            outputs: Vec::new(),
            blocked_prescale: 0,
            early_pwm_writes: 0,
            woke_at: None,
            restarts: Vec::new(),
            unplugged: false,
            address,
            oscillator_hz,
            origin: Instant::now(),
        })))
    }

    /// A board left running by an earlier session: awake, auto-increment on, 50 Hz, every
    /// output pulsing 2000 µs.
    pub fn left_running(address: u8, oscillator_hz: f64) -> Board {
        let b = Board::new(address, oscillator_hz);
        {
            let mut s = b.state();
            s.regs[MODE1 as usize] = AI | ALLCALL;
            s.regs[PRE_SCALE as usize] = 121;
            let counts = (2000e-6 * oscillator_hz / 122.0).round() as u16;
            for ch in 0..16 {
                let r = usize::from(LED0_ON_L) + 4 * ch;
                s.regs[r..r + 4].copy_from_slice(&[0, 0, counts as u8, (counts >> 8) as u8]);
            }
        }
        b
    }

    pub fn state(&self) -> MutexGuard<'_, State> {
        self.0.lock().unwrap()
    }
}

impl State {
    fn now(&self) -> Duration {
        self.origin.elapsed()
    }

    /// Whether any output is pulsing (PWM running, for RESTART).
    fn pwm_active(&self) -> bool {
        (0..16).any(|ch| self.pulse_counts(ch).is_some_and(|c| c > 0))
    }

    /// Output `ch`'s high time in counts (None: full off), ON at its ON count.
    pub fn pulse_counts(&self, ch: usize) -> Option<u16> {
        let r = usize::from(LED0_ON_L) + 4 * ch;
        let off_h = self.regs[r + 3];
        if off_h & FULL != 0 {
            return None;
        }
        let on = u16::from_le_bytes([self.regs[r], self.regs[r + 1] & 0x0F]);
        let off = u16::from_le_bytes([self.regs[r + 2], off_h & 0x0F]);
        if self.regs[r + 1] & FULL != 0 {
            return Some(4096);
        }
        Some((off + 4096 - on) % 4096)
    }

    /// Output `ch`'s pulse, µs (0: none).
    pub fn pulse_us(&self, ch: usize) -> f64 {
        let prescale = f64::from(self.regs[PRE_SCALE as usize]) + 1.0;
        self.pulse_counts(ch)
            .map_or(0.0, |c| f64::from(c) * prescale * 1e6 / self.oscillator_hz)
    }

    /// The PWM period the board runs, µs.
    pub fn period_us(&self) -> f64 {
        4096.0 * (f64::from(self.regs[PRE_SCALE as usize]) + 1.0) * 1e6 / self.oscillator_hz
    }

    fn write_reg(&mut self, reg: u8, value: u8) {
        match reg {
            MODE1 => {
                let old = self.regs[0];
                // RESTART reads 1 once the oscillator was stopped under running PWM; writing
                // 1 (awake) clears it and restarts the outputs; writing 0 does nothing.
                let mut new = value & !RESTART;
                if old & RESTART != 0 {
                    if value & RESTART != 0 && value & SLEEP == 0 {
                        let at = self.now();
                        self.restarts.push(at);
                    } else {
                        new |= RESTART;
                    }
                } else if old & SLEEP == 0 && value & SLEEP != 0 && self.pwm_active() {
                    new |= RESTART;
                }
                if old & SLEEP != 0 && value & SLEEP == 0 {
                    self.woke_at = Some(self.now());
                }
                self.regs[0] = new;
            }
            PRE_SCALE => {
                if self.regs[0] & SLEEP != 0 {
                    self.regs[PRE_SCALE as usize] = value.max(3);
                } else {
                    self.blocked_prescale += 1;
                }
            }
            0x06..=0x45 | 0xFA..=0xFD => {
                let awake = self.regs[0] & SLEEP == 0;
                if awake
                    && self
                        .woke_at
                        .is_some_and(|w| self.now() < w + Duration::from_micros(500))
                {
                    self.early_pwm_writes += 1;
                }
                self.regs[reg as usize] = value;
                if reg >= 0xFA {
                    self.apply_all(reg);
                }
            }
            0x46..=0xF9 | 0xFF => {} // reserved / test mode: ignored
            _ => self.regs[reg as usize] = value,
        }
    }

    /// ALL_LED registers load every output's register of the same kind (§7.3.4).
    fn apply_all(&mut self, reg: u8) {
        let k = usize::from(reg - ALL_LED_ON_L);
        for ch in 0..16 {
            self.regs[usize::from(LED0_ON_L) + 4 * ch + k] = self.regs[reg as usize];
        }
    }

    fn next(&self, reg: u8) -> u8 {
        if self.regs[0] & AI == 0 {
            reg
        } else if reg == 0x45 {
            0xFA
        } else {
            reg.wrapping_add(1)
        }
    }

    fn snapshot(&mut self) {
        let at = self.now();
        let mut us = [0.0; 16];
        for (ch, u) in us.iter_mut().enumerate() {
            *u = self.pulse_us(ch);
        }
        self.outputs.push(Outputs { at, us });
    }
}

impl ErrorType for Board {
    type Error = BusError;
}

impl I2c for Board {
    fn transaction(
        &mut self,
        address: u8,
        operations: &mut [Operation<'_>],
    ) -> Result<(), BusError> {
        let mut s = self.state();
        if s.unplugged || address != s.address {
            return Err(BusError(ErrorKind::NoAcknowledge(
                NoAcknowledgeSource::Address,
            )));
        }
        let mut pointer: Option<u8> = None;
        for op in operations {
            match op {
                Operation::Write(bytes) => {
                    let at = s.now();
                    s.log.push(Transfer::Write {
                        at,
                        bytes: bytes.to_vec(),
                    });
                    let Some((&reg, data)) = bytes.split_first() else {
                        continue;
                    };
                    let mut r = reg;
                    for &b in data {
                        s.write_reg(r, b);
                        r = s.next(r);
                    }
                    pointer = Some(r);
                    let touches_pwm = (0x06..=0x45).contains(&reg) || reg >= 0xFA;
                    if touches_pwm && !data.is_empty() && reg != PRE_SCALE {
                        s.snapshot();
                    }
                    if data.is_empty() {
                        pointer = Some(reg);
                    }
                }
                Operation::Read(buf) => {
                    let reg = pointer.unwrap_or(0);
                    let at = s.now();
                    s.log.push(Transfer::Read {
                        at,
                        reg,
                        len: buf.len(),
                    });
                    let mut r = reg;
                    for b in buf.iter_mut() {
                        *b = s.regs[r as usize];
                        r = s.next(r);
                    }
                }
            }
        }
        Ok(())
    }
}
