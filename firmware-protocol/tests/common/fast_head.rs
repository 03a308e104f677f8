//! The head the UDP rigs run (`tests/safety`, `tests/signing_udp`): one channel on FAP 3,
//! 1000..2000 µs about 1500, with slew limits fast enough that motion never hides an
//! effect. Included with `#[path = "../common/fast_head.rs"]`.

use fapstream_protocol::device::{
    ChannelConfig, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};

/// A fresh one-channel head with room for 4.
pub fn head() -> Head<4> {
    let range = TravelRange::new(1000.0, 1500.0, 2000.0);
    let limits = SlewLimits::new(1.0e6, 1.0e9);
    let channels = [ChannelConfig::new(FapTerms::one(3), range, limits)];
    Head::new(&channels, HeadConfig::default()).expect("valid calibration")
}
