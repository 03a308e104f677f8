//! Emulated servo controllers on real pseudo-terminals, for the servo drivers' tests, their
//! benches and the demo: each serves the master side of a pty on a thread it owns (stopped
//! and joined when it is dropped), and records what the board took for its caller to check.
//! They are written from the vendors' documentation, not from [`crate::servo`]'s drivers, so
//! that a driver and its emulator do not share a misreading.
//!
//! - [`maestro`]: a Pololu Maestro (compact and Pololu protocols, CRC-7, errors, the serial
//!   timeout), from Pololu's Maestro User's Guide.
//! - [`dynamixel`]: a Dynamixel Protocol 2.0 bus of X-series servos (control table, Sync Read
//!   and Write, hardware errors, Bus Watchdog), from ROBOTIS' e-Manual.
//!
//! Unix only (pseudo-terminals). Depends on `serialport` and the standard library only.

pub mod dynamixel;
pub mod maestro;

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

use serialport::{SerialPort, TTYPort};

/// A new pseudo-terminal pair for an emulator: the master it serves (a read waits up to
/// `wait` for bytes), the slave (kept open by the emulator, so that a driver opening and
/// closing it never hangs the master up) and the slave's path, for the driver to open.
fn open_pty(wait: Duration) -> io::Result<(TTYPort, TTYPort, String)> {
    let (mut master, slave) = TTYPort::pair()?;
    master.set_timeout(wait)?;
    let path = slave.name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::NotFound,
            "the pseudo-terminal's slave has no path",
        )
    })?;
    Ok((master, slave, path))
}

/// Locks a board's state; a lock poisoned by a panicking holder still gives the state (it
/// is plain data, always whole between two statements).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// An emulator's serving thread and the state it shares with its caller: the thread serves
/// the pty's master until stopped ([`Served::finish`], or dropping it), and is joined then;
/// the pty's slave stays open meanwhile.
struct Served<T: Default + Send + 'static> {
    state: Arc<Mutex<T>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    _slave: TTYPort,
}

impl<T: Default + Send + 'static> Served<T> {
    /// Starts the thread `name` running `serve` on `state` until the flag it is given is set.
    fn spawn(
        name: &str,
        state: T,
        slave: TTYPort,
        serve: impl FnOnce(Arc<Mutex<T>>, Arc<AtomicBool>) + Send + 'static,
    ) -> io::Result<Served<T>> {
        let state = Arc::new(Mutex::new(state));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (state, stop) = (state.clone(), stop.clone());
            std::thread::Builder::new()
                .name(name.into())
                .spawn(move || serve(state, stop))?
        };
        Ok(Served {
            state,
            stop,
            thread: Some(thread),
            _slave: slave,
        })
    }

    /// The state, locked.
    fn state(&self) -> MutexGuard<'_, T> {
        lock(&self.state)
    }

    /// Stops the thread (joined) and returns the state it left.
    fn finish(mut self) -> T {
        self.halt();
        std::mem::take(&mut *lock(&self.state))
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl<T: Default + Send + 'static> Drop for Served<T> {
    /// Stops the thread and waits for it.
    fn drop(&mut self) {
        self.halt();
    }
}
