//! Any bytes into a keyed device (`PROTOCOL.md` §10.3), signed by the fuzzer with the right
//! key for the device's identity (so the logic behind the verifier is reached), for another
//! device of the group, or not at all, at timestamps the input picks (increasing, replayed,
//! far ahead). Checks: nothing panics; positions stay inside their travel; the emergency stop
//! is left only through a signed, accepted Resume; every answer encodes and, unless it is an
//! Unauthenticated CommandAck, verifies at a host for this device with a strictly increasing
//! timestamp; the replay floor never goes down and the floor store follows the lease rule.
#![no_main]

mod common;

use fapstream_protocol::device::{Device, DeviceInfo, Handled, Mode};
use fapstream_protocol::message::{
    AckResult, Body, CommandKind, MAX_SIGNED_MESSAGE_LEN, Message, MessageType,
};
use fapstream_protocol::signing::{
    FLOOR_LEASE, MemoryFloor, SigningKey, SigningPolicy, Verifier, sign,
};
use libfuzzer_sys::fuzz_target;

const SECRET: [u8; 32] = [7; 32];
const IDENTITY: u64 = 0x5a17_0000_0000_00f0;
const START: u64 = 36_020_160_000_000;

fn device(store: &mut MemoryFloor) -> Device<4> {
    let mut info = DeviceInfo::new(3);
    info.identity.unique_id = IDENTITY;
    let mut d = Device::new(common::head(), info);
    d.add_key(SigningKey::new(1, &SECRET), START).expect("room");
    d.load_floor(store).expect("memory");
    d
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut store = MemoryFloor {
        floor: (mode & 4 == 4).then_some(START + 1_000),
        writes: 0,
    };
    let mut d = device(&mut store);
    let host_policy = SigningPolicy::OPTIONAL
        .require(MessageType::Hello as u8)
        .require(MessageType::CommandAck as u8)
        .require(MessageType::Telemetry as u8)
        .require(MessageType::TimeSyncRequest as u8);
    let mut host = Verifier::<1>::new(host_policy);
    host.add_key(SigningKey::new(1, &SECRET).bound(IDENTITY), 0)
        .expect("room");
    let right = SigningKey::new(1, &SECRET).bound(IDENTITY);
    let other = SigningKey::new(1, &SECRET).bound(IDENTITY ^ 1);
    let mut now = 0u64;
    let mut ts = START;
    let mut floor = d.auth().replay_floor();
    // Several messages per input, separated by 0xFE; each chunk's first byte says how to
    // sign it and how far to move the timestamp.
    for chunk in rest.split(|&b| b == 0xFE) {
        let Some((&how, body)) = chunk.split_first() else {
            continue;
        };
        let mut b = body.to_vec();
        // Never from the device (flag 0x02).
        if common::make_consistent(&mut b, 0x02) {
            ts = match how >> 4 {
                0 => ts,                          // a replay of the last timestamp
                1 => ts.saturating_sub(1_000),    // older
                15 => ts.saturating_add(1 << 44), // far ahead (a clock fault)
                k => ts + u64::from(k),           // the normal case
            };
            let key = match how & 3 {
                0 => None,
                1 => Some(&other),
                _ => Some(&right),
            };
            if let Some(key) = key {
                let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
                if let Ok(len) = sign(&b, key, ts.max(1), &mut out) {
                    b = out[..len].to_vec();
                }
            }
        }
        now += 7_000;
        let stopped = d.head().mode() == Mode::EmergencyStop;
        let signed = b.get(2).is_some_and(|f| f & 0x04 != 0);
        let decoded = Message::decode(&b).ok();
        if let Ok(h) = d.receive(&b, now) {
            let released = matches!(&h, Handled::Command { ack, .. }
                if ack.result == AckResult::Accepted
                    && matches!(&decoded, Some(Message { body: Body::Command(c), .. })
                        if matches!(c.kind, CommandKind::Resume { .. })));
            if stopped && d.head().mode() != Mode::EmergencyStop {
                assert!(
                    released && signed,
                    "the stop was left without a signed Resume: {h:?}"
                );
            }
            if let Some(body) = h.reply() {
                let m = d.message(body, now);
                answer(&mut d, &mut host, &m);
            }
        }
        while let Some(m) = d.poll(now) {
            answer(&mut d, &mut host, &m);
        }
        let f = d.auth().replay_floor();
        assert!(f >= floor, "the replay floor went down");
        floor = f;
        let before = store.floor;
        if d.persist_floor(&mut store).expect("memory") {
            assert_eq!(
                store.floor,
                Some(f.saturating_add(FLOOR_LEASE).min((1 << 48) - 1))
            );
            assert!(
                before.is_none_or(|b| b < f),
                "stored before the mark was passed"
            );
        }
        common::assert_in_travel(d.head());
    }
});

/// Encodes what the device sends and checks that the host can verify it.
fn answer(d: &mut Device<4>, host: &mut Verifier<1>, m: &Message) {
    let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = d
        .encode(m, &mut out)
        .expect("what the device sends encodes");
    let refusal = matches!(&m.body, Body::CommandAck(a) if a.result == AckResult::Unauthenticated);
    if !refusal {
        host.verify(&out[..n])
            .expect("a keyed device's message verifies at its host");
    }
}
