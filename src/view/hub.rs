//! [`ViewHub`]: what the view's sink, its server and the program attaching it share: the
//! newest frame (a `tokio::sync::watch` slot: newest wins, nothing queues), the face, where
//! the engine's figures and the control commands come from, and the view's own counters.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Mutex, MutexGuard};

use serde::Serialize;
use tokio::sync::watch;

use super::SCHEME;
use super::face::ViewFace;
use super::status::PageStatus;
use crate::engine::{Controller, StatusHandle};
use crate::fap::FapValues;

/// The newest stream frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Latest {
    pub(crate) values: FapValues,
    pub(crate) tick: u64,
}

/// Where the page's figures come from.
#[derive(Clone)]
pub(crate) enum StatusSource {
    /// Nothing attached yet.
    None,
    /// A pipeline's figures.
    Pipeline(StatusHandle),
    /// A performing pipeline's figures, with the performer's.
    Controller(Controller),
    /// Figures published by the program (`sim --view`, `trial --view`).
    Published(Box<PageStatus>),
}

/// The view's own counters (JSON `view` in the page's status messages).
#[derive(Debug, Default, Serialize)]
pub struct ViewFigures {
    /// Stream frames the view's sink took.
    pub frames_in: u64,
    /// Vertex frames pushed to pages (all clients).
    pub frames_pushed: u64,
    /// Stream frames a page did not get because it had not yet taken the ones before
    /// (newest wins; all clients).
    pub frames_skipped: u64,
    /// Pages connected now.
    pub clients: u64,
    /// Control requests answered.
    pub control_requests: u64,
}

#[derive(Default)]
pub(crate) struct Counters {
    pub(crate) frames_in: AtomicU64,
    pub(crate) frames_pushed: AtomicU64,
    pub(crate) frames_skipped: AtomicU64,
    pub(crate) clients: AtomicU64,
    pub(crate) control_requests: AtomicU64,
}

/// Shared by the sink, the server and the handle.
pub(crate) struct ViewHub {
    pub(crate) face: ViewFace,
    pub(crate) latest: watch::Sender<Option<Latest>>,
    /// Set once when the server closes: every connection ends.
    pub(crate) closing: watch::Sender<bool>,
    pub(crate) rate_hz: Mutex<f64>,
    status: Mutex<StatusSource>,
    control: Mutex<Option<Controller>>,
    pub(crate) counters: Counters,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl ViewHub {
    pub(crate) fn new(face: ViewFace) -> Self {
        ViewHub {
            face,
            latest: watch::Sender::new(None),
            closing: watch::Sender::new(false),
            rate_hz: Mutex::new(0.0),
            status: Mutex::new(StatusSource::None),
            control: Mutex::new(None),
            counters: Counters::default(),
        }
    }

    /// Offers a stream frame (never blocks, never queues).
    pub(crate) fn offer(&self, values: FapValues, tick: u64) {
        self.counters.frames_in.fetch_add(1, Relaxed);
        self.latest.send_replace(Some(Latest { values, tick }));
    }

    pub(crate) fn set_status(&self, source: StatusSource) {
        *lock(&self.status) = source;
    }

    pub(crate) fn set_controller(&self, controller: Option<Controller>) {
        *lock(&self.control) = controller;
    }

    /// The controller control requests go through, if one is attached.
    pub(crate) fn controller(&self) -> Option<Controller> {
        lock(&self.control).clone()
    }

    /// The page's figures, when something is attached.
    pub(crate) fn page_status(&self) -> Option<PageStatus> {
        let source = lock(&self.status).clone();
        match source {
            StatusSource::None => None,
            StatusSource::Pipeline(h) => Some(PageStatus::of_engine(&h.status(), SCHEME)),
            StatusSource::Controller(c) => Some(PageStatus::of_engine(&c.status(), SCHEME)),
            StatusSource::Published(p) => Some(*p),
        }
    }

    pub(crate) fn figures(&self) -> ViewFigures {
        let c = &self.counters;
        ViewFigures {
            frames_in: c.frames_in.load(Relaxed),
            frames_pushed: c.frames_pushed.load(Relaxed),
            frames_skipped: c.frames_skipped.load(Relaxed),
            clients: c.clients.load(Relaxed),
            control_requests: c.control_requests.load(Relaxed),
        }
    }
}
