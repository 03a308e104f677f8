//! 16-bit sequence numbers with wrap-around (serial-number arithmetic, RFC 1982 style).
//!
//! A number `seq` is *newer* than a reference `last` when `(seq - last) mod 2^16` lies in
//! `1..=32767`, a *duplicate* when it is `0`, and *older* (stale) otherwise. The half-way
//! distance 32768, which RFC 1982 leaves undefined, counts as older: a device never moves
//! because of a frame whose age it cannot tell.

/// How a received sequence number relates to the last accepted one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SeqOrder {
    /// Newer. `skipped` is how many numbers lie strictly between the two
    /// (0 = the expected next number; more means frames were lost or are late).
    Newer {
        /// Sequence numbers jumped over (`(seq - last) mod 2^16 - 1`).
        skipped: u16,
    },
    /// The same number again.
    Duplicate,
    /// Older than (or exactly half the number space away from) the reference.
    Older,
}

/// Compares `seq` with the reference `last` in serial-number arithmetic.
pub const fn seq_order(seq: u16, last: u16) -> SeqOrder {
    let diff = seq.wrapping_sub(last);
    if diff == 0 {
        SeqOrder::Duplicate
    } else if diff < 0x8000 {
        SeqOrder::Newer {
            skipped: diff.wrapping_sub(1),
        }
    } else {
        SeqOrder::Older
    }
}

/// Whether `seq` is strictly newer than `last` (see [`seq_order`]).
pub const fn seq_newer(seq: u16, last: u16) -> bool {
    matches!(seq_order(seq, last), SeqOrder::Newer { .. })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_and_halfway() {
        assert_eq!(seq_order(0, 65535), SeqOrder::Newer { skipped: 0 });
        assert_eq!(seq_order(5, 65530), SeqOrder::Newer { skipped: 10 });
        assert_eq!(seq_order(65535, 0), SeqOrder::Older);
        assert_eq!(seq_order(7, 7), SeqOrder::Duplicate);
        assert_eq!(seq_order(32767, 0), SeqOrder::Newer { skipped: 32766 });
        assert_eq!(seq_order(32768, 0), SeqOrder::Older);
        assert!(!seq_newer(3, 3));
    }
}
