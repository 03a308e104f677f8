//! The Maestro's serial command bytes (Pololu Maestro User's Guide §5.c–5.e): the compact
//! and Pololu protocols, the commands this driver sends, the optional CRC-7 and the bits of
//! the Get Errors word.
//!
//! Every command byte has its top bit set; every data byte is 7-bit, a 14-bit value going as
//! `v & 0x7F, (v >> 7) & 0x7F`. Targets are in quarter-microseconds (1500 µs is 6000); a
//! target of 0 stops the channel's pulses (the servo goes limp).

/// Set Target: `84 channel lo hi`.
pub const SET_TARGET: u8 = 0x84;
/// Set Speed: `87 channel lo hi`, in (0.25 µs)/(10 ms), 0 = unlimited.
pub const SET_SPEED: u8 = 0x87;
/// Set Acceleration: `89 channel lo hi`, in (0.25 µs)/(10 ms)/(80 ms), 0..=255, 0 = unlimited.
pub const SET_ACCELERATION: u8 = 0x89;
/// Get Position: `90 channel`, answered with two bytes, little-endian, quarter-µs.
pub const GET_POSITION: u8 = 0x90;
/// Set Multiple Targets (Mini Maestro 12, 18, 24): `9F count first lo hi lo hi ...`.
pub const SET_MULTIPLE_TARGETS: u8 = 0x9F;
/// Get Errors: `A1`, answered with the two-byte error word, which it then clears.
pub const GET_ERRORS: u8 = 0xA1;
/// Go Home: `A2`, every channel to its "on startup or error" setting.
pub const GO_HOME: u8 = 0xA2;
/// The first byte of a Pololu-protocol command.
pub const POLOLU_START: u8 = 0xAA;
/// The device number a Maestro has out of the box.
pub const DEFAULT_DEVICE_NUMBER: u8 = 12;
/// The largest 14-bit value a data pair carries.
pub const MAX_14BIT: u16 = 0x3FFF;

/// Which framing the commands go in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Protocol {
    /// `command, data...`: the board that hears the line answers.
    Compact,
    /// `AA, device, command & 7F, data...`: only the board with that device number (0..=127)
    /// answers, so several can share one line (a daisy chain).
    Pololu {
        /// The addressed board's device number.
        device: u8,
    },
}

/// How commands are framed on one line: the protocol and whether a CRC-7 byte follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Framing {
    /// Compact or Pololu.
    pub protocol: Protocol,
    /// Append the CRC-7 of each command (the board must have "Enable CRC" set).
    pub crc: bool,
}

impl Framing {
    /// Appends one command (`command` with its top bit set, then `data`, 7-bit each) to
    /// `out`, in this framing.
    pub fn push(&self, out: &mut Vec<u8>, command: u8, data: &[u8]) {
        let start = out.len();
        match self.protocol {
            Protocol::Compact => out.push(command),
            Protocol::Pololu { device } => {
                out.extend_from_slice(&[POLOLU_START, device & 0x7F, command & 0x7F])
            }
        }
        out.extend(data.iter().map(|b| b & 0x7F));
        if self.crc {
            let crc = crc7(&out[start..]);
            out.push(crc);
        }
    }

    /// Set Target of `channel` to `target` quarter-µs.
    pub fn set_target(&self, out: &mut Vec<u8>, channel: u8, target: u16) {
        let [lo, hi] = split14(target);
        self.push(out, SET_TARGET, &[channel, lo, hi]);
    }

    /// Set Multiple Targets: `targets` to the channels from `first` on.
    pub fn set_multiple_targets(&self, out: &mut Vec<u8>, first: u8, targets: &[u16]) {
        let mut data = Vec::with_capacity(2 + 2 * targets.len());
        data.push(targets.len() as u8);
        data.push(first);
        for &t in targets {
            data.extend_from_slice(&split14(t));
        }
        self.push(out, SET_MULTIPLE_TARGETS, &data);
    }

    /// Set Speed of `channel`.
    pub fn set_speed(&self, out: &mut Vec<u8>, channel: u8, speed: u16) {
        let [lo, hi] = split14(speed);
        self.push(out, SET_SPEED, &[channel, lo, hi]);
    }

    /// Set Acceleration of `channel`.
    pub fn set_acceleration(&self, out: &mut Vec<u8>, channel: u8, acceleration: u16) {
        let [lo, hi] = split14(acceleration);
        self.push(out, SET_ACCELERATION, &[channel, lo, hi]);
    }

    /// Get Position of `channel` (two bytes come back).
    pub fn get_position(&self, out: &mut Vec<u8>, channel: u8) {
        self.push(out, GET_POSITION, &[channel]);
    }

    /// Get Errors (two bytes come back).
    pub fn get_errors(&self, out: &mut Vec<u8>) {
        self.push(out, GET_ERRORS, &[]);
    }
}

/// A 14-bit value as its two 7-bit data bytes, low first (values above 14 bits are capped).
pub fn split14(v: u16) -> [u8; 2] {
    let v = v.min(MAX_14BIT);
    [(v & 0x7F) as u8, ((v >> 7) & 0x7F) as u8]
}

/// The Maestro's CRC-7 of `bytes`: polynomial 0x91 taken least significant bit first, from
/// 0 (User's Guide §5.d; `83 01` gives `17`).
pub fn crc7(bytes: &[u8]) -> u8 {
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

/// The bits of the Get Errors word (User's Guide §4.e), with their names.
pub const ERROR_BITS: [(u16, &str); 9] = [
    (1 << 0, "serial signal error"),
    (1 << 1, "serial overrun"),
    (1 << 2, "serial buffer full"),
    (1 << 3, "serial CRC error"),
    (1 << 4, "serial protocol error"),
    (1 << 5, "serial timeout"),
    (1 << 6, "script stack error"),
    (1 << 7, "script call stack error"),
    (1 << 8, "script program counter error"),
];

/// The Get Errors bit the serial timeout sets.
pub const SERIAL_TIMEOUT: u16 = 1 << 5;

/// The names of the bits set in an error word, comma-separated (`none` for 0).
pub fn error_names(word: u16) -> String {
    let names: Vec<&str> = ERROR_BITS
        .iter()
        .filter(|(bit, _)| word & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    if names.is_empty() {
        "none".to_string()
    } else {
        names.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COMPACT: Framing = Framing {
        protocol: Protocol::Compact,
        crc: false,
    };

    #[test]
    fn set_target_matches_the_manual() {
        let mut out = Vec::new();
        COMPACT.set_target(&mut out, 0, 1500 * 4);
        assert_eq!(out, [0x84, 0x00, 0x70, 0x2E]);
    }

    #[test]
    fn set_multiple_targets_matches_the_manual() {
        // Channel 3 off (0), channel 4 to 1500 µs.
        let mut out = Vec::new();
        COMPACT.set_multiple_targets(&mut out, 3, &[0, 6000]);
        assert_eq!(out, [0x9F, 0x02, 0x03, 0x00, 0x00, 0x70, 0x2E]);
    }

    #[test]
    fn crc7_matches_the_manual() {
        assert_eq!(crc7(&[0x83, 0x01]), 0x17);
        let mut out = Vec::new();
        Framing {
            protocol: Protocol::Compact,
            crc: true,
        }
        .push(&mut out, 0x83, &[0x01]);
        assert_eq!(out, [0x83, 0x01, 0x17]);
    }

    #[test]
    fn pololu_protocol_addresses_a_device() {
        // The manual's Pololu-protocol Set Target: AA, device 12 (0C), 04, then the data.
        let mut out = Vec::new();
        Framing {
            protocol: Protocol::Pololu { device: 12 },
            crc: false,
        }
        .set_target(&mut out, 0, 6000);
        assert_eq!(out, [0xAA, 0x0C, 0x04, 0x00, 0x70, 0x2E]);
    }

    #[test]
    fn queries_and_settings_have_their_bytes() {
        let mut out = Vec::new();
        COMPACT.get_position(&mut out, 5);
        COMPACT.get_errors(&mut out);
        COMPACT.set_speed(&mut out, 1, 140);
        COMPACT.set_acceleration(&mut out, 1, 4);
        assert_eq!(
            out,
            [0x90, 5, 0xA1, 0x87, 1, 0x0C, 0x01, 0x89, 1, 0x04, 0x00]
        );
    }

    #[test]
    fn data_bytes_stay_seven_bit() {
        assert_eq!(split14(0xFFFF), [0x7F, 0x7F]);
        let mut out = Vec::new();
        COMPACT.set_target(&mut out, 0xFF, 0);
        assert!(out[1..].iter().all(|b| b & 0x80 == 0));
    }

    #[test]
    fn error_words_are_named() {
        assert_eq!(error_names(0), "none");
        assert_eq!(
            error_names(SERIAL_TIMEOUT | 0x0A),
            "serial overrun, serial CRC error, serial timeout"
        );
    }
}
