//! CPU cost of signing and verifying (HMAC-SHA256 trailer) a full FapFrame (135 B) and a
//! Command (17 B), of one time-sync reply and estimate (16 samples), and of one playout
//! push + release of FAP values. Run: `cargo bench -p fapstream-protocol --bench auth`.
//! Prints the per-call CPU time first (robust on a loaded machine), then criterion's figures.

#[path = "common/cpu.rs"]
mod cpu;

use std::hint::black_box;

use criterion::{Criterion, criterion_group};
use fapstream_protocol::message::{
    Body, Command, CommandKind, MAX_MESSAGE_LEN, MAX_SIGNED_MESSAGE_LEN, Message,
};
use fapstream_protocol::playout::{PlayoutBuffer, PlayoutConfig};
use fapstream_protocol::signing::{SigningKey, SigningPolicy, Verifier, sign_in_place};
use fapstream_protocol::time_sync::{TimeSync, TimeSyncConfig, TimeSyncReply};
use fapstream_protocol::{FapValues, samples};

const SECRET: [u8; 32] = [0x42; 32];

fn encoded(m: &Message) -> ([u8; MAX_SIGNED_MESSAGE_LEN], usize) {
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf[..MAX_MESSAGE_LEN]).expect("encode");
    (buf, n)
}

fn messages() -> [(&'static str, Message); 2] {
    let full = samples::fap_message(samples::full_frame(), true, 4242);
    let mut command = full.clone();
    command.body = Body::Command(Command::new(
        CommandKind::Resume {
            stop_id: samples::STOP_ID,
        },
        samples::SESSION,
    ));
    [("full frame 135 B", full), ("command 17 B", command)]
}

/// A verifier whose key accepts the timestamp again (verify of one frame, replay window reset).
fn fresh(v: &mut Verifier<2>, key: &SigningKey) {
    v.remove_key(key.id());
    let _ = v.add_key(key.clone(), 0);
}

fn cpu_time_report() {
    let key = SigningKey::new(1, &SECRET);
    let n = 200_000;
    for (name, m) in messages() {
        let (plain, len) = encoded(&m);
        let mut buf = plain;
        let (s, _) = cpu::per_call(n, || {
            buf = plain;
            black_box(sign_in_place(black_box(&mut buf), len, &key, 1).ok());
        });
        let mut signed = plain;
        let total = sign_in_place(&mut signed, len, &key, 1).expect("sign");
        let mut v: Verifier<2> = Verifier::new(SigningPolicy::REQUIRED);
        let (reset, _) = cpu::per_call(n, || fresh(&mut v, &key));
        let (vt, _) = cpu::per_call(n, || {
            fresh(&mut v, &key);
            black_box(v.verify(black_box(&signed[..total])).is_ok());
        });
        eprintln!(
            "{name}: sign {s:.0} ns, verify {:.0} ns (CPU per call, host, release)",
            vt - reset
        );
    }
    let mut sync = TimeSync::<16>::new(TimeSyncConfig::default());
    let mut t = 1_000_000u64;
    let (ts, _) = cpu::per_call(n, || {
        let r = sync.request(t);
        let reply = TimeSyncReply {
            device_send_us: r.device_send_us,
            host_receive_us: t as u32,
            host_send_us: t as u32 + 50,
        };
        black_box(sync.on_reply(&reply, t + 700).ok());
        black_box(sync.clock_map(t + 800));
        t += 1_000_000;
    });
    let map = sync.clock_map(t);
    let mut playout = PlayoutBuffer::<FapValues, 32>::new(PlayoutConfig::default());
    let frame = samples::full_frame();
    let mut seq = 0u16;
    let (p, _) = cpu::per_call(n, || {
        seq = seq.wrapping_add(1);
        black_box(playout.push(seq, 0, frame, t, map.as_ref()));
        black_box(playout.pop_due(t + 10_000_000));
    });
    eprintln!(
        "time sync reply + estimate (16 samples) {ts:.0} ns; playout push + release {p:.0} ns"
    );
}

fn auth(c: &mut Criterion) {
    let key = SigningKey::new(1, &SECRET);
    for (name, m) in messages() {
        let (plain, len) = encoded(&m);
        c.bench_function(&format!("sign {name}"), |b| {
            let mut buf = plain;
            b.iter(|| {
                buf = plain;
                sign_in_place(black_box(&mut buf), len, &key, 1)
            })
        });
        let mut signed = plain;
        let total = sign_in_place(&mut signed, len, &key, 1).expect("sign");
        c.bench_function(&format!("verify {name} (with key reset)"), |b| {
            let mut v: Verifier<2> = Verifier::new(SigningPolicy::REQUIRED);
            b.iter(|| {
                fresh(&mut v, &key);
                v.verify(black_box(&signed[..total])).is_ok()
            })
        });
    }
}

criterion_group!(benches, auth);

fn main() {
    cpu_time_report();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
