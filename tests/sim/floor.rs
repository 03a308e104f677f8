//! The simulated head's replay floor file (`PROTOCOL.md` §10.4 P4, issue #17 finding 8): a
//! keyed head restarted from the same floor file rejects a word-for-word replay of a session
//! it accepted before the restart (Hello, EStop, Resume, 20 frames).

use fapstream::head::{FileFloor, HeadOptions};
use fapstream::sim::head::{HeadEvent, SimHead, sim_identity};
use fapstream::sim::link::{Payload, Transport};
use fapstream_protocol::device::{Handled, Mode};
use fapstream_protocol::message::{
    AckResult, Body, Command, CommandKind, FapFrame, Header, Hello, MAX_SIGNED_MESSAGE_LEN, Message,
};
use fapstream_protocol::samples;
use fapstream_protocol::signing::{FLOOR_LEASE, FloorStore, Signer, SigningKey};

use super::common::head;

const SESSION: u32 = 0x0600_0001;
/// 2026-06-01 in signature units (a floor value for the file tests).
const NOW: u64 = 36_020_160_000_000;

/// This machine's clock in signature units: the recorded session is signed as a host signs
/// it (a simulated head provisions its key with its own clock less one lease, so a session
/// signed months ago is a replay to it from the start).
fn wall_clock() -> u64 {
    fapstream::link::session::signing_clock()
}

/// The recorded session, signed for the head's identity.
fn recorded(head_id: u8, identity: u64, key: &SigningKey, now: u64) -> Vec<Vec<u8>> {
    let mut signer = Signer::new(key.bound(identity), 0);
    let header = |seq| Header {
        head_id,
        seq,
        timestamp_us: 1_000 * u32::from(seq),
        from_device: false,
    };
    let mut messages = vec![
        Message::new(
            header(0),
            Body::Hello(Hello {
                session: SESSION,
                ..samples::host_hello(50)
            }),
        ),
        Message::new(
            header(0),
            Body::Command(Command::new(CommandKind::EmergencyStop, SESSION)),
        ),
        Message::new(
            header(1),
            Body::Command(Command::new(CommandKind::Resume { stop_id: 0 }, SESSION)),
        ),
    ];
    for seq in 0..20 {
        messages.push(Message::new(
            header(seq),
            Body::FapFrame(FapFrame {
                key_frame: true,
                values: samples::smile(0.5),
            }),
        ));
    }
    messages
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let mut plain = [0u8; MAX_SIGNED_MESSAGE_LEN];
            let n = m.encode(&mut plain).expect("encodes");
            let mut out = [0u8; MAX_SIGNED_MESSAGE_LEN];
            let len = signer
                .sign(&plain[..n], &mut out, now + i as u64)
                .expect("signs");
            out[..len].to_vec()
        })
        .collect()
}

/// Feeds every datagram to `sim`; how many it took (not refused by signature checking).
fn feed(sim: &mut SimHead, datagrams: &[Vec<u8>], start_us: u64) -> usize {
    let mut taken = 0;
    for (i, d) in datagrams.iter().enumerate() {
        let mut events = Vec::new();
        let mut replies = Vec::new();
        let at = start_us + 10_000 * i as u64;
        sim.receive_payload(&Payload::Bytes(d.clone()), at, &mut events, &mut replies);
        for e in events {
            if let HeadEvent::Decoded { handled, .. } = e {
                let refused = match &*handled {
                    Handled::Unauthenticated(_) | Handled::HelloUnauthenticated { .. } => true,
                    Handled::Command { ack, .. } => ack.result == AckResult::Unauthenticated,
                    _ => false,
                };
                taken += usize::from(!refused);
            }
        }
    }
    taken
}

/// A keyed head3 whose floor file is in a temporary directory.
struct Rig {
    _dir: tempfile::TempDir,
    floor: std::path::PathBuf,
    key: SigningKey,
    profile: fapstream::head::Profile,
}

impl Rig {
    fn new() -> Rig {
        let dir = tempfile::tempdir().expect("temp dir");
        Rig {
            floor: dir.path().join("head.floor"),
            _dir: dir,
            key: SigningKey::new(1, &[0x42; 32]),
            profile: head("head3.toml"),
        }
    }

    /// The head (started again: the floor file as the last one left it).
    fn start(&self) -> SimHead {
        let options = HeadOptions {
            key: Some(self.key.clone()),
            time_sync: false,
            floor_file: Some(self.floor.clone()),
            unique_id: None,
        };
        let transport = Transport::Datagram { bitrate: None };
        SimHead::with_options(self.profile.clone(), transport, options).expect("head")
    }
}

#[test]
fn a_restarted_simulated_head_rejects_a_replayed_session() {
    let rig = Rig::new();
    let (key, floor, profile) = (&rig.key, &rig.floor, rig.profile.clone());
    let now = wall_clock();
    let session = recorded(profile.head_id, sim_identity(&profile).unique_id, key, now);
    let mut first = rig.start();
    assert_eq!(
        feed(&mut first, &session, 0),
        session.len(),
        "the live session is taken"
    );
    assert_eq!(first.floor_errors(), 0);
    let stored: u64 = std::fs::read_to_string(floor)
        .expect("the floor file is written")
        .trim()
        .parse()
        .expect("a number");
    assert!(stored > now + session.len() as u64);
    drop(first);
    let mut restarted = rig.start();
    assert_eq!(
        feed(&mut restarted, &session, 0),
        0,
        "nothing of the replay is taken"
    );
    assert_eq!(restarted.device().session(), 0);
    assert_ne!(restarted.mode(), Mode::EmergencyStop);
    assert_eq!(restarted.device().auth().verifier().counters().replayed, 23);
}

#[test]
fn a_head_that_signed_before_hearing_a_host_takes_a_wall_clock_host_after_a_restart() {
    // A keyed head signs its own messages from a counter (no calendar clock). Before its
    // key was provisioned with a floor, a head that heard nobody stored a floor near the
    // 2015 epoch, and after a restart refused every wall-clock host as too far ahead
    // (PROTOCOL.md §10.2 V6).
    let rig = Rig::new();
    let (key, floor, profile) = (&rig.key, &rig.floor, rig.profile.clone());
    let mut alone = rig.start();
    let mut sent = Vec::new();
    alone.advance(2_000_000, &mut sent);
    assert!(!sent.is_empty(), "the head sends of its own");
    for m in &sent {
        alone.encode_reply(m).expect("signs");
    }
    drop(alone);
    let stored: u64 = std::fs::read_to_string(floor)
        .expect("the floor file is written")
        .trim()
        .parse()
        .expect("a number");
    let now = wall_clock();
    assert!(
        stored + 2 * FLOOR_LEASE > now && stored < now + 2 * FLOOR_LEASE,
        "the stored floor {stored} is near the wall clock {now}, not the epoch"
    );
    let session = recorded(profile.head_id, sim_identity(&profile).unique_id, key, now);
    let mut restarted = rig.start();
    assert_eq!(
        feed(&mut restarted, &session, 0),
        session.len(),
        "a host signing from its wall clock is taken after the restart"
    );
}

#[test]
fn a_floor_survives_in_its_file_and_garbage_is_an_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("head.floor");
    let mut store = FileFloor::new(&path);
    assert_eq!(store.load().expect("absent is fine"), None);
    store.store(NOW).expect("stores");
    assert_eq!(FileFloor::new(&path).load().expect("loads"), Some(NOW));
    std::fs::write(&path, "not a number").expect("write");
    let e = FileFloor::new(&path).load().expect_err("garbage");
    assert!(e.to_string().contains("head.floor"), "{e}");
    // A head does not start on a floor file it cannot read.
    let options = HeadOptions {
        key: Some(SigningKey::new(1, &[0x42; 32])),
        time_sync: false,
        floor_file: Some(path),
        unique_id: None,
    };
    let transport = Transport::Datagram { bitrate: None };
    let refused = SimHead::with_options(head("head3.toml"), transport, options);
    assert!(refused.is_err_and(|e| e.to_string().contains("head.floor")));
}
