//! What every servo controller's sink does the same way: load the profile its address names
//! (`?profile=FILE`), build the host-side head over the controller's driver, and wrap it as
//! the engine's destination ([`HeadSink`]). A controller's factory parses its own parameters,
//! opens its port, makes its driver and calls [`servo_head_sink`].

use std::path::Path;

use fapstream_protocol::message::Identity;

use crate::head::{HeadDriver, HeadOptions, HeadSettings, HeadSink, HostHead, Profile};
use crate::sink::{Address, Sink, SinkError};

/// Vendor id a host-driven servo head announces in its Hello (the device core on the host
/// for a controller that has no firmware of ours).
pub const SERVO_HEAD_VENDOR_ID: u16 = 0x5A18;

/// The control period of a servo head, µs: the device core steps (slew limits, watchdog)
/// at least this often between driver writes, whatever the stream's rate.
pub const SERVO_PERIOD_US: u64 = 5_000;

/// Loads the profile named by the address's `profile` parameter (required for a servo
/// controller: it says which FAPs drive which channel, and the channels' limits).
pub fn load_profile(address: &Address) -> Result<Profile, SinkError> {
    let path = address.raw_param("profile").ok_or_else(|| {
        SinkError::Address(address.bad_value(
            "profile",
            "",
            "a servo controller needs ?profile=FILE (a head profile: which FAPs drive which \
             channel, within which limits; see examples/heads/)",
        ))
    })?;
    Profile::load(Path::new(path), &crate::fap::number_by_name)
        .map_err(|e| SinkError::NotFound(e.to_string()))
}

/// The identity a servo head announces: our vendor id, `model_id` the channel count,
/// `unique_id` a value the driver derives from the controller (its port, its bus ids).
pub fn servo_identity(profile: &Profile, unique_id: u64) -> Identity {
    Identity {
        vendor_id: SERVO_HEAD_VENDOR_ID,
        model_id: profile.channels.len() as u16,
        firmware: [0, 1, 0],
        unique_id,
    }
}

/// The engine's destination for a servo controller: the device core with `profile` over
/// `driver`, at the stream's rate, going to neutral (and then releasing torque where the
/// controller has it) when the stream ends.
pub fn servo_head_sink<D: HeadDriver>(
    address: &Address,
    profile: Profile,
    driver: D,
    unique_id: u64,
) -> Result<Box<dyn Sink>, SinkError> {
    let settings = HeadSettings {
        identity: servo_identity(&profile, unique_id),
        links: 0,
        period_us: SERVO_PERIOD_US,
        options: HeadOptions::default(),
    };
    let head =
        HostHead::new(profile, driver, settings).map_err(|e| SinkError::NotFound(e.to_string()))?;
    Ok(Box::new(HeadSink::new(address.as_str(), head)))
}
