//! Per-sink statistics: [`StatsRecorder`] (atomic counters a worker updates, of which any
//! thread takes a [`SinkStatus`] snapshot cheaply).

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use super::device::DeviceReport;
use super::status::{ChannelStatus, OwnFigures, SinkFigures, SinkStatus};

#[derive(Debug, Default)]
struct Shared {
    frames_in: AtomicU64,
    sent: AtomicU64,
    key_frames: AtomicU64,
    dropped: AtomicU64,
    errors: AtomicU64,
    reconnects: AtomicU64,
    bytes: AtomicU64,
    messages: AtomicU64,
    connected: AtomicBool,
    running: AtomicBool,
    last_error: Mutex<Option<String>>,
    device: Mutex<Option<DeviceReport>>,
    own: Mutex<Option<OwnFigures>>,
}

/// The counters of one sink, shared between its worker (which updates them) and its handle
/// (which reads them). Clones share the same counters. Counter updates are single relaxed
/// atomic adds; the last error and the device info sit behind short mutexes.
#[derive(Clone, Debug)]
pub struct StatsRecorder {
    address: Arc<str>,
    shared: Arc<Shared>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl StatsRecorder {
    /// Fresh counters for the sink at `address`.
    pub fn new(address: &str) -> Self {
        let shared = Shared::default();
        shared.running.store(true, Ordering::Relaxed);
        StatsRecorder {
            address: address.into(),
            shared: Arc::new(shared),
        }
    }

    /// The sink's address.
    pub fn address(&self) -> &str {
        &self.address
    }

    /// One frame taken from the channel.
    pub fn frame_in(&self) {
        self.shared.frames_in.fetch_add(1, Ordering::Relaxed);
    }

    /// One frame sent (`key`: as a key frame).
    pub fn frame_sent(&self, key: bool) {
        self.shared.sent.fetch_add(1, Ordering::Relaxed);
        if key {
            self.shared.key_frames.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// One frame dropped at the sender.
    pub fn frame_dropped(&self) {
        self.shared.dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// One message of any type written, `bytes` long on the wire (or in the file).
    pub fn wrote(&self, bytes: usize) {
        self.shared.messages.fetch_add(1, Ordering::Relaxed);
        self.shared.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
    }

    /// Bytes written outside [`StatsRecorder::wrote`] (a file's size at close).
    pub fn add_bytes(&self, bytes: u64) {
        self.shared.bytes.fetch_add(bytes, Ordering::Relaxed);
    }

    /// An error: counted, and kept as the last error.
    pub fn error(&self, message: impl Into<String>) {
        self.shared.errors.fetch_add(1, Ordering::Relaxed);
        *lock(&self.shared.last_error) = Some(message.into());
    }

    /// The link was reopened after it was lost.
    pub fn reconnected(&self) {
        self.shared.reconnects.fetch_add(1, Ordering::Relaxed);
    }

    /// Whether the destination is open now.
    pub fn set_connected(&self, connected: bool) {
        self.shared.connected.store(connected, Ordering::Relaxed);
    }

    /// Marks the worker as stopped.
    pub fn set_stopped(&self) {
        self.shared.running.store(false, Ordering::Relaxed);
    }

    /// Whether the worker is still running.
    pub fn is_running(&self) -> bool {
        self.shared.running.load(Ordering::Relaxed)
    }

    /// Updates the device info (created on first use).
    pub fn update_device(&self, f: impl FnOnce(&mut DeviceReport)) {
        f(lock(&self.shared.device).get_or_insert_with(DeviceReport::default));
    }

    /// The device info, if the device said anything.
    pub fn device(&self) -> Option<DeviceReport> {
        lock(&self.shared.device).clone()
    }

    /// Publishes the sink's own figures (replacing the previous ones): they reach
    /// [`SinkStatus::own`], the JSON summary and the status line. Serialises `figures`, so
    /// call it at a tick or at the end, not for every frame; an error is recorded.
    pub fn publish<F: SinkFigures>(&self, figures: &F) {
        match OwnFigures::of(figures) {
            Ok(own) => *lock(&self.shared.own) = Some(own),
            Err(e) => self.error(format!("figures `{}` not serialisable: {e}", F::KEY)),
        }
    }

    /// Publishes figures already serialised elsewhere (a link's far end, e.g. a simulated
    /// head on a loopback endpoint), as [`StatsRecorder::publish`] does.
    pub fn publish_own(&self, own: OwnFigures) {
        *lock(&self.shared.own) = Some(own);
    }

    /// The figures last published, if any.
    pub fn own_figures(&self) -> Option<OwnFigures> {
        lock(&self.shared.own).clone()
    }

    /// A snapshot of every counter (the channel's side zero: the pipeline fills it).
    pub fn snapshot(&self) -> SinkStatus {
        let s = &self.shared;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        SinkStatus {
            address: self.address.to_string(),
            channel: ChannelStatus::default(),
            frames_in: get(&s.frames_in),
            sent: get(&s.sent),
            key_frames: get(&s.key_frames),
            dropped_at_sender: get(&s.dropped),
            errors: get(&s.errors),
            reconnects: get(&s.reconnects),
            bytes: get(&s.bytes),
            messages: get(&s.messages),
            connected: s.connected.load(Ordering::Relaxed),
            running: s.running.load(Ordering::Relaxed),
            last_error: lock(&s.last_error).clone(),
            device: self.device(),
            device_state: None,
            own: self.own_figures(),
        }
        .judged()
    }
}
