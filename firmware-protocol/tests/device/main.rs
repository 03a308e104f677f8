//! The device side of the protocol: [`Device`] around the device core — message dispatch,
//! sessions, command ordering and acknowledgements, the emergency stop's priority, paged
//! Telemetry (`PROTOCOL.md` §5, §9).

mod commands;
mod dispatch;
mod playout;
mod playout_order;
mod signing;

// The head below `Device`: mapping, follower, sequence numbers, random operations, no_std.
mod follower;
mod head;
mod no_std;
mod ops;
mod sequence;

use fapstream_protocol::FapValues;
use fapstream_protocol::device::{
    ChannelConfig, Device, DeviceInfo, FapTerms, Head, HeadConfig, SlewLimits, TravelRange,
};
use fapstream_protocol::message::{Body, Hello, Message};
use fapstream_protocol::samples;

/// The head id of the sample messages.
const ID: u8 = samples::header(0, false).head_id;

/// A device with `n` channels (FAP 3 and 48 alternating), fast actuators.
fn device_with(n: usize) -> Device<64> {
    Device::new(head_with(n), DeviceInfo::new(ID))
}

/// The head of [`device_with`].
fn head_with(n: usize) -> Head<64> {
    let range = TravelRange::new(1000.0, 1500.0, 2000.0);
    let limits = SlewLimits::new(1.0e6, 1.0e9);
    let channels: Vec<ChannelConfig> = (0..n)
        .map(|i| {
            if i % 2 == 0 {
                ChannelConfig::new(FapTerms::one(3), range, limits)
            } else {
                ChannelConfig::new(FapTerms::one(48), range, limits).with_gain(0.01)
            }
        })
        .collect();
    Head::new(&channels, HeadConfig::default()).expect("valid calibration")
}

fn device() -> Device<64> {
    device_with(2)
}

fn frame(fap3: Option<i32>, key_frame: bool, seq: u16) -> Message {
    let mut v = FapValues::default();
    if let Some(x) = fap3 {
        v.set(3, x);
    }
    v.set(48, 100);
    samples::fap_message(v, key_frame, seq)
}

fn hello(session: u32) -> Message {
    let h = Hello {
        session,
        ..samples::host_hello(60)
    };
    Message::new(samples::header(0, false), Body::Hello(h))
}
