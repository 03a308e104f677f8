//! Link faults: the serial receiver resynchronises after garbage, a lost byte or a lost
//! delimiter and counts what it threw away; the CAN reassembler drops and counts bad
//! transfers (lost, repeated or reordered frames, interleaving beyond its slots) and
//! still reassembles interleaved transfers of different identifiers.

use fapstream_protocol::can::{CanError, CanFrame, Reassembler};
use fapstream_protocol::can::{CanKind, Segmenter, TAIL_TOGGLE};
use fapstream_protocol::message::{CommandKind, MAX_MESSAGE_LEN, Message};
use fapstream_protocol::serial::SerialReceiver;
use fapstream_protocol::serial::{MAX_FRAME_LEN, encode_frame};
use fapstream_protocol::{Error, samples};

fn framed(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(m, &mut buf).expect("frame");
    buf[..n].to_vec()
}

fn run(rx: &mut SerialReceiver, stream: &[u8]) -> (Vec<Message>, Vec<Error>) {
    let (mut ok, mut bad) = (Vec::new(), Vec::new());
    let mut rest = stream;
    while !rest.is_empty() {
        let (used, got) = rx.feed(rest);
        match got {
            Some(Ok(m)) => ok.push(m),
            Some(Err(e)) => bad.push(e),
            None => {}
        }
        rest = &rest[used..];
    }
    (ok, bad)
}

fn frame_msgs(n: u16) -> Vec<Message> {
    (0..n)
        .map(|i| samples::fap_message(samples::smile(f32::from(i) / 10.0), false, i))
        .collect()
}

#[test]
fn serial_resyncs_after_garbage() {
    let msgs = frame_msgs(3);
    let garbage = [0x37u8, 0x99, 0x01, 0xFE, 0x42];
    let mut stream = garbage.to_vec();
    for m in &msgs {
        stream.extend(framed(m));
    }
    let mut rx = SerialReceiver::new();
    let (ok, bad) = run(&mut rx, &stream);
    // The first frame is lost with the garbage in front of it (no delimiter between them).
    assert_eq!(ok, msgs[1..]);
    assert_eq!(
        bad.len(),
        1,
        "the garbage merges with the first frame: {bad:?}"
    );
    let s = rx.stats();
    assert_eq!((s.messages, s.frames_discarded), (2, 1));
    assert_eq!(
        s.bytes_discarded as usize,
        garbage.len() + framed(&msgs[0]).len() - 1
    );
    // Garbage alone (sender sends a leading delimiter) costs only the garbage.
    let mut rx = SerialReceiver::new();
    let mut stream = garbage.to_vec();
    stream.push(0);
    for m in &msgs {
        stream.extend(framed(m));
    }
    let (ok, bad) = run(&mut rx, &stream);
    assert_eq!(ok, msgs);
    assert_eq!(bad.len(), 1);
    assert_eq!(rx.stats().bytes_discarded, garbage.len() as u32);
    assert_eq!(rx.stats().frames_discarded, 1);
}

#[test]
fn serial_lost_byte_costs_one_frame() {
    let msgs = frame_msgs(4);
    let mut stream = Vec::new();
    let mut lost_frame_len = 0;
    for (i, m) in msgs.iter().enumerate() {
        let mut f = framed(m);
        if i == 1 {
            f.remove(f.len() / 2);
            lost_frame_len = f.len() - 1;
        }
        stream.extend(f);
    }
    let mut rx = SerialReceiver::new();
    let (ok, bad) = run(&mut rx, &stream);
    assert_eq!(ok, [msgs[0].clone(), msgs[2].clone(), msgs[3].clone()]);
    assert_eq!(bad.len(), 1);
    let s = rx.stats();
    assert_eq!((s.messages, s.frames_discarded), (3, 1));
    assert_eq!(s.bytes_discarded as usize, lost_frame_len);
}

#[test]
fn serial_lost_delimiter_costs_two_frames() {
    let msgs = frame_msgs(4);
    let mut stream = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        let mut f = framed(m);
        if i == 1 {
            f.pop();
        }
        stream.extend(f);
    }
    let mut rx = SerialReceiver::new();
    let (ok, _) = run(&mut rx, &stream);
    assert_eq!(ok, [msgs[0].clone(), msgs[3].clone()]);
    assert_eq!(rx.stats().frames_discarded, 1, "the merged frame");
}

#[test]
fn serial_overlong_frame_is_skipped() {
    let mut stream = vec![0x55u8; MAX_MESSAGE_LEN * 3];
    stream.push(0);
    let m = frame_msgs(1).remove(0);
    stream.extend(framed(&m));
    let mut rx = SerialReceiver::new();
    let (ok, bad) = run(&mut rx, &stream);
    assert_eq!(ok, [m]);
    assert_eq!(bad, [Error::FrameTooLong]);
    assert_eq!(rx.stats().bytes_discarded as usize, MAX_MESSAGE_LEN * 3);
    assert_eq!(rx.stats().framing_errors, 1);
}

#[test]
fn serial_counts_crc_errors() {
    let m = frame_msgs(1).remove(0);
    let mut f = framed(&m);
    f[20] ^= 0x10;
    let mut rx = SerialReceiver::new();
    let (ok, bad) = run(&mut rx, &f);
    assert!(ok.is_empty());
    assert_eq!(bad, [Error::BadCrc]);
    assert_eq!(rx.stats().crc_errors, 1);
}

fn full_msgs(n: u16) -> Vec<Message> {
    (0..n)
        .map(|i| {
            let mut v = samples::full_frame();
            v.set(3, i32::from(i));
            samples::fap_message(v, true, i)
        })
        .collect()
}

fn frames_of(m: &Message, kind: CanKind) -> Vec<CanFrame> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encode");
    Segmenter::new(&buf[..n], 3, 0, kind)
        .expect("seg")
        .collect()
}

fn push_all(rx: &mut Reassembler<4>, frames: &[CanFrame]) -> (Vec<Message>, Vec<Error>) {
    let (mut ok, mut bad) = (Vec::new(), Vec::new());
    for f in frames {
        match rx.push(f, 0) {
            Some(Ok(m)) => ok.push(m),
            Some(Err(e)) => bad.push(e),
            None => {}
        }
    }
    (ok, bad)
}

#[test]
fn can_lost_repeated_and_reordered_frames_are_dropped() {
    let msgs = full_msgs(3);
    for kind in [CanKind::Classic, CanKind::Fd] {
        let f0 = frames_of(&msgs[0], kind);
        let f1 = frames_of(&msgs[1], kind);
        let f2 = frames_of(&msgs[2], kind);
        let mut rx = Reassembler::<4>::new(kind);
        // Lost middle frame of transfer 0: toggle breaks.
        let mut lost = f0.clone();
        lost.remove(1);
        let (ok, bad) = push_all(&mut rx, &lost);
        assert!(ok.is_empty(), "{kind:?}");
        assert_eq!(bad[0], Error::Can(CanError::BadToggle), "{kind:?}");
        // Repeated middle frame of transfer 1: toggle breaks, the rest has no start.
        let mut rep = f1.clone();
        rep.insert(2, f1[1]);
        let (ok, bad) = push_all(&mut rx, &rep);
        assert!(ok.is_empty(), "{kind:?}");
        assert_eq!(bad[0], Error::Can(CanError::BadToggle), "{kind:?}");
        assert_eq!(bad[1], Error::Can(CanError::NoStart), "{kind:?}");
        // A repeated start frame restarts the transfer: the message still arrives once.
        let mut rep = f1.clone();
        rep.insert(1, f1[0]);
        let (ok, _) = push_all(&mut rx, &rep);
        assert_eq!(ok, [msgs[1].clone()], "{kind:?}");
        // Transfer 2 intact afterwards.
        let (ok, bad) = push_all(&mut rx, &f2);
        assert_eq!(ok, [msgs[2].clone()], "{kind:?}");
        assert!(bad.is_empty());
        let s = rx.stats();
        assert_eq!(s.transfers, 2);
        assert_eq!(s.transfers_dropped, 3, "{kind:?} {s:?}");
    }
}

#[test]
fn can_interleaved_transfers_reassemble() {
    let frame = samples::fap_message(samples::smile(1.0), true, 10);
    let stop = samples::command(CommandKind::EmergencyStop, 11);
    let a = frames_of(&frame, CanKind::Classic);
    let b = frames_of(&stop, CanKind::Classic);
    assert!(a.len() > 3 && b.len() > 1);
    let mut mixed = Vec::new();
    mixed.extend_from_slice(&a[..3]);
    mixed.extend_from_slice(&b);
    mixed.extend_from_slice(&a[3..]);
    let mut rx = Reassembler::<4>::new(CanKind::Classic);
    let (ok, bad) = push_all(&mut rx, &mixed);
    assert!(bad.is_empty(), "{bad:?}");
    assert_eq!(ok, [stop, frame]);
}

#[test]
fn can_stray_and_malformed_frames_are_counted() {
    let m = full_msgs(1).remove(0);
    let f = frames_of(&m, CanKind::Fd);
    let mut rx = Reassembler::<4>::new(CanKind::Fd);
    assert_eq!(rx.push(&f[1], 0), Some(Err(Error::Can(CanError::NoStart))));
    let empty = CanFrame::new(f[0].id, &[]).expect("frame");
    assert_eq!(rx.push(&empty, 0), Some(Err(Error::Can(CanError::Empty))));
    let odd = CanFrame::new(f[0].id, &[0; 9]).expect("frame");
    assert_eq!(
        rx.push(&odd, 0),
        Some(Err(Error::Can(CanError::BadFrameLength)))
    );
    let mut toggled = f[0];
    let last = toggled.data().len() - 1;
    toggled.data_mut()[last] ^= TAIL_TOGGLE;
    assert_eq!(
        rx.push(&toggled, 0),
        Some(Err(Error::Can(CanError::BadToggle)))
    );
    assert_eq!(rx.stats().frames_dropped, 4);
    let (ok, _) = push_all(&mut rx, &f);
    assert_eq!(ok, [m]);
}

#[test]
fn can_slots_evict_the_oldest() {
    let mut rx = Reassembler::<4>::new(CanKind::Classic);
    // Five transfers to five heads, each left after its first frame.
    let mut firsts = Vec::new();
    for head in 0..5u8 {
        let mut m = frame_msgs(1).remove(0);
        m.header.head_id = head;
        firsts.push(frames_of(&m, CanKind::Classic));
    }
    for f in &firsts {
        assert_eq!(rx.push(&f[0], 0), None);
    }
    assert_eq!(rx.in_progress(), 4);
    assert_eq!(rx.stats().transfers_dropped, 1, "head 0 evicted");
    let (ok, bad) = push_all(&mut rx, &firsts[0][1..]);
    assert!(ok.is_empty());
    assert_eq!(bad[0], Error::Can(CanError::NoStart));
    let (ok, _) = push_all(&mut rx, &firsts[4][1..]);
    assert_eq!(ok.len(), 1);
}

#[test]
fn can_transfer_times_out() {
    let m = samples::fap_message(samples::smile(1.0), true, 40);
    let f = frames_of(&m, CanKind::Classic);
    let mut rx = Reassembler::<4>::new(CanKind::Classic);
    for (i, frame) in f[..f.len() - 1].iter().enumerate() {
        assert_eq!(rx.push(frame, i as u64 * 1_000), None);
    }
    // The last frame comes after the transfer timeout: the transfer is gone.
    let late = fapstream_protocol::can::TRANSFER_TIMEOUT_US + 100_000;
    assert_eq!(
        rx.push(&f[f.len() - 1], late),
        Some(Err(Error::Can(CanError::NoStart)))
    );
    assert_eq!(rx.stats().timeouts, 1);
    assert_eq!(rx.in_progress(), 0);
}

#[test]
fn an_fd_receiver_takes_classic_segmentation() {
    // Before Hello negotiated FD, senders segment for classic CAN (PROTOCOL.md §7.2).
    let m = samples::fap_message(samples::smile(1.0), true, 41);
    let (ok, bad) = push_all(
        &mut Reassembler::<4>::new(CanKind::Fd),
        &frames_of(&m, CanKind::Classic),
    );
    assert_eq!((ok, bad), (vec![m], vec![]));
}

#[test]
fn two_hosts_on_one_bus_have_distinct_identifiers() {
    let m = samples::fap_message(samples::smile(1.0), true, 42);
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("encode");
    let a: Vec<_> = Segmenter::new(&buf[..n], 3, 1, CanKind::Classic)
        .expect("seg")
        .collect();
    let b: Vec<_> = Segmenter::new(&buf[..n], 3, 2, CanKind::Classic)
        .expect("seg")
        .collect();
    assert_ne!(a[0].id, b[0].id);
    // Interleaved frame by frame, both transfers complete.
    let mixed: Vec<_> = a.iter().zip(&b).flat_map(|(x, y)| [*x, *y]).collect();
    let (ok, bad) = push_all(&mut Reassembler::<4>::new(CanKind::Classic), &mixed);
    assert_eq!((ok.len(), bad.len()), (2, 0));
}
