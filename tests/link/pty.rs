//! A real pseudo-terminal pair for the serial tests: the test holds the master; the link
//! opens the slave by path (or by a symlink that the test re-points, as udev does with
//! `/dev/serial/by-id/...`). A reader thread decodes everything the link writes with the
//! protocol crate's `SerialReceiver`.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender};
use fapstream::protocol::message::Message;
use fapstream::protocol::serial::SerialReceiver;

/// Opens a new pseudo-terminal pair: its master, and the slave's path (`/dev/pts/N`) for
/// the side under test to open.
pub fn open_pair() -> (File, PathBuf) {
    // SAFETY: plain libc calls on a fresh descriptor; errors are checked.
    let fd = unsafe { libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY) };
    assert!(fd >= 0, "posix_openpt: {}", std::io::Error::last_os_error());
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: fd is open; name is as long as we say.
    unsafe {
        assert_eq!(libc::grantpt(fd), 0);
        assert_eq!(libc::unlockpt(fd), 0);
        assert_eq!(libc::ptsname_r(fd, name.as_mut_ptr(), name.len()), 0);
    }
    // SAFETY: ptsname_r wrote a NUL-terminated name.
    let slave = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }
        .to_str()
        .expect("a UTF-8 pty name")
        .into();
    // SAFETY: fd is ours and open.
    (unsafe { File::from_raw_fd(fd) }, slave)
}

/// What one poll of a pty's master saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Polled {
    /// Bytes to read.
    Readable,
    /// An event without bytes (POLLHUP while no slave is open).
    Hangup,
    /// Nothing within the timeout (or an interrupted poll).
    Quiet,
}

/// Waits up to `timeout_ms` for `master` to have bytes.
pub fn poll_in(master: &File, timeout_ms: i32) -> Polled {
    let mut pfd = libc::pollfd {
        fd: master.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd.
    let r = unsafe { libc::poll(&mut pfd, 1, timeout_ms) };
    if r <= 0 {
        Polled::Quiet
    } else if pfd.revents & libc::POLLIN != 0 {
        Polled::Readable
    } else {
        Polled::Hangup
    }
}

/// What the master side read: each decoded message with the time it was complete, and the
/// raw bytes in order.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)]
pub enum PtyRead {
    /// A decoded message and when it was complete (the latency bench reads the time).
    Message(Message, #[allow(dead_code)] Instant),
    /// A frame that did not decode.
    Rejected,
}

/// The master side of a pty, with its reader thread.
pub struct Pty {
    /// The slave's path (`/dev/pts/N`).
    pub slave: PathBuf,
    writer: File,
    stop: Arc<AtomicBool>,
    reader: Option<JoinHandle<Vec<u8>>>,
    /// Decoded messages.
    pub messages: Receiver<PtyRead>,
}

impl Pty {
    /// Opens a new pty pair and starts reading its master.
    pub fn open() -> Pty {
        let (master, slave) = open_pair();
        let writer = master.try_clone().unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, messages) = crossbeam_channel::unbounded();
        let reader = {
            let stop = stop.clone();
            std::thread::spawn(move || read_master(master, stop, tx))
        };
        Pty {
            slave,
            writer,
            stop,
            reader: Some(reader),
            messages,
        }
    }

    /// Writes bytes to the link (as a device would).
    pub fn write(&mut self, bytes: &[u8]) {
        self.writer.write_all(bytes).unwrap();
    }

    /// Closes the master: the slave hangs up, as a USB adapter does when unplugged. Returns
    /// every raw byte the master read.
    pub fn close(mut self) -> Vec<u8> {
        self.stop_reader()
    }

    fn stop_reader(&mut self) -> Vec<u8> {
        self.stop.store(true, Ordering::Relaxed);
        self.reader
            .take()
            .map(|r| r.join().unwrap())
            .unwrap_or_default()
    }
}

impl Drop for Pty {
    fn drop(&mut self) {
        self.stop_reader();
    }
}

fn read_master(mut master: File, stop: Arc<AtomicBool>, tx: Sender<PtyRead>) -> Vec<u8> {
    let mut rx = SerialReceiver::new();
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    while !stop.load(Ordering::Relaxed) {
        match poll_in(&master, 20) {
            Polled::Readable => {}
            Polled::Quiet => continue,
            // No slave open: wait and look again.
            Polled::Hangup => {
                std::thread::sleep(std::time::Duration::from_millis(2));
                continue;
            }
        }
        match master.read(&mut buf) {
            Ok(0) | Err(_) => std::thread::sleep(std::time::Duration::from_millis(2)),
            Ok(n) => {
                raw.extend_from_slice(&buf[..n]);
                let mut data = &buf[..n];
                while !data.is_empty() {
                    let (used, got) = rx.feed(data);
                    data = &data[used..];
                    match got {
                        Some(Ok(m)) => {
                            let _ = tx.send(PtyRead::Message(m, Instant::now()));
                        }
                        Some(Err(_)) => {
                            let _ = tx.send(PtyRead::Rejected);
                        }
                        None if used == 0 => break,
                        None => {}
                    }
                }
            }
        }
    }
    raw
}
