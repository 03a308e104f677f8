//! Time-sync vectors (`vectors/time-sync.txt`, `PROTOCOL.md` §11): the two bodies, bodies a
//! receiver must reject, single exchanges with their round trip and offset (one across the
//! host clock's wrap), and host-to-device mappings with drift. Generated when
//! `FAPSTREAM_REGEN_VECTORS=1` is set or the file is missing, otherwise compared byte for
//! byte; then every line is checked on its own.

use std::fmt::Write as _;

use fapstream_protocol::time_sync::{
    ClockMap, TimeSync, TimeSyncConfig, TimeSyncReply, TimeSyncRequest,
};

use super::common::{Line, check_or_write};

/// Bytes as the time-sync file writes them: hex without spaces.
fn hex(bytes: &[u8]) -> String {
    super::common::hex(bytes, "")
}

/// (t1, t2, t3, t4) of each exchange vector.
const EXCHANGES: [(&str, u64, u32, u32, u64); 3] = [
    ("worked_example", 1_000_000, 750_300, 750_400, 1_000_900),
    (
        "host_clock_wraps",
        5_000_000_000,
        4_294_967_000,
        1_200,
        5_000_003_100,
    ),
    (
        "host_ahead_of_device",
        20_000,
        3_000_010_000,
        3_000_010_050,
        20_350,
    ),
];

/// (reference, offset, skew ppb, host timestamp, device now) of each mapping vector.
const MAPPINGS: [(&str, u64, u32, i32, u32, u64); 3] = [
    ("no_drift", 1_000_450, 250_100, 0, 2_000_000, 1_001_000),
    (
        "drift_80ppm_10s_later",
        1_000_000,
        4_000_000_000,
        80_000,
        306_066_496,
        11_000_000,
    ),
    (
        "timestamp_just_before_wrap",
        1 << 40,
        100,
        0,
        4_294_966_301,
        (1 << 40) + 5,
    ),
];

fn vectors_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol time sync (PROTOCOL.md §11). Hex without spaces, integers decimal.\n\
         # request: TimeSyncRequest body = t1 (u64 LE, device us).\n\
         # reply: TimeSyncReply body = t1 (u64 LE), t2, t3 (u32 LE, host us).\n\
         # reject: a body the decoder must reject, with the error.\n\
         # exchange: t1 t2 t3 t4 -> rtt = (t4 - t1) - (t3 - t2), offset = device - host mod 2^32,\n\
         #   reference = t1 + (t4 - t1) / 2.\n\
         # map: clock map (reference, offset, skew_ppb); host timestamp at device time now -> device.\n",
    );
    let req = TimeSyncRequest {
        device_send_us: 1_000_000,
    };
    let mut b = [0u8; 16];
    let n = req.encode_body(&mut b).expect("encode");
    writeln!(
        out,
        "request t1={} body={}",
        req.device_send_us,
        hex(&b[..n])
    )
    .expect("write");
    let reply = TimeSyncReply {
        device_send_us: 5_000_000_000,
        host_receive_us: 4_294_967_000,
        host_send_us: 1_200,
    };
    let n = reply.encode_body(&mut b).expect("encode");
    writeln!(
        out,
        "reply t1={} t2={} t3={} body={}",
        reply.device_send_us,
        reply.host_receive_us,
        reply.host_send_us,
        hex(&b[..n])
    )
    .expect("write");
    let mut hold = b;
    hold[12..16].copy_from_slice(&1_000_001u32.to_le_bytes());
    hold[8..12].copy_from_slice(&0u32.to_le_bytes());
    let rejects: [(&str, Vec<u8>, &str); 4] = [
        ("request_7_bytes", vec![0; 7], "BadLength"),
        ("request_9_bytes", vec![0; 9], "BadLength"),
        ("reply_15_bytes", vec![0; 15], "BadLength"),
        (
            "reply_hold_over_1s",
            hold.to_vec(),
            "InvalidField(\"host_send_us\")",
        ),
    ];
    for (name, body, error) in rejects {
        writeln!(out, "reject {name} body={} error={error}", hex(&body)).expect("write");
    }
    for (name, t1, t2, t3, t4) in EXCHANGES {
        let mut sync = TimeSync::<1>::new(TimeSyncConfig::default());
        let r = sync.request(t1);
        let s = sync
            .on_reply(
                &TimeSyncReply {
                    device_send_us: r.device_send_us,
                    host_receive_us: t2,
                    host_send_us: t3,
                },
                t4,
            )
            .expect("sample");
        writeln!(
            out,
            "exchange {name} t1={t1} t2={t2} t3={t3} t4={t4} rtt={} offset={} reference={}",
            s.rtt_us, s.offset_us, s.device_us
        )
        .expect("write");
    }
    for (name, reference, offset, skew, host, now) in MAPPINGS {
        let map = ClockMap {
            reference_device_us: reference,
            offset_us: offset,
            skew_ppb: skew,
            rtt_us: 0,
        };
        writeln!(
            out,
            "map {name} reference={reference} offset={offset} skew_ppb={skew} host={host} now={now} \
             device={}",
            map.host_to_device(host, now)
        )
        .expect("write");
    }
    out
}

#[test]
fn time_sync_vectors() {
    let text = check_or_write("time-sync.txt", &vectors_file());
    let mut checked = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let l = Line::parse(line);
        let name = l.name();
        match l.kind {
            "request" => {
                let r = TimeSyncRequest::decode_body(&l.bytes("body")).expect("decodes");
                assert_eq!(r.device_send_us, l.num::<u64>("t1"));
            }
            "reply" => {
                let r = TimeSyncReply::decode_body(&l.bytes("body")).expect("decodes");
                assert_eq!(
                    (r.device_send_us, r.host_receive_us, r.host_send_us),
                    (l.num("t1"), l.num("t2"), l.num("t3"))
                );
            }
            "reject" => {
                let body = l.bytes("body");
                let err = if name.starts_with("request") {
                    TimeSyncRequest::decode_body(&body)
                        .map(|_| ())
                        .expect_err(name)
                } else {
                    TimeSyncReply::decode_body(&body)
                        .map(|_| ())
                        .expect_err(name)
                };
                assert_eq!(format!("{err:?}"), l.get("error"), "{name}");
            }
            "exchange" => {
                let (t1, t4): (u64, u64) = (l.num("t1"), l.num("t4"));
                let (t2, t3): (u32, u32) = (l.num("t2"), l.num("t3"));
                // Recomputed from the document's formulas, independently of TimeSync.
                let rtt = (t4 - t1) - u64::from(t3.wrapping_sub(t2));
                let offset = (t1 as u32).wrapping_sub(t2).wrapping_add((rtt / 2) as u32);
                assert_eq!(rtt, l.num::<u64>("rtt"), "{name}");
                assert_eq!(offset, l.num::<u32>("offset"), "{name}");
                assert_eq!(t1 + (t4 - t1) / 2, l.num::<u64>("reference"), "{name}");
            }
            "map" => {
                let map = ClockMap {
                    reference_device_us: l.num("reference"),
                    offset_us: l.num("offset"),
                    skew_ppb: l.num("skew_ppb"),
                    rtt_us: 0,
                };
                let got = map.host_to_device(l.num("host"), l.num("now"));
                assert_eq!(got, l.num::<u64>("device"), "{name}");
            }
            k => panic!("line kind {k}"),
        }
        checked += 1;
    }
    assert_eq!(checked, 2 + 4 + EXCHANGES.len() + MAPPINGS.len());
}
