//! Every message type round-trips through each link form (UDP datagram, COBS serial frame,
//! classic CAN and CAN FD transfers), and decoders return the documented typed errors.

use fapstream_protocol::can::{CanError, Reassembler};
use fapstream_protocol::can::{CanKind, Segmenter, default_priority};
use fapstream_protocol::message::{
    Body, Command, CommandKind, FapFrameView, MAX_MESSAGE_LEN, Message, MessageType, Packet,
    Telemetry, TelemetryCounters,
};
use fapstream_protocol::samples;
use fapstream_protocol::serial::SerialReceiver;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};
use fapstream_protocol::{Error, FapValues, udp};

fn encode(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("sample encodes");
    assert_eq!(n, m.encoded_len(), "encoded_len of {m:?}");
    buf[..n].to_vec()
}

fn via_can(bytes: &[u8], kind: CanKind, priority: u8) -> Message {
    let mut rx = Reassembler::<4>::new(kind);
    let seg = Segmenter::new(bytes, priority, 0, kind).expect("segmenter");
    let count = seg.frame_count();
    let mut got = None;
    for (i, f) in seg.enumerate() {
        assert!(kind.valid_len(f.data().len()));
        match rx.push(&f, 0) {
            None => assert!(i + 1 < count, "transfer incomplete after the last frame"),
            Some(r) => {
                assert_eq!(i + 1, count, "completed early");
                got = Some(r.expect("transfer decodes"));
            }
        }
    }
    assert_eq!(rx.stats().transfers, 1);
    got.expect("a message")
}

#[test]
fn every_message_round_trips_on_every_link() {
    for (name, m) in samples::messages() {
        let bytes = encode(&m);
        assert_eq!(udp::decode_datagram(&bytes).as_ref(), Ok(&m), "udp {name}");

        let mut framed = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&m, &mut framed).expect("frame");
        assert_eq!(framed[n - 1], 0);
        assert!(!framed[..n - 1].contains(&0), "{name}: COBS leaves no zero");
        let mut rx = SerialReceiver::new();
        let (used, got) = rx.feed(&framed[..n]);
        assert_eq!(used, n);
        assert_eq!(got, Some(Ok(m.clone())), "serial {name}");

        let prio = default_priority(&m.body);
        assert_eq!(
            via_can(&bytes, CanKind::Classic, prio),
            m,
            "classic CAN {name}"
        );
        assert_eq!(via_can(&bytes, CanKind::Fd, prio), m, "CAN FD {name}");
    }
}

#[test]
fn smile_ramp_round_trips_and_view_agrees() {
    for step in 0..=20 {
        let values = samples::smile(step as f32 / 20.0);
        let m = samples::fap_message(values, step % 10 == 0, step);
        let bytes = encode(&m);
        let back = Message::decode(&bytes).expect("decode");
        assert_eq!(back, m);
        let packet = Packet::new_checked(&bytes[..]).expect("packet");
        assert_eq!(packet.verify(), Ok(MessageType::FapFrame));
        let view = FapFrameView::parse(packet.body()).expect("view");
        assert_eq!(view.mask(), values.mask);
        let mut n = 0;
        for (fap, v) in view.values() {
            assert_eq!(values.get(fap), Some(v));
            n += 1;
        }
        assert_eq!(n, 30);
    }
}

fn reseal(bytes: &mut [u8]) {
    let n = bytes.len() - 4;
    let crc = fapstream_protocol::message::crc32c(&bytes[..n]);
    bytes[n..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn typed_errors() {
    let m = samples::fap_message(samples::smile(0.5), false, 9);
    let good = encode(&m);
    assert_eq!(Message::decode(&[]), Err(Error::Truncated));
    assert_eq!(
        Message::decode(&good[..good.len() - 1]),
        Err(Error::Truncated)
    );
    let mut longer = good.clone();
    longer.push(0);
    assert_eq!(Message::decode(&longer), Err(Error::BadLength));
    let mut bad = good.clone();
    bad[20] ^= 0x04;
    assert_eq!(Message::decode(&bad), Err(Error::BadCrc));
    let mut v2 = good.clone();
    v2[0] = 2;
    reseal(&mut v2);
    assert_eq!(Message::decode(&v2), Err(Error::UnsupportedVersion(2)));
    let mut v0 = good.clone();
    v0[0] = 0;
    reseal(&mut v0);
    assert_eq!(Message::decode(&v0), Err(Error::UnsupportedVersion(0)));
    let mut ty = good.clone();
    ty[1] = 0x7E;
    reseal(&mut ty);
    assert_eq!(Message::decode(&ty), Err(Error::UnknownType(0x7E)));
    let mut fl = good.clone();
    fl[2] |= 0x40;
    reseal(&mut fl);
    assert_eq!(Message::decode(&fl), Err(Error::UnsupportedFlags(0x40)));
    // A FapFrame claiming to come from a device.
    let mut dir = good.clone();
    dir[2] |= 0x02;
    reseal(&mut dir);
    assert_eq!(
        Message::decode(&dir),
        Err(Error::InvalidField("flags.from_device"))
    );
    // Key-frame flag on a command.
    let cmd = encode(&samples::command(CommandKind::Resume { stop_id: 1 }, 1));
    let mut kf = cmd.clone();
    kf[2] |= 0x01;
    reseal(&mut kf);
    assert_eq!(Message::decode(&kf), Err(Error::UnsupportedFlags(0x01)));
    let mut code = cmd.clone();
    code[12] = 9;
    reseal(&mut code);
    assert_eq!(
        Message::decode(&code),
        Err(Error::InvalidField("command.code"))
    );
    // Body one byte short of what its type needs, length fields consistent.
    let mut short = cmd.clone();
    short[1] = MessageType::Heartbeat as u8;
    reseal(&mut short);
    assert_eq!(Message::decode(&short), Err(Error::BadLength));
}

#[test]
fn encode_errors() {
    let m = samples::fap_message(samples::full_frame(), true, 1);
    let mut small = [0u8; 40];
    assert_eq!(m.encode(&mut small), Err(Error::BufferTooSmall));
    assert_eq!(m.encode(&mut [0u8; 3]), Err(Error::BufferTooSmall));
    let mut v = FapValues::default();
    v.mask.set(2, true);
    v.expression.select1 = 7;
    let bad = samples::fap_message(v, false, 1);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    assert_eq!(
        bad.encode(&mut buf),
        Err(Error::InvalidField("expression.select1"))
    );
    let mut t = Telemetry {
        mode: 0,
        last_applied_seq: None,
        stop_id: 1,
        counters: TelemetryCounters::default(),
        channel_count: 1,
        first_channel: 0,
        positions: heapless::Vec::new(),
    };
    t.positions.push(f32::NAN).expect("room");
    let tm = Message::new(samples::header(1, true), Body::Telemetry(t));
    assert_eq!(
        tm.encode(&mut buf),
        Err(Error::InvalidField("telemetry.position"))
    );
    // Host-only message sent as a device.
    let wrong = Message::new(
        samples::header(1, true),
        Body::Command(Command::new(CommandKind::GoNeutral, 1)),
    );
    assert_eq!(
        wrong.encode(&mut buf),
        Err(Error::InvalidField("flags.from_device"))
    );
}

#[test]
fn extreme_values_round_trip() {
    let mut v = FapValues::default();
    for fap in 3..=68 {
        v.set(fap, if fap % 2 == 0 { i32::MIN } else { i32::MAX });
    }
    let m = samples::fap_message(v, false, 0);
    let bytes = encode(&m);
    assert_eq!(
        bytes.len(),
        MAX_MESSAGE_LEN - 5,
        "all 66 at 32 bits, no FAP 1/2"
    );
    assert_eq!(Message::decode(&bytes), Ok(m));
    let mut all = v;
    all.mask.set(1, true);
    all.mask.set(2, true);
    let m = samples::fap_message(all, false, 0);
    assert_eq!(encode(&m).len(), MAX_MESSAGE_LEN, "the longest message");
}

#[test]
fn a_later_versions_hello_is_read_and_every_other_message_of_it_rejected() {
    // Hello always travels with header version 1 (PROTOCOL.md §9); a peer speaking up to
    // version 2 says so in `max_version` and may append fields, which a v1 receiver skips.
    let Body::Hello(mut newer) = samples::messages()[1].1.body.clone() else {
        panic!("sample 1 is a Hello");
    };
    newer.max_version = 2;
    let hello = Message::new(samples::header(0, true), Body::Hello(newer));
    let mut b = encode(&hello);
    let body_end = b.len() - 4;
    b.splice(body_end..body_end, [0xAA, 0xBB]);
    let body_len = u16::from_le_bytes([b[10], b[11]]) + 2;
    b[10..12].copy_from_slice(&body_len.to_le_bytes());
    reseal(&mut b);
    assert_eq!(Message::decode(&b).map(|m| m.body), Ok(hello.body.clone()));
    // The same appended bytes on a version-1-only Hello are a length error.
    let Body::Hello(mut v1) = hello.body else {
        unreachable!()
    };
    v1.max_version = 1;
    let mut b1 = encode(&Message::new(samples::header(0, true), Body::Hello(v1)));
    let end = b1.len() - 4;
    b1.splice(end..end, [0xAA, 0xBB]);
    b1[10..12].copy_from_slice(&body_len.to_le_bytes());
    reseal(&mut b1);
    assert_eq!(Message::decode(&b1), Err(Error::BadLength));
    // Every message with header version 2, Hello included, is rejected instead of misread.
    for (_, m) in samples::messages() {
        let mut b = encode(&m);
        b[0] = 2;
        reseal(&mut b);
        assert_eq!(Message::decode(&b), Err(Error::UnsupportedVersion(2)));
    }
}

#[test]
fn can_id_must_match_the_message() {
    let m = samples::fap_message(samples::smile(1.0), true, 33);
    let bytes = encode(&m);
    let mut rx = Reassembler::<4>::new(CanKind::Fd);
    let frames: Vec<_> = Segmenter::new(&bytes, 3, 0, CanKind::Fd)
        .expect("seg")
        .collect();
    let mut last = None;
    for mut f in frames {
        f.id ^= 1 << 10; // another head id
        last = rx.push(&f, 0);
    }
    assert_eq!(last, Some(Err(Error::Can(CanError::IdMismatch))));
    assert_eq!(rx.stats().transfers_dropped, 1);
}
