//! "No unauthenticated answer ends a retry" (`PROTOCOL.md` §10, issue #17), over a real UDP
//! socket: a keyed host's emergency stop keeps being repeated through unsigned and forged
//! acknowledgements carrying its sequence number and session, and ends only on one signed
//! with the link's key.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use fapstream::link::keyfile;
use fapstream::sink::HeadCommand;
use fapstream_protocol::message::{
    AckResult, Body, CommandAck, Header, MAX_SIGNED_MESSAGE_LEN, Message,
};
use fapstream_protocol::signing::{Signer, SigningKey};
use fapstream_protocol::udp;

use super::common::stream;

/// The next Command the host sends (other messages skipped), with its sender; `None` if
/// none comes within `within`.
fn next_command(rx: &UdpSocket, within: Duration) -> Option<(Message, SocketAddr)> {
    let until = Instant::now() + within;
    let mut buf = [0u8; 512];
    while let Some(left) = until.checked_duration_since(Instant::now()) {
        rx.set_read_timeout(Some(left.max(Duration::from_millis(1))))
            .unwrap();
        let Ok((n, from)) = rx.recv_from(&mut buf) else {
            return None;
        };
        let m = udp::decode_datagram(&buf[..n]).expect("the host's message decodes");
        if matches!(m.body, Body::Command(_)) {
            return Some((m, from));
        }
    }
    None
}

/// A device's acknowledgement of `command`, signed by `signer` when given.
fn ack_bytes(command: &Message, seq: u16, signer: Option<&mut Signer>) -> Vec<u8> {
    let Body::Command(c) = &command.body else {
        panic!("{command:?}")
    };
    let m = Message::new(
        Header {
            head_id: 4,
            seq,
            timestamp_us: 1,
            from_device: true,
        },
        Body::CommandAck(CommandAck {
            code: 2,
            result: AckResult::Accepted,
            mode: 4,
            command_seq: command.header.seq,
            session: c.session,
            watchdog_timeout_ms: 500,
            stop_id: 1,
        }),
    );
    let mut buf = [0u8; MAX_SIGNED_MESSAGE_LEN];
    let n = m.encode(&mut buf).unwrap();
    let n = match signer {
        Some(s) => s
            .sign_in_place(&mut buf, n, fapstream::link::session::signing_clock())
            .unwrap(),
        None => n,
    };
    buf[..n].to_vec()
}

#[test]
fn a_keyed_stop_is_repeated_until_a_verified_acknowledgement() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("head.key");
    let key = keyfile::generate(&path, 2, None).unwrap();
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = rx.local_addr().unwrap().port();
    let (_tx, frames) = crossbeam_channel::bounded(4);
    let handle = fapstream::registry::sinks()
        .spawn(
            &format!(
                "udp://127.0.0.1:{port}?head=4&hb=0&tm=0&keyfile={}",
                path.display()
            ),
            frames,
            stream(50.0),
        )
        .unwrap();
    handle.command(HeadCommand::EmergencyStop).unwrap();
    let (first, host) = next_command(&rx, Duration::from_secs(5)).expect("the stop");
    let mut real = Signer::new(key.signing_key(), 0);
    let mut forger = Signer::new(SigningKey::new(2, &[0x5a; 32]), 0);
    // Attacker-style answers with the right number and session: unsigned, then signed
    // under another key. Neither ends the repeats.
    let unsigned = ack_bytes(&first, 0, None);
    let forged = ack_bytes(&first, 1, Some(&mut forger));
    for (what, bytes) in [("unsigned", &unsigned), ("forged", &forged)] {
        for _ in 0..3 {
            rx.send_to(bytes, host).unwrap();
            let (again, _) = next_command(&rx, Duration::from_secs(2))
                .unwrap_or_else(|| panic!("the stop stopped repeating after a {what} ack"));
            assert_eq!(again.header.seq, first.header.seq, "{what}");
        }
    }
    // Past the ten attempts of any other command: a stop is not given up.
    let mut repeats = 6;
    while repeats < 14 {
        next_command(&rx, Duration::from_secs(2)).expect("the stop keeps repeating");
        repeats += 1;
    }
    let d = handle.device().unwrap();
    assert!(d.auth.unsigned >= 3 && d.auth.bad_tag >= 3, "{d:?}");
    assert_eq!(d.last_ack, None, "no unverified ack is believed: {d:?}");
    // The real device's signed answer ends them.
    rx.send_to(&ack_bytes(&first, 2, Some(&mut real)), host)
        .unwrap();
    assert!(super::common::wait_for(Duration::from_secs(5), || {
        handle.device().is_some_and(|d| d.last_ack.is_some())
    }));
    // (A repeat already on its way may still arrive.)
    let _ = next_command(&rx, Duration::from_millis(50));
    assert!(
        next_command(&rx, Duration::from_millis(400)).is_none(),
        "the stop is still repeated after its verified acknowledgement"
    );
    let stats = handle.shutdown();
    assert_eq!(stats.device.unwrap().commands_unacknowledged, 0);
}
