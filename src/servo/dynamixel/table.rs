//! What the driver knows of the servos: the X-series control table (the addresses every
//! X-series model shares, from ROBOTIS' e-manual), the model numbers a ping answers with, and
//! how long a tick's packets take on the bus.

use std::time::Duration;

/// Return Delay Time (1 byte, EEPROM): the servo waits this many 2 µs units before its
/// status packet (factory value 250, i.e. 500 µs).
pub const RETURN_DELAY_TIME: u16 = 9;
/// Operating Mode (1 byte, EEPROM): 3 position, 4 extended position, 5 current-based
/// position.
pub const OPERATING_MODE: u16 = 11;
/// Torque Enable (1 byte): 1 on, 0 off.
pub const TORQUE_ENABLE: u16 = 64;
/// Hardware Error Status (1 byte): bit 0 input voltage, 2 overheating, 3 motor encoder,
/// 4 electrical shock, 5 overload.
pub const HARDWARE_ERROR_STATUS: u16 = 70;
/// Bus Watchdog (1 byte, signed): 1..=127 enables it in 20 ms units, 0 disables and clears
/// it, −1 (0xFF) says it fired.
pub const BUS_WATCHDOG: u16 = 98;
/// Profile Velocity (4 bytes): the servo's own speed limit, 0.229 rev/min units (0 = none).
pub const PROFILE_VELOCITY: u16 = 112;
/// Goal Position (4 bytes, signed), ticks.
pub const GOAL_POSITION: u16 = 116;
/// Present Position (4 bytes, signed), ticks.
pub const PRESENT_POSITION: u16 = 132;

/// The Bus Watchdog's unit, ms.
pub const WATCHDOG_UNIT_MS: u32 = 20;
/// What Bus Watchdog reads after it fired.
pub const WATCHDOG_FIRED: u8 = 0xFF;
/// Operating modes whose Goal Position the driver writes.
pub const POSITION_MODES: [u8; 3] = [3, 4, 5];
/// Ticks per second of one Profile Velocity unit (0.229 rev/min × 4096 ticks / 60 s).
pub const TICKS_PER_S_PER_VELOCITY_UNIT: f64 = 0.229 * 4096.0 / 60.0;

/// Bit in a channel's fault word: the servo did not answer a read.
pub const FAULT_NO_ANSWER: u16 = 0x100;
/// Bit in a channel's fault word: the servo's Bus Watchdog fired (it stopped by itself and
/// ignores Goal Position until the next start clears it).
pub const FAULT_WATCHDOG_FIRED: u16 = 0x200;
/// Bit in a channel's fault word: the status packet's alert bit (details in the low byte,
/// the servo's Hardware Error Status).
pub const FAULT_ALERT: u16 = 0x400;

/// The X-series models (Protocol 2.0, the control table above) by the model number a ping
/// returns (ROBOTIS e-manual model pages; ROBOTIS' DynamixelWorkbench model list).
pub const X_SERIES: [(u16, &str); 17] = [
    (1000, "XH430-W350"),
    (1010, "XH430-W210"),
    (1020, "XM430-W350"),
    (1030, "XM430-W210"),
    (1040, "XH430-V350"),
    (1050, "XH430-V210"),
    (1060, "XL430-W250"),
    (1070, "XC430-W150"),
    (1080, "XC430-W240"),
    (1090, "2XL430-W250"),
    (1120, "XM540-W270"),
    (1130, "XM540-W150"),
    (1160, "2XC430-W250"),
    (1170, "XW540-T260"),
    (1180, "XW540-T140"),
    (1190, "XL330-M077"),
    (1200, "XL330-M288"),
];

/// The name of an X-series model, `None` for any other model number.
pub fn x_series_name(model: u16) -> Option<&'static str> {
    X_SERIES.iter().find(|(m, _)| *m == model).map(|(_, n)| *n)
}

/// Hardware Error Status bits, named.
pub fn hardware_error_text(bits: u8) -> String {
    const NAMES: [(u8, &str); 5] = [
        (0x01, "input voltage"),
        (0x04, "overheating"),
        (0x08, "motor encoder"),
        (0x10, "electrical shock"),
        (0x20, "overload"),
    ];
    let named: Vec<&str> = NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect();
    if named.is_empty() {
        format!("0x{bits:02X}")
    } else {
        format!("0x{bits:02X} ({})", named.join(", "))
    }
}

/// Bytes of an instruction packet with `params` parameter bytes (before stuffing): header
/// `FF FF FD 00`, id, length (2), instruction, parameters, CRC (2).
pub const fn instruction_bytes(params: usize) -> usize {
    10 + params
}

/// Bytes of a status packet with `params` parameter bytes: as an instruction packet plus
/// the error byte.
pub const fn status_bytes(params: usize) -> usize {
    11 + params
}

/// What one control tick puts on the bus for `servos` servos at `baud` (8N1: 10 bits a
/// byte).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickLoad {
    /// Bytes of the Sync Write of Goal Position (4 bytes each).
    pub sync_write_bytes: usize,
    /// Bytes of the Sync Read of Present Position: the instruction and every status.
    pub sync_read_bytes: usize,
    /// Time on the wire of the Sync Write.
    pub sync_write: Duration,
    /// Time of the Sync Read: its bytes plus each servo's return delay.
    pub sync_read: Duration,
}

impl TickLoad {
    /// The load of one tick for `servos` servos at `baud`, each answering after
    /// `return_delay`.
    pub fn new(servos: usize, baud: u32, return_delay: Duration) -> TickLoad {
        let sync_write_bytes = instruction_bytes(4 + 5 * servos);
        let sync_read_bytes = instruction_bytes(4 + servos) + servos * status_bytes(4);
        let wire = |bytes: usize| {
            Duration::from_nanos((bytes as u64 * 10 * 1_000_000_000).div_ceil(u64::from(baud)))
        };
        TickLoad {
            sync_write_bytes,
            sync_read_bytes,
            sync_write: wire(sync_write_bytes),
            sync_read: wire(sync_read_bytes) + return_delay * servos as u32,
        }
    }

    /// Sync Write plus Sync Read.
    pub fn both(&self) -> Duration {
        self.sync_write + self.sync_read
    }

    /// The share of a `period` the bus is busy when every tick writes and reads (1.0 = all
    /// of it; above 1 it does not fit).
    pub fn share_of(&self, period: Duration) -> f64 {
        self.both().as_secs_f64() / period.as_secs_f64()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn twelve_servos_at_one_megabaud() {
        let load = TickLoad::new(12, 1_000_000, Duration::ZERO);
        // 10 + 4 + 60 bytes of Sync Write; 26 + 12 x 15 of Sync Read.
        assert_eq!(load.sync_write_bytes, 74);
        assert_eq!(load.sync_read_bytes, 206);
        assert_eq!(load.sync_write, Duration::from_micros(740));
        assert_eq!(load.sync_read, Duration::from_micros(2060));
        let slow = TickLoad::new(12, 1_000_000, Duration::from_micros(500));
        assert_eq!(slow.sync_read, Duration::from_micros(8060));
        assert!(slow.share_of(Duration::from_millis(10)) < 1.0);
        assert!(slow.share_of(Duration::from_millis(5)) > 1.0);
    }

    #[test]
    fn models_and_error_bits_are_named() {
        assert_eq!(x_series_name(1200), Some("XL330-M288"));
        assert_eq!(x_series_name(350), None);
        assert_eq!(hardware_error_text(0x24), "0x24 (overheating, overload)");
        assert_eq!(hardware_error_text(0x02), "0x02");
    }
}
