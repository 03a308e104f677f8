//! CAN link logic against a bus double (this kernel has no PF_CAN): segmentation that the
//! protocol crate's reassembler accepts, backoff on a full transmit queue, bus-off pauses,
//! counting, a lost interface, and the clear errors of a missing interface.

use std::collections::VecDeque;
use std::io;
use std::sync::Arc;
use std::time::{Duration, Instant};

use fapstream::link::can::{CanBus, CanConfig, CanLink, CanRx, ENETDOWN, ENOBUFS, ENODEV};
use fapstream::link::{CanParams, DropReason, Incoming, Link, OutMessage, Sent};
use fapstream::protocol::can::{CanFrame, CanKind, Reassembler, Segmenter};
use fapstream::protocol::message::{Body, FapFrame, Header, Message, Telemetry, TelemetryCounters};
use tokio::sync::Notify;

use super::common::values;

/// A scripted bus: send outcomes are taken from `send_script` (then `Ok`); received items
/// from `rx_script` (then `WouldBlock`).
#[derive(Default, Debug)]
struct MockBus {
    send_script: VecDeque<io::Result<()>>,
    sent: Vec<CanFrame>,
    attempts: usize,
    rx_script: VecDeque<io::Result<CanRx>>,
    wake: Arc<Notify>,
}

impl CanBus for MockBus {
    fn open(_config: &CanConfig) -> io::Result<Self> {
        Err(io::Error::from_raw_os_error(ENODEV))
    }

    fn try_send(&mut self, frame: &CanFrame, _fd: bool) -> io::Result<()> {
        self.attempts += 1;
        let r = self.send_script.pop_front().unwrap_or(Ok(()));
        if r.is_ok() {
            self.sent.push(*frame);
        }
        r
    }

    fn try_recv(&mut self) -> io::Result<CanRx> {
        self.rx_script
            .pop_front()
            .unwrap_or_else(|| Err(io::ErrorKind::WouldBlock.into()))
    }

    async fn readable(&mut self) -> io::Result<()> {
        self.wake.notified().await;
        Ok(())
    }
}

fn link(fd: bool) -> CanLink<MockBus> {
    CanLink::with_bus(
        MockBus::default(),
        &CanConfig {
            iface: "mock0".into(),
            can: CanParams { fd, node: 0 },
        },
    )
}

fn frame_message(seq: u16) -> OutMessage {
    OutMessage::encode(&Message::new(
        Header {
            head_id: 3,
            seq,
            timestamp_us: 7,
            from_device: false,
        },
        Body::FapFrame(FapFrame {
            key_frame: true,
            values: values(u64::from(seq)),
        }),
    ))
    .unwrap()
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .unwrap()
}

fn enobufs() -> io::Result<()> {
    Err(io::Error::from_raw_os_error(ENOBUFS))
}

#[test]
fn transfers_reassemble_classic_and_fd() {
    for (fd, kind) in [(false, CanKind::Classic), (true, CanKind::Fd)] {
        let mut l = link(fd);
        let m = frame_message(5);
        let sent = rt().block_on(l.send(&m)).unwrap();
        let frames = &l.bus().sent;
        assert_eq!(frames.len(), kind.frame_count(m.as_bytes().len()));
        assert_eq!(
            sent,
            Sent::Wire(frames.iter().map(|f| f.data().len()).sum())
        );
        let mut r: Reassembler = Reassembler::new(kind);
        let out: Vec<_> = frames.iter().filter_map(|f| r.push(f, 0)).collect();
        assert_eq!(out.len(), 1);
        let decoded = out.into_iter().next().unwrap().unwrap();
        assert_eq!(decoded, Message::decode(m.as_bytes()).unwrap());
        // The frames equal the protocol crate's own segmentation at the frame priority 3.
        let reference: Vec<_> = Segmenter::new(m.as_bytes(), 3, 0, kind).unwrap().collect();
        assert_eq!(frames, &reference);
    }
}

#[test]
fn a_full_transmit_queue_is_retried_with_backoff() {
    let mut l = link(false);
    l.bus_mut().send_script = [enobufs(), Err(io::ErrorKind::WouldBlock.into()), enobufs()]
        .into_iter()
        .collect();
    let m = frame_message(1);
    let start = Instant::now();
    let sent = rt().block_on(l.send(&m)).unwrap();
    assert!(matches!(sent, Sent::Wire(_)));
    let c = l.counters();
    assert_eq!(c.tx_queue_full, 3);
    assert_eq!(c.transfers_dropped, 0);
    // 200 + 400 + 800 µs of backoff at least.
    assert!(
        start.elapsed() >= Duration::from_micros(1400),
        "{:?}",
        start.elapsed()
    );
    let mut r: Reassembler = Reassembler::new(CanKind::Classic);
    let out: Vec<_> = l.bus().sent.iter().filter_map(|f| r.push(f, 0)).collect();
    assert_eq!(
        out.len(),
        1,
        "the retried frames still make one whole transfer"
    );
}

#[test]
fn a_queue_that_stays_full_drops_the_message_after_the_budget() {
    let mut l = link(false);
    l.bus_mut().send_script = (0..1000).map(|_| enobufs()).collect();
    let start = Instant::now();
    let sent = rt().block_on(l.send(&frame_message(2))).unwrap();
    let took = start.elapsed();
    assert_eq!(sent, Sent::Dropped(DropReason::TxQueueFull));
    assert!(
        took >= Duration::from_millis(10) && took < Duration::from_millis(500),
        "{took:?}"
    );
    let c = l.counters();
    assert_eq!(c.transfers_dropped, 1);
    assert!(c.tx_queue_full >= 4, "{c:?}");
}

#[test]
fn bus_off_pauses_sending_with_growing_backoff() {
    let mut l = link(false);
    let rt = rt();
    l.bus_mut().send_script = [Err(io::Error::from_raw_os_error(ENETDOWN))].into();
    assert_eq!(
        rt.block_on(l.send(&frame_message(1))).unwrap(),
        Sent::Dropped(DropReason::BusOff)
    );
    assert!(l.bus_off());
    let attempts = l.bus().attempts;
    // While paused, nothing touches the bus.
    assert_eq!(
        rt.block_on(l.send(&frame_message(2))).unwrap(),
        Sent::Dropped(DropReason::BusOff)
    );
    assert_eq!(l.bus().attempts, attempts);
    std::thread::sleep(Duration::from_millis(15));
    assert!(matches!(
        rt.block_on(l.send(&frame_message(3))).unwrap(),
        Sent::Wire(_)
    ));
    let c = l.counters();
    assert_eq!((c.bus_off, c.dropped_bus_off), (1, 2), "{c:?}");

    // An error frame reporting bus-off pauses sending too.
    l.bus_mut().rx_script = [Ok(CanRx::BusOff)].into();
    match rt.block_on(l.recv()).unwrap() {
        Incoming::Notice(text) => assert!(text.contains("bus-off"), "{text}"),
        other => panic!("{other:?}"),
    }
    assert!(l.bus_off());
    assert_eq!(l.counters().bus_off, 2);
}

#[test]
fn a_removed_interface_is_a_lost_link() {
    let mut l = link(true);
    l.bus_mut().send_script = [Err(io::Error::from_raw_os_error(ENODEV))].into();
    let err = rt().block_on(l.send(&frame_message(1))).unwrap_err();
    assert!(err.is_lost(), "{err}");
}

#[test]
fn device_transfers_are_reassembled_and_host_frames_ignored() {
    let telemetry = Message::new(
        Header {
            head_id: 3,
            seq: 12,
            timestamp_us: 0,
            from_device: true,
        },
        Body::Telemetry(Telemetry {
            mode: 1,
            last_applied_seq: Some(11),
            stop_id: 1,
            counters: TelemetryCounters::default(),
            channel_count: 2,
            first_channel: 0,
            positions: [0.5f32, -0.25].as_slice().try_into().unwrap(),
        }),
    );
    let mut bytes = [0u8; 300];
    let n = telemetry.encode(&mut bytes).unwrap();
    let mut l = link(false);
    let host = frame_message(4);
    let mut script: VecDeque<io::Result<CanRx>> =
        Segmenter::new(host.as_bytes(), 3, 0, CanKind::Classic)
            .unwrap()
            .map(|f| Ok(CanRx::Frame(f)))
            .collect();
    script.extend(
        Segmenter::new(&bytes[..n], 6, 0, CanKind::Classic)
            .unwrap()
            .map(|f| Ok(CanRx::Frame(f))),
    );
    l.bus_mut().rx_script = script;
    match rt().block_on(l.recv()).unwrap() {
        Incoming::Received(m, raw) => {
            assert_eq!(m, telemetry);
            assert_eq!(raw.as_bytes(), &bytes[..n], "the bytes as received");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_missing_interface_is_a_clear_error() {
    // The real SocketCAN bus: on a kernel without PF_CAN or without the interface, opening
    // fails with an error that names the interface.
    let (_tx, frames) = crossbeam_channel::bounded(1);
    let err = fapstream::registry::sinks()
        .spawn("can://nosuchcan7", frames, super::common::stream(50.0))
        .unwrap_err()
        .to_string();
    assert!(err.contains("nosuchcan7"), "{err}");
    // And through the double, ENODEV at open is NotFound.
    let err = rt()
        .block_on(CanLink::<MockBus>::open(&CanConfig {
            iface: "can9".into(),
            can: CanParams::default(),
        }))
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("CAN interface can9 does not exist"),
        "{err}"
    );
}
