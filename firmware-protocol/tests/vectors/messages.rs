//! The message vectors (`PROTOCOL.md` §1-§7): every sample message as a UDP datagram
//! (`messages.txt`), a serial frame (`serial.txt`) and classic CAN and CAN FD transfers
//! (`can-classic.txt`, `can-fd.txt`), COBS examples (`cobs.txt`) and messages every receiver
//! must reject with a named error (`negative.txt`).
//!
//! Format (all files): `#` comment lines describe the next vector; a vector line is
//! `<name> <hex bytes separated by spaces>`; CAN lines are `<name>[<frame>] id=<8 hex digits>
//! data=<hex>`.

use std::fmt::Write as _;

use fapstream_protocol::can::Reassembler;
use fapstream_protocol::can::{CanKind, Segmenter, default_priority};
use fapstream_protocol::message::{Body, Hello, Message, Telemetry};
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};
use fapstream_protocol::serial::{SerialReceiver, cobs};
use fapstream_protocol::{Error, samples};

use super::common::{check_or_write, encode, reseal, sample, unhex};

/// Bytes as the message files write them: hex separated by spaces.
fn hex(bytes: &[u8]) -> String {
    super::common::hex(bytes, " ")
}

fn describe(m: &Message) -> String {
    let h = &m.header;
    let mut s = format!(
        "head_id={} seq={} timestamp_us={} from_device={} ",
        h.head_id, h.seq, h.timestamp_us, h.from_device
    );
    match &m.body {
        Body::FapFrame(f) => {
            write!(s, "FapFrame key_frame={}", f.key_frame).expect("write");
            if f.values.mask.contains(1) {
                write!(s, " viseme={:?}", f.values.viseme).expect("write");
            }
            if f.values.mask.contains(2) {
                write!(s, " expression={:?}", f.values.expression).expect("write");
            }
            s.push_str(" faps:");
            for fap in f.values.mask.iter().filter(|&n| n >= 3) {
                write!(s, " {fap}={}", f.values.values[fap - 1]).expect("write");
            }
        }
        Body::Hello(x) => write!(
            s,
            "Hello min_version={} max_version={} channel_count={} max_rate_hz={} \
             capabilities=0x{:04x} faps_supported=0x{:018x}",
            x.min_version,
            x.max_version,
            x.channel_count,
            x.max_rate_hz,
            x.capabilities,
            x.faps_supported.bits()
        )
        .expect("write"),
        other => write!(s, "{other:?}").expect("write"),
    }
    s
}

fn messages_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol v1: one encoded message per line (= the UDP datagram).\n\
         # header(12) body CRC-32C(4), little-endian; see PROTOCOL.md.\n",
    );
    out.push_str("# crc32c(\"123456789\") = e3069283\n");
    for (name, m) in samples::messages() {
        writeln!(out, "# {}", describe(&m)).expect("write");
        writeln!(out, "{name} {}", hex(&encode(&m))).expect("write");
    }
    out
}

fn serial_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol v1 serial frames: COBS(message) 00, for the messages of messages.txt.\n",
    );
    for (name, m) in samples::messages() {
        let mut framed = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&m, &mut framed).expect("frame");
        writeln!(out, "{name} {}", hex(&framed[..n])).expect("write");
    }
    out
}

fn cobs_file() -> String {
    let mut out =
        String::from("# COBS examples: <name> <input hex> | <encoded hex, no delimiter>\n");
    let run254: Vec<u8> = (1..=254).collect();
    let run255: Vec<u8> = (1..=255).collect();
    let mut zero_then_254 = vec![0u8];
    zero_then_254.extend(1..=254u8);
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty", vec![]),
        ("one_zero", vec![0]),
        ("two_zeros", vec![0, 0]),
        ("mixed", vec![0x11, 0x22, 0x00, 0x33]),
        ("trailing_zero", vec![0x11, 0x00]),
        ("run_254", run254),
        ("run_255", run255),
        ("zero_then_254", zero_then_254),
    ];
    for (name, input) in cases {
        let mut enc = vec![0u8; cobs::max_encoded_len(input.len())];
        let n = cobs::encode(&input, &mut enc).expect("encode");
        writeln!(out, "{name} {} | {}", hex(&input), hex(&enc[..n])).expect("write");
    }
    out
}

fn can_file(kind: CanKind) -> String {
    let mut out = format!(
        "# fapstream-protocol v1 {} transfers of the messages of messages.txt at their default\n\
         # priority. id = priority<<26 | type<<18 | head<<10 | from_device<<9; last data byte\n\
         # = tail (SOT 0x80, EOT 0x40, toggle 0x20, transfer id = seq & 0x1f).\n",
        match kind {
            CanKind::Classic => "classic CAN (8-byte)",
            CanKind::Fd => "CAN FD (64-byte)",
        }
    );
    for (name, m) in samples::messages() {
        let bytes = encode(&m);
        let seg = Segmenter::new(&bytes, default_priority(&m.body), 0, kind).expect("segment");
        for (i, f) in seg.enumerate() {
            writeln!(out, "{name}[{i}] id={:08x} data={}", f.id, hex(f.data())).expect("write");
        }
    }
    out
}

#[test]
fn message_vectors() {
    let text = check_or_write("messages.txt", &messages_file());
    let expected = samples::messages();
    let lines: Vec<_> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(lines.len(), expected.len());
    for (line, (name, m)) in lines.iter().zip(expected.iter()) {
        let (n, h) = line.split_once(' ').expect("name and hex");
        assert_eq!(n, *name);
        assert_eq!(Message::decode(&unhex(h)).as_ref(), Ok(m), "{name}");
    }
}

#[test]
fn serial_vectors() {
    let text = check_or_write("serial.txt", &serial_file());
    for (line, (name, m)) in text.lines().skip(1).zip(samples::messages()) {
        let (_, h) = line.split_once(' ').expect("name and hex");
        let mut rx = SerialReceiver::new();
        let (_, got) = rx.feed(&unhex(h));
        assert_eq!(got, Some(Ok(m)), "{name}");
    }
}

#[test]
fn cobs_vectors() {
    let text = check_or_write("cobs.txt", &cobs_file());
    for line in text.lines().skip(1) {
        let (name, rest) = line.split_once(' ').expect("name");
        let (input, enc) = rest.split_once('|').expect("input | encoded");
        let mut out = vec![0u8; 600];
        let n = cobs::decode(&unhex(enc), &mut out).expect("decode");
        assert_eq!(out[..n], unhex(input)[..], "{name}");
    }
}

fn check_can(kind: CanKind, file: &str) {
    let text = check_or_write(file, &can_file(kind));
    let mut rx = Reassembler::<4>::new(kind);
    let mut got = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let (_, rest) = line.split_once(" id=").expect("id");
        let (id, data) = rest.split_once(" data=").expect("data");
        let id = u32::from_str_radix(id, 16).expect("hex id");
        let f = fapstream_protocol::can::CanFrame::new(id, &unhex(data)).expect("<= 64 bytes");
        if let Some(r) = rx.push(&f, 0) {
            got.push(r.expect("vector transfer decodes"));
        }
    }
    let want: Vec<_> = samples::messages().into_iter().map(|(_, m)| m).collect();
    assert_eq!(got, want);
}

#[test]
fn can_classic_vectors() {
    check_can(CanKind::Classic, "can-classic.txt");
}

#[test]
fn can_fd_vectors() {
    check_can(CanKind::Fd, "can-fd.txt");
}

/// Messages every receiver must reject (PROTOCOL.md §4), each with the error it must report.
fn negatives() -> Vec<(&'static str, Vec<u8>, Error)> {
    let get = |name: &str| encode(&sample(name));
    let frame = get("fap_frame_smile");
    let resume = get("command_resume");
    let mut out = Vec::new();
    let mut add = |name, mut b: Vec<u8>, seal: bool, e: Error| {
        if seal {
            reseal(&mut b);
        }
        out.push((name, b, e));
    };
    add(
        "truncated_header",
        frame[..15].to_vec(),
        false,
        Error::Truncated,
    );
    add(
        "truncated_body",
        frame[..frame.len() - 1].to_vec(),
        false,
        Error::Truncated,
    );
    let mut b = frame.clone();
    b.push(0);
    add("byte_after_crc", b, false, Error::BadLength);
    let mut b = frame.clone();
    b[10..12].copy_from_slice(&286u16.to_le_bytes());
    add("body_len_too_large", b, false, Error::BadLength);
    let mut b = frame.clone();
    b[20] ^= 0x10;
    add("bad_crc", b, false, Error::BadCrc);
    let mut b = frame.clone();
    b[0] = 2;
    add("version_2", b, true, Error::UnsupportedVersion(2));
    let mut b = get("hello_host");
    b[0] = 2;
    add("hello_version_2", b, true, Error::UnsupportedVersion(2));
    let mut b = frame.clone();
    b[0] = 0;
    add("version_0", b, true, Error::UnsupportedVersion(0));
    let mut b = frame.clone();
    b[2] |= 0x08;
    add("reserved_flag", b, true, Error::UnsupportedFlags(0x08));
    let mut b = resume.clone();
    b[1] = 0x05;
    add("unknown_type", b, true, Error::UnknownType(0x05));
    let mut b = frame.clone();
    b[2] |= 0x02;
    add(
        "frame_from_device",
        b,
        true,
        Error::InvalidField("flags.from_device"),
    );
    let mut b = get("telemetry");
    b[3] = 255;
    add("device_head_255", b, true, Error::InvalidField("head_id"));
    let mut b = resume.clone();
    b[2] |= 0x01;
    add(
        "key_frame_on_command",
        b,
        true,
        Error::UnsupportedFlags(0x01),
    );
    let mut b = resume.clone();
    b[12] = 9;
    add("command_code", b, true, Error::InvalidField("command.code"));
    // An argument on a command that takes none (Resume's names the stop, §13.2).
    let mut b = get("command_emergency_stop");
    b[17] = 1;
    add(
        "command_argument",
        b,
        true,
        Error::InvalidField("command.argument"),
    );
    let mut b = resume.clone();
    b[10] = 8;
    b.remove(20);
    add("command_short", b, true, Error::BadLength);
    let mut b = get("hello_host");
    b[12 + 16..12 + 20].copy_from_slice(&[0; 4]);
    add(
        "host_hello_session_0",
        b,
        true,
        Error::InvalidField("hello.session"),
    );
    let mut b = get("hello_device");
    let end = b.len() - 4;
    b.splice(end..end, [0xAA, 0xBB]);
    b[10..12].copy_from_slice(&(Hello::BODY_LEN as u16 + 2).to_le_bytes());
    add("hello_v1_too_long", b, true, Error::BadLength);
    let mut b = frame.clone();
    b[12 + 8] |= 0x10;
    add(
        "mask_bit_68",
        b,
        true,
        Error::InvalidField("fap mask bits 68..71"),
    );
    let mut b = get("command_ack_accepted");
    b[13] = 9;
    add(
        "ack_result",
        b,
        true,
        Error::InvalidField("command_ack.result"),
    );
    let mut b = get("channel_targets");
    b[13] = 0;
    b.truncate(12 + 2 + 4);
    b[10..12].copy_from_slice(&2u16.to_le_bytes());
    add(
        "targets_count_0",
        b,
        true,
        Error::InvalidField("channel_targets.count"),
    );
    let mut b = get("telemetry");
    b[12 + Telemetry::FIXED_LEN - 3] = 3;
    add(
        "telemetry_page_beyond_channels",
        b,
        true,
        Error::InvalidField("telemetry.count"),
    );
    let mut b = resume.clone();
    b[2] |= 0x04;
    add("signed_without_trailer", b, true, Error::Truncated);
    out
}

fn negative_file() -> String {
    let mut out = String::from(
        "# fapstream-protocol v1 messages every receiver MUST reject (PROTOCOL.md §4):\n\
         # <name> error=<error> <hex bytes>\n",
    );
    for (name, b, e) in negatives() {
        writeln!(out, "{name} error={e:?} {}", hex(&b)).expect("write");
    }
    out
}

#[test]
fn negative_vectors_are_rejected_with_the_named_error() {
    check_or_write("negative.txt", &negative_file());
    for (name, b, e) in negatives() {
        assert_eq!(Message::decode(&b), Err(e), "{name}");
        let mut rx = SerialReceiver::new();
        let mut framed = vec![0u8; cobs::max_encoded_len(b.len())];
        let n = cobs::encode(&b, &mut framed).expect("cobs");
        framed.truncate(n);
        framed.push(0);
        assert_eq!(rx.feed(&framed).1, Some(Err(e)), "{name} over serial");
    }
}
