//! CAN on a real Linux vcan bus. This kernel has no PF_CAN, so the host test boots the
//! throw-away VM of `../shared/reference/can-vm.md` (`../shared/tools/run-can-vm.sh`) and
//! runs this same test binary inside it, where [`guest_streams_over_vcan`] streams FAP frames
//! through `can://vcan0` (classic, then FD) while a SocketCAN receiver reassembles every
//! transfer with the protocol crate's `Reassembler`, candump (can-utils) logs the bus, and a
//! device reply travels back.
//!
//! When the VM cannot start (no script, no qemu obtainable, timeout) the host test prints
//! `SKIPPED: <reason>` and passes; `FAPSTREAM_REQUIRE_VCAN=1` makes that a failure. The VM's
//! one-time setup (Debian packages through apt) is cached in `CANVM_CACHE`, by default
//! `target/canvm-cache`.

use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fapstream::protocol::can::{CanFrame, CanKind, Reassembler, Segmenter};
use fapstream::protocol::message::{Body, Header, Message};

use super::common::{fap_frame, pace_one_by_one, stream, values, wait_for};

use crate::can_vm::{self, GUEST_ENV};

const GUEST_TEST: &str = "vcan::guest_streams_over_vcan";
const OK_LINE: &str = "VCAN-GUEST-OK";

#[test]
fn streams_over_a_real_vcan_bus_in_a_vm() {
    let Some(script) = can_vm::script() else {
        return;
    };
    can_vm::run_in_vm(
        &script,
        &can_vm::GuestRun {
            test: GUEST_TEST,
            ok_line: OK_LINE,
            report: "vcan: ",
            what: "the vcan test",
            files: Vec::new(),
            env: Vec::new(),
        },
    );
}

/// Parses one `candump -L` line: `(time) iface ID#DATA` or `ID##FDATA` (FD, one flags
/// nibble first).
fn parse_candump(line: &str) -> Option<CanFrame> {
    let frame = line.split_whitespace().nth(2)?;
    let (id, rest) = frame.split_once('#')?;
    if id.len() != 8 {
        return None; // a standard identifier (the readiness probe)
    }
    let data = match rest.strip_prefix('#') {
        Some(fd) => fd.get(1..)?,
        None => rest,
    };
    let bytes: Option<Vec<u8>> = (0..data.len() / 2)
        .map(|i| u8::from_str_radix(data.get(2 * i..2 * i + 2)?, 16).ok())
        .collect();
    CanFrame::new(u32::from_str_radix(id, 16).ok()?, &bytes?)
}

/// One run on vcan0: classic or FD.
fn run_on_vcan(fd: bool) {
    use socketcan::{CanAnyFrame, CanFdSocket, EmbeddedFrame, Frame, Socket};

    let kind = if fd { CanKind::Fd } else { CanKind::Classic };
    // A 4 MiB socket buffer (as root candump forces it): on a busy TCG guest candump reads in
    // bursts, and the default buffer overflowed (607 of 717 frames logged in one CI-like run).
    let mut candump = Command::new("candump")
        .args(["-r", "4194304", "-L", "vcan0"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("candump in the guest's PATH");
    let dump_lines = {
        let out = candump.stdout.take().unwrap();
        let (tx, rx) = crossbeam_channel::unbounded::<String>();
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        rx
    };
    // candump is listening once it logs a probe frame (standard id 0x123).
    let probe = CanFdSocket::open("vcan0").expect("vcan0");
    let probe_frame =
        socketcan::CanFrame::new(socketcan::StandardId::new(0x123).unwrap(), &[1]).unwrap();
    let ready = (0..100).any(|_| {
        probe.write_frame(&probe_frame).unwrap();
        dump_lines.recv_timeout(Duration::from_millis(50)).is_ok()
    });
    assert!(ready, "candump never logged the probe frame");
    while dump_lines.recv_timeout(Duration::from_millis(50)).is_ok() {}

    // The independent receiver: a raw socket that sees every frame on the bus.
    let sock = CanFdSocket::open("vcan0").expect("vcan0");
    sock.set_read_timeout(Duration::from_millis(50)).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let receiver = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut reassembler: Reassembler = Reassembler::new(kind);
            let started = std::time::Instant::now();
            let mut frames = Vec::new();
            let mut messages = Vec::new();
            let mut answered = false;
            while !stop.load(Ordering::Relaxed) {
                let f = match sock.read_frame() {
                    Ok(CanAnyFrame::Normal(f)) if f.is_extended() => {
                        CanFrame::new(f.raw_id(), f.data())
                    }
                    Ok(CanAnyFrame::Fd(f)) if f.is_extended() => {
                        CanFrame::new(f.raw_id(), f.data())
                    }
                    _ => continue,
                };
                let Some(f) = f else { continue };
                frames.push(f);
                if let Some(r) = reassembler.push(&f, started.elapsed().as_micros() as u64) {
                    let m: Message = r.expect("every transfer on the bus reassembles");
                    if matches!(m.body, Body::Hello(_)) && !answered {
                        answered = true;
                        send_telemetry(&sock, kind);
                    }
                    messages.push(m);
                }
            }
            (frames, messages, reassembler.stats())
        })
    };

    let s = stream(500.0);
    let (tx, rx) = crossbeam_channel::bounded(16);
    let address = format!("can://vcan0?hb=0&head=3{}", if fd { "&fd=1" } else { "" });
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, s.clone())
        .unwrap();
    const N: u64 = 100;
    // One at a time: the emulated guest stalls the worker for several periods; this test
    // wants every frame on the bus, not a backlog.
    pace_one_by_one(&tx, 0..N, Duration::from_millis(5), &s, &handle);
    assert!(
        wait_for(Duration::from_secs(5), || handle
            .device()
            .is_some_and(|d| d.telemetry.is_some())),
        "the device's telemetry came back over vcan0: {:?}",
        handle.stats()
    );
    let stats = handle.shutdown();
    std::thread::sleep(Duration::from_millis(200));
    stop.store(true, Ordering::Relaxed);
    let (frames, messages, rx_stats) = receiver.join().unwrap();
    // SAFETY: signalling our own child.
    unsafe { libc::kill(candump.id() as i32, libc::SIGTERM) };
    let _ = candump.wait();
    let dump: Vec<String> = dump_lines.iter().collect();

    assert_eq!((stats.frames_in, stats.sent), (N, N), "{stats:?}");
    assert_eq!(stats.dropped_at_sender, 0, "{stats:?}");
    let fap: Vec<_> = messages.iter().filter_map(fap_frame).collect();
    assert_eq!(
        fap.len() as u64,
        N + 2,
        "N frames and the two neutral frames"
    );
    for (i, f) in fap.iter().take(N as usize).enumerate() {
        assert_eq!(f.values, values(i as u64), "frame {i}");
    }
    assert!(fap[0].key_frame);
    assert_eq!(rx_stats.frames_dropped, 0);
    assert_eq!(rx_stats.transfers_dropped, 0);

    // candump saw the same frames (its log also has the device's telemetry frames).
    let dumped: Vec<CanFrame> = dump.iter().filter_map(|l| parse_candump(l)).collect();
    let host: Vec<CanFrame> = dumped
        .iter()
        .copied()
        .filter(|f| f.id & (1 << 9) == 0)
        .collect();
    // candump is a separate reader on a TCG guest shared with everything else: if its
    // socket queue overflowed, it logged fewer frames. What it logged must be the bus's
    // frames in order (a subsequence of the receiver's), and nearly all of them.
    let mut it = frames.iter();
    let in_order = host.iter().all(|h| it.any(|f| f == h));
    assert!(
        in_order,
        "candump logged frames the receiver did not see, or out of order"
    );
    assert!(
        host.len() * 10 >= frames.len() * 9,
        "candump logged {} of {} frames",
        host.len(),
        frames.len()
    );
    let complete = host.len() == frames.len();
    let mut r: Reassembler = Reassembler::new(kind);
    let from_dump = host.iter().filter_map(|f| r.push(f, 0)).count();
    if complete {
        assert_eq!(from_dump, messages.len());
    }
    println!(
        "vcan: {} {} FAP frames in {} CAN frames ({} bytes); candump logged {} lines; telemetry returned",
        if fd { "CAN FD" } else { "classic CAN" },
        fap.len(),
        frames.len(),
        stats.bytes,
        dump.len()
    );
}

/// The device side: a Telemetry transfer on the bus.
fn send_telemetry(sock: &socketcan::CanFdSocket, kind: CanKind) {
    use socketcan::id::FdFlags;
    use socketcan::{CanFdFrame, EmbeddedFrame, ExtendedId, Socket};
    let m = Message::new(
        Header {
            head_id: 3,
            seq: 0,
            timestamp_us: 0,
            from_device: true,
        },
        super::common::telemetry(1),
    );
    let mut buf = [0u8; 300];
    let n = m.encode(&mut buf).unwrap();
    for f in Segmenter::new(&buf[..n], 6, 0, kind).unwrap() {
        let id = ExtendedId::new(f.id).unwrap();
        match kind {
            CanKind::Classic => sock
                .write_frame(&socketcan::CanFrame::new(id, f.data()).unwrap())
                .unwrap(),
            CanKind::Fd => sock
                .write_frame(&CanFdFrame::with_flags(id, f.data(), FdFlags::BRS).unwrap())
                .unwrap(),
        }
    }
}

/// The guest half: runs inside the VM only.
#[test]
#[ignore = "runs inside the CAN VM, started by streams_over_a_real_vcan_bus_in_a_vm"]
fn guest_streams_over_vcan() {
    if std::env::var_os(GUEST_ENV).is_none() {
        println!("SKIPPED: only inside the CAN VM ({GUEST_ENV} unset)");
        return;
    }
    run_on_vcan(false);
    run_on_vcan(true);
    println!("{OK_LINE}");
}
