//! A [`SinkIo`] that logs what the base hands it, for the tests of the base.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use fapstream::sink::{
    HeadCommand, OutFrame, SinkError, SinkFigures, SinkIo, StatsRecorder, StreamInfo,
};

/// What the probe saw, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Seen {
    Frame(u64),
    Command(HeadCommand),
    Tick,
    Finish,
}

/// The shared log.
pub type Log = Arc<Mutex<Vec<Seen>>>;

/// The probe's own figures.
#[derive(serde::Serialize)]
pub struct ProbeFigures {
    pub ticks: u64,
}

impl SinkFigures for ProbeFigures {
    const KEY: &'static str = "probe";
    fn summary(&self) -> String {
        format!("{} ticks", self.ticks)
    }
}

pub struct Probe {
    pub address: String,
    pub log: Log,
    /// Blocks the first frame until a message (or disconnection) arrives.
    pub gate: Option<Receiver<()>>,
    /// Tick period (none: no tick).
    pub tick_every: Option<Duration>,
    pub fail_open: bool,
    pub next_tick: Option<Instant>,
    pub ticks: u64,
    pub stats: Option<StatsRecorder>,
}

impl Probe {
    pub fn new(log: &Log) -> Self {
        Probe {
            address: "probe://test".to_string(),
            log: log.clone(),
            gate: None,
            tick_every: None,
            fail_open: false,
            next_tick: None,
            ticks: 0,
            stats: None,
        }
    }

    fn push(&self, seen: Seen) {
        self.log.lock().unwrap().push(seen);
    }
}

impl SinkIo for Probe {
    type Event = ();

    fn address(&self) -> &str {
        &self.address
    }

    fn supports_commands(&self) -> bool {
        true
    }

    async fn open(&mut self, _: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        if self.fail_open {
            return Err(SinkError::NotFound(format!(
                "{}: no such probe",
                self.address
            )));
        }
        self.stats = Some(stats.clone());
        self.next_tick = self.tick_every.map(|p| Instant::now() + p);
        stats.set_connected(true);
        Ok(())
    }

    async fn frame(&mut self, frame: &OutFrame) {
        if let Some(gate) = self.gate.take() {
            let _ = gate.recv();
        }
        self.push(Seen::Frame(frame.tick));
        if let Some(s) = &self.stats {
            s.frame_sent(false);
        }
    }

    async fn command(&mut self, command: HeadCommand) {
        self.push(Seen::Command(command));
    }

    fn next_tick(&self) -> Option<Instant> {
        self.next_tick
    }

    async fn tick(&mut self, now: Instant) {
        self.push(Seen::Tick);
        self.ticks += 1;
        if let Some(s) = &self.stats {
            s.publish(&ProbeFigures { ticks: self.ticks });
        }
        self.next_tick = self.tick_every.map(|p| now + p);
    }

    async fn finish(&mut self) {
        self.push(Seen::Finish);
    }
}
