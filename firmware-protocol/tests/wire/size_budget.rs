//! The size bound (a frame with all 66 low-level FAPs takes at most 150 bytes on a serial
//! link, framing included) and the link budget that PROTOCOL.md §8 states.
//!
//! The table is computed here, written to `vectors/link-budget.md` (regenerated with
//! `FAPSTREAM_REGEN_VECTORS=1` or when missing, otherwise checked byte for byte), and must
//! appear verbatim in PROTOCOL.md.

use std::fmt::Write as _;
use std::path::Path;

use fapstream_protocol::FapValues;
use fapstream_protocol::budget::{self, LinkCost};
use fapstream_protocol::message::{MAX_MESSAGE_LEN, Message};
use fapstream_protocol::samples;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};

const BAUD: u32 = 115_200;
const CAN_RATE: u32 = 1_000_000;

fn sizes(values: FapValues) -> (usize, usize) {
    let m = samples::fap_message(values, true, 0x1234);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let message_len = m.encode(&mut buf).expect("encode");
    let mut framed = [0u8; MAX_FRAME_LEN];
    let framed_len = encode_frame(&m, &mut framed).expect("frame");
    (message_len, framed_len)
}

fn row(out: &mut String, link: &str, full: LinkCost, smile: LinkCost) {
    writeln!(
        out,
        "| {link} | {} | {} | {:.0} | {} | {} | {:.0} |",
        full.bytes,
        full.frames,
        full.max_rate_hz.floor(),
        smile.bytes,
        smile.frames,
        smile.max_rate_hz.floor()
    )
    .expect("write to String");
}

fn table() -> String {
    let (full_msg, full_serial) = sizes(samples::full_frame());
    let (smile_msg, smile_serial) = sizes(samples::smile(1.0));
    let mut t = String::new();
    t.push_str(
        "| link | full frame: bytes | frames | max frames/s | smile: bytes | frames | max frames/s |\n",
    );
    t.push_str("|---|---|---|---|---|---|---|\n");
    writeln!(
        t,
        "| UDP datagram (payload) | {full_msg} | 1 | - | {smile_msg} | 1 | - |"
    )
    .expect("write");
    row(
        &mut t,
        "serial 115200 baud, 8N1 (COBS + delimiter)",
        budget::serial(full_serial, BAUD),
        budget::serial(smile_serial, BAUD),
    );
    row(
        &mut t,
        "classic CAN 1 Mbit/s",
        budget::can_classic(full_msg, CAN_RATE),
        budget::can_classic(smile_msg, CAN_RATE),
    );
    row(
        &mut t,
        "CAN FD 1 Mbit/s, data 2 Mbit/s",
        budget::can_fd(full_msg, CAN_RATE, 2_000_000),
        budget::can_fd(smile_msg, CAN_RATE, 2_000_000),
    );
    row(
        &mut t,
        "CAN FD 1 Mbit/s, data 5 Mbit/s",
        budget::can_fd(full_msg, CAN_RATE, 5_000_000),
        budget::can_fd(smile_msg, CAN_RATE, 5_000_000),
    );
    t
}

#[test]
fn full_frame_fits_150_bytes_on_serial() {
    let (message_len, framed_len) = sizes(samples::full_frame());
    eprintln!("full frame: message {message_len} B, serial frame {framed_len} B");
    assert!(
        framed_len <= 150,
        "full frame takes {framed_len} B on serial"
    );
    assert_eq!(
        framed_len,
        message_len + 2,
        "COBS adds 1 byte below 254, plus the delimiter"
    );
    // 60 frames/s with margin at 115200 baud.
    let cost = budget::serial(framed_len, BAUD);
    assert!(cost.max_rate_hz >= 60.0 * 1.2, "{cost:?}");
    let (_, smile_serial) = sizes(samples::smile(1.0));
    assert!(smile_serial < framed_len);
    assert_eq!(samples::smile(1.0).mask.count(), 30);
    assert_eq!(samples::full_frame().mask.count(), 66);
}

#[test]
fn budget_table_matches_vectors_and_protocol_md() {
    let t = table();
    eprintln!("{t}");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let path = dir.join("vectors/link-budget.md");
    let regen = std::env::var_os("FAPSTREAM_REGEN_VECTORS").is_some_and(|v| v == "1");
    if regen || !path.exists() {
        std::fs::write(&path, &t).expect("write vectors/link-budget.md");
    } else {
        let on_disk = std::fs::read_to_string(&path).expect("read vectors/link-budget.md");
        assert_eq!(
            on_disk, t,
            "vectors/link-budget.md is stale (FAPSTREAM_REGEN_VECTORS=1)"
        );
    }
    let spec = std::fs::read_to_string(dir.join("PROTOCOL.md")).expect("read PROTOCOL.md");
    assert!(
        spec.contains(&t),
        "PROTOCOL.md §8 must contain the table:\n{t}"
    );
}

#[test]
fn decoded_sizes_are_what_the_table_says() {
    // Guard against a table computed from frames that do not decode.
    for values in [samples::full_frame(), samples::smile(1.0)] {
        let m = samples::fap_message(values, true, 0x1234);
        let mut buf = [0u8; MAX_MESSAGE_LEN];
        let n = m.encode(&mut buf).expect("encode");
        assert_eq!(Message::decode(&buf[..n]), Ok(m));
    }
}
