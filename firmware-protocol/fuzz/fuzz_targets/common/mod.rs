//! What the device fuzz targets share: their head, the repair that lets an input reach the
//! logic behind the decoders, and the checks on what a device answers and sends. Included
//! by each target with `mod common;`.
#![allow(dead_code)] // each target uses its part

use fapstream_protocol::Error;
use fapstream_protocol::device::{
    ChannelConfig, Device, FapTerms, Handled, Head, HeadConfig, SlewLimits, TravelRange,
};
use fapstream_protocol::message::{MAX_SIGNED_MESSAGE_LEN, crc32c};

/// The travel every channel of [`head`] keeps to, µs.
pub const TRAVEL: core::ops::RangeInclusive<f32> = 1000.0..=2000.0;

/// Four channels (jaw, lip corners, cheek) on 1000..2000 µs about 1500.
pub fn head() -> Head<4> {
    let range = TravelRange::new(1000.0, 1500.0, 2000.0);
    let limits = SlewLimits::new(2000.0, 20_000.0);
    let channels = [3u8, 48, 53, 54].map(|f| ChannelConfig::new(FapTerms::one(f), range, limits));
    Head::new(&channels, HeadConfig::default()).expect("valid")
}

/// Gives `b` a consistent `body_len`, clears the flags `clear` of its header (at least the
/// signed flag, 0x04) and fixes its CRC, when it is long enough to be a message and short
/// enough to be signed afterwards. Returns whether it did.
pub fn make_consistent(b: &mut [u8], clear: u8) -> bool {
    let n = b.len();
    if !(16..=MAX_SIGNED_MESSAGE_LEN - 13).contains(&n) {
        return false;
    }
    b[10..12].copy_from_slice(&((n - 16) as u16).to_le_bytes());
    b[2] &= !(clear | 0x04);
    let crc = crc32c(&b[..n - 4]);
    b[n - 4..].copy_from_slice(&crc.to_le_bytes());
    true
}

/// Checks that the answer to what `d` handled, and everything it sends by `now`, encodes.
pub fn answers_encode<const N: usize, const P: usize>(
    d: &mut Device<N, P>,
    handled: Result<Handled, Error>,
    now: u64,
) {
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    if let Some(body) = handled.ok().and_then(|h| h.reply()) {
        d.message(body, now)
            .encode(&mut out)
            .expect("an answer encodes");
    }
    while let Some(m) = d.poll(now) {
        m.encode(&mut out).expect("what the device sends encodes");
    }
}

/// Checks that every channel of `head` is inside [`TRAVEL`].
pub fn assert_in_travel<const N: usize>(head: &Head<N>) {
    for c in head.channels() {
        assert!(TRAVEL.contains(&c.position()));
    }
}
