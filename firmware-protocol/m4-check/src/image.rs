//! What every m4-check image shares: the panic handler that proves no panic path survives,
//! and the six servos (jaw, lip corners, cheeks, head pitch), in microseconds of pulse width,
//! on FAPs and a calibration the optimiser cannot see through. Included by each image with
//! `#[path = "../image.rs"] mod image;`.

use core::hint::black_box;
use core::panic::PanicInfo;

use fapstream_protocol::device::{
    ChannelConfig, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};

unsafe extern "C" {
    /// Deliberately undefined: referencing it fails the link.
    fn a_panic_path_survived() -> !;
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    // SAFETY: never called in a linked image; that is what the link proves.
    unsafe { a_panic_path_survived() }
}

/// The servos' slew limits, µs/s and µs/s².
pub fn limits() -> SlewLimits {
    black_box(SlewLimits::new(2000.0, 20_000.0))
}

/// The head; a calibration the core refused would stop here (real firmware would report it
/// and stay put).
pub fn six_servo_head() -> Head<6> {
    let range = black_box(TravelRange::new(1000.0, 1500.0, 2000.0));
    let limits = limits();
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
