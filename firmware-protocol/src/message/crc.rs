//! CRC-32C (Castagnoli), the one checksum of the protocol.
//!
//! Catalogue name CRC-32/ISCSI: polynomial 0x1EDC6F41, initial value 0xFFFFFFFF, input and
//! output reflected, final XOR 0xFFFFFFFF, check value (CRC of ASCII `123456789`) 0xE3069283.
//! It covers the header and body of every message and is sent little-endian after them.

use crc::{CRC_32_ISCSI, Crc};

#[cfg(feature = "fast-crc")]
type Tables = crc::Table<16>;
#[cfg(not(feature = "fast-crc"))]
type Tables = crc::Table<1>;

static CRC32C: Crc<u32, Tables> = Crc::<u32, Tables>::new(&CRC_32_ISCSI);

/// The CRC-32C of `bytes`.
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(b""), 0);
    }
}
