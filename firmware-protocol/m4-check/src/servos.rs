//! The six servos of the m4-check images (jaw, lip corners, cheeks, head pitch), in
//! microseconds of pulse width, on FAPs the optimiser cannot see through.

use core::hint::black_box;

use fapstream_protocol::device::{
    ChannelConfig, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};

/// The head; a calibration the core refused would stop here (real firmware would report it
/// and stay put).
pub fn six_servo_head() -> Head<6> {
    let range = TravelRange {
        min: 1000.0,
        neutral: 1500.0,
        max: 2000.0,
    };
    let limits = SlewLimits {
        max_velocity: 2000.0,
        max_acceleration: 20_000.0,
    };
    let channels = black_box([3, 53, 54, 39, 40, 49])
        .map(|fap| ChannelConfig::new(FapTerms::one(fap), range, limits).with_gain(0.5));
    match Head::<6>::new(&channels, HeadConfig::default()) {
        Ok(head) => head,
        Err(_) => stay(),
    }
}

/// Spins forever.
pub fn stay() -> ! {
    loop {
        core::hint::spin_loop();
    }
}
