//! Any bytes as TimeSyncRequest / TimeSyncReply bodies (never panic; whatever decodes
//! re-encodes to the same bytes), and as a sequence of exchanges (t1, t2, t3, t4) fed to the
//! estimator, whose mapping is then used: never panics, and a host timestamp maps to a device
//! time within ±2^31 µs of now.
#![no_main]

use fapstream_protocol::time_sync::{TimeSync, TimeSyncConfig, TimeSyncReply, TimeSyncRequest};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for len in [8, 16] {
        let body = data.get(..len.min(data.len())).unwrap_or(&[]);
        if let Ok(r) = TimeSyncRequest::decode_body(body) {
            let mut b = [0u8; 8];
            assert_eq!(r.encode_body(&mut b), Ok(8));
            assert_eq!(&b[..], body);
        }
        if let Ok(r) = TimeSyncReply::decode_body(body) {
            let mut b = [0u8; 16];
            assert_eq!(r.encode_body(&mut b), Ok(16));
            assert_eq!(&b[..], body);
        }
    }
    let _ = TimeSyncReply::decode_body(data);
    let mut sync = TimeSync::<8>::new(TimeSyncConfig::default());
    for chunk in data.chunks_exact(24) {
        let t1 = u64::from_le_bytes(chunk[..8].try_into().expect("8"));
        let t2 = u32::from_le_bytes(chunk[8..12].try_into().expect("4"));
        let t3 = u32::from_le_bytes(chunk[12..16].try_into().expect("4"));
        // Mostly plausible arrival times, so samples are taken.
        let d = u64::from_le_bytes(chunk[16..24].try_into().expect("8"));
        let t4 = if d >> 63 == 0 {
            t1.saturating_add(d % 300_000)
        } else {
            d
        };
        let r = sync.request(t1);
        let reply = TimeSyncReply {
            device_send_us: r.device_send_us,
            host_receive_us: t2,
            host_send_us: t3,
        };
        let _ = sync.on_reply(&reply, t4);
        if let Some(map) = sync.clock_map(t4) {
            let got = map.host_to_device(t2, t4);
            assert!(got.abs_diff(t4) <= 1 << 31 || got == 0);
            let _ = map.device_to_host(t4);
        }
    }
});
