//! The clock thread allocates nothing per tick, even while clips are played, interrupted,
//! faded to neutral, the style is changed (all prepared by the controller's thread) and the
//! operator stops and releases the performer.
//! Counted with this test binary's counting allocator on the clock thread only.

use std::sync::Arc;
use std::time::Duration;

use fapstream::engine::{
    ClipSpec, Controller, FrameSource, OperatorCommand, Performer, PerformerCommand, Pipeline,
    StyleChange,
};
use fapstream::fap::FapValues;

use crate::support::{offline_at, repertoire, test_registry};
use crate::{allocations, count_allocations_here};

/// Forwards to a performer; switches allocation counting on for the clock thread once it
/// is warm (after its first ticks).
struct Counted {
    inner: Performer,
    ticks: u64,
}

impl FrameSource for Counted {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        self.ticks += 1;
        if self.ticks == 5 {
            count_allocations_here(true);
        }
        self.inner.frame(now_ns, out);
        true
    }
    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        self.inner.apply(cmd, now_ns);
    }
    fn is_idle(&self) -> bool {
        self.inner.is_idle()
    }
}

/// The tests here share the binary's allocation counter and time their clocks: one at a
/// time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn the_clock_thread_does_not_allocate_per_tick() {
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let rep = repertoire();
    let performer = Performer::new(rep.stage().unwrap());
    let state = performer.state();
    let (registry, got, release) = test_registry();
    let cfg = offline_at(200.0);
    let source = Counted {
        inner: performer,
        ticks: 0,
    };
    let addresses = vec!["record".to_string(), "stall".to_string()];
    let pipeline = Pipeline::start(Box::new(source), &registry, &addresses, &cfg).unwrap();
    let controller: Controller = Controller::attach(&pipeline, rep, state);
    std::thread::sleep(Duration::from_millis(100));
    let before = allocations();
    controller
        .play(&[ClipSpec::parse("smile:ms=600,hold=200ms").unwrap()])
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    controller
        .play(&[
            ClipSpec::parse("surprise:ms=400,gamma=1.4").unwrap(),
            ClipSpec::parse("anger:ms=300").unwrap(),
        ])
        .unwrap();
    std::thread::sleep(Duration::from_millis(150));
    controller
        .set(
            &StyleChange {
                tau: Some(1.5),
                ..Default::default()
            },
            Duration::from_millis(100),
        )
        .unwrap();
    std::thread::sleep(Duration::from_millis(150));
    controller.neutral(Duration::from_millis(100)).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    controller
        .play(&[ClipSpec::parse("smile:ms=600").unwrap()])
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    controller
        .operator(OperatorCommand::EmergencyStop, Duration::ZERO)
        .unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let fade = Duration::from_millis(100);
    controller
        .operator(OperatorCommand::Neutral { fade }, Duration::ZERO)
        .unwrap();
    std::thread::sleep(Duration::from_millis(50));
    controller
        .operator(OperatorCommand::Resume { fade }, Duration::ZERO)
        .unwrap();
    std::thread::sleep(Duration::from_millis(150));
    let during = allocations() - before;
    let status = controller.status();
    controller.stop();
    drop(release);
    let _ = pipeline.wait();
    assert!(status.clock.ticks > 150, "{:?}", status.clock);
    let performer = status.performer.as_ref().unwrap();
    assert_eq!(
        (performer.operator.as_str(), performer.latched),
        ("running", false)
    );
    assert_eq!(
        during, 0,
        "the clock thread allocated {during} times over {} ticks",
        status.clock.ticks
    );
    assert!(!got.lock().unwrap().is_empty());
    let _ = Arc::strong_count(&crate::support::model());
}

/// Counts allocations on the clock thread from its fifth tick, around any frame source.
struct CountedFeed {
    inner: Box<dyn FrameSource>,
    ticks: u64,
}

impl FrameSource for CountedFeed {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        self.ticks += 1;
        if self.ticks == 5 {
            count_allocations_here(true);
        }
        self.inner.frame(now_ns, out)
    }
}

/// A UDP source's frames reach the clock thread through the hand-over (a triple buffer)
/// without it allocating, while a host streams to the source over a real socket.
#[test]
fn the_clock_thread_takes_a_sources_frames_without_allocating() {
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    use fapstream_protocol::message::{Body, FapFrame, Header, MAX_SIGNED_MESSAGE_LEN, Message};
    let socket = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = {
        let probe = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        probe.local_addr().unwrap().port()
    };
    let opened = fapstream::registry::sources()
        .open(&format!("udp://127.0.0.1:{port}?delay_ms=20"))
        .unwrap();
    let (registry, got, release) = test_registry();
    let cfg = offline_at(200.0);
    let feed = CountedFeed {
        inner: opened.feed,
        ticks: 0,
    };
    let addresses = vec!["record".to_string()];
    let pipeline = Pipeline::start(Box::new(feed), &registry, &addresses, &cfg).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let before = allocations();
    for seq in 1..=60u16 {
        let mut values = FapValues::default();
        values.set(3, i32::from(seq));
        let m = Message::new(
            Header {
                head_id: 255,
                seq,
                timestamp_us: u32::from(seq) * 5_000,
                from_device: false,
            },
            Body::FapFrame(FapFrame {
                key_frame: seq == 1,
                values,
            }),
        );
        let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
        let n = m.encode(&mut buf).unwrap();
        socket.send_to(&buf[..n], ("127.0.0.1", port)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(100));
    let during = allocations() - before;
    let status = pipeline.stop();
    drop(release);
    let source = opened.handle.stop();
    assert_eq!(source.frames, 60, "{source:?}");
    // Bursts on a loaded machine replace frames before the clock looks: counted.
    assert!(source.taken >= 10, "{source:?}");
    assert!(source.taken <= source.handed_over, "{source:?}");
    assert!(status.clock.ticks > 50, "{:?}", status.clock);
    assert_eq!(
        during, 0,
        "the clock thread allocated {during} times over {} ticks",
        status.clock.ticks
    );
    assert!(!got.lock().unwrap().is_empty());
}
