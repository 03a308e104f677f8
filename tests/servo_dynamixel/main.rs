//! The Dynamixel Protocol 2.0 driver against the e-manual's bytes and against an emulated
//! bus on a real pseudo-terminal, through the `fapstream` binary.

mod safety;
mod stream;

#[path = "../cli_support/mod.rs"]
mod cli_support;
#[path = "../link/pty.rs"]
#[allow(dead_code)]
mod pty;

use std::io::Read;
use std::time::{Duration, Instant};

use fapstream::servo::dynamixel::bus::DxlBus;
use fapstream::sim::emulators::dynamixel::packet;

/// A bare pty: the driver's bytes, read from the master, with no servo answering.
fn capture(send: impl FnOnce(&mut DxlBus) + Send + 'static) -> Vec<u8> {
    let (mut master, slave) = pty::open_pair();
    let mut bus = DxlBus::open(slave.as_ref(), 1_000_000, Duration::from_millis(2)).unwrap();
    let t = std::thread::spawn(move || {
        send(&mut bus);
        bus
    });
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut buf = [0u8; 512];
    while Instant::now() < deadline {
        if pty::poll_in(&master, 50) == pty::Polled::Readable {
            match master.read(&mut buf) {
                Ok(n) if n > 0 => got.extend_from_slice(&buf[..n]),
                _ => break,
            }
        } else if t.is_finished() {
            break;
        }
    }
    drop(t.join().unwrap());
    got
}

#[test]
fn ping_is_the_manuals_packet_and_its_crc() {
    // e-manual, Protocol 2.0, Ping example: ID 1.
    let manual = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E];
    let bytes = capture(|bus| {
        // Nothing answers: the ping times out after its bounded wait.
        let started = Instant::now();
        assert!(bus.ping(1).is_err());
        assert!(started.elapsed() < Duration::from_millis(500));
    });
    assert_eq!(bytes, manual, "{bytes:02X?}");
    // The emulator's CRC-16 (written from the manual's update_crc) agrees.
    assert_eq!(packet::crc16(&manual[..8]), 0x4E19);
    assert_eq!(packet::encode(1, 0x01, &[]), manual);
}

#[test]
fn sync_write_and_sync_read_have_the_manuals_layout() {
    use dynamixel2::instructions::SyncWriteData;
    // e-manual Sync Write example: Goal Position (116, 4 bytes) 150 to ID 1, 170 to ID 2.
    let sync_write = [
        0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x11, 0x00, 0x83, 0x74, 0x00, 0x04, 0x00, 0x01, 0x96, 0x00,
        0x00, 0x00, 0x02, 0xAA, 0x00, 0x00, 0x00, 0x82, 0x87,
    ];
    // e-manual Sync Read example: Present Position (132, 4 bytes) of IDs 1 and 2.
    let sync_read = [
        0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x09, 0x00, 0x82, 0x84, 0x00, 0x04, 0x00, 0x01, 0x02, 0xCE,
        0xFA,
    ];
    let bytes = capture(|bus| {
        let data = [
            SyncWriteData {
                motor_id: 1,
                data: 150i32.to_le_bytes(),
            },
            SyncWriteData {
                motor_id: 2,
                data: 170i32.to_le_bytes(),
            },
        ];
        bus.sync_write_u32(116, &data).unwrap();
        let mut out = Vec::new();
        bus.sync_read(&[1, 2], 132, 4, &mut out).unwrap();
        // No servo: both answers missing, each named.
        assert_eq!(out.len(), 2);
        assert!(out.iter().all(|r| r.is_err()));
    });
    assert_eq!(bytes[..sync_write.len()], sync_write, "{bytes:02X?}");
    assert_eq!(bytes[sync_write.len()..], sync_read, "{bytes:02X?}");
    assert_eq!(packet::encode(0xFE, 0x83, &sync_write[8..22]), sync_write);
}

#[test]
fn byte_stuffing_adds_fd_after_ff_ff_fd_and_counts_it_in_length_and_crc() {
    use dynamixel2::instructions::SyncWriteData;
    // A Goal Position whose bytes are FF FF FD 00 (a position no face uses, but the bytes
    // are what matters): the wire carries FF FF FD FD 00.
    let bytes = capture(|bus| {
        let data = [SyncWriteData {
            motor_id: 7,
            data: [0xFF, 0xFF, 0xFD, 0x00],
        }];
        bus.sync_write_u32(116, &data).unwrap();
    });
    let mut expected = vec![0xFF, 0xFF, 0xFD, 0x00, 0xFE, 0x0D, 0x00, 0x83];
    expected.extend([0x74, 0x00, 0x04, 0x00, 0x07, 0xFF, 0xFF, 0xFD, 0xFD, 0x00]);
    let crc = packet::crc16(&expected);
    expected.extend(crc.to_le_bytes());
    assert_eq!(bytes, expected, "{bytes:02X?}");
    // Length 0x0D: instruction, 9 parameters + 1 stuffing byte, CRC.
    let body = &bytes[8..bytes.len() - 2];
    assert_eq!(
        packet::unstuff(body),
        [0x74, 0x00, 0x04, 0x00, 0x07, 0xFF, 0xFF, 0xFD, 0x00]
    );
    assert_eq!(packet::stuff(&packet::unstuff(body)), body);
}
