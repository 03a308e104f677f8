//! Feeding the view from a simulated head that no pipeline drives: `sim --view` (a head on a
//! real link: [`HeadWatch`]) and `trial --view` (a trial in virtual time, its result
//! replayed on the page at real time: [`TrialReplay`]).

use std::time::{Duration, Instant};

use super::server::ViewServer;
use super::status::{ClockLine, HeadRow, LinkRow, PageStatus};
use crate::fap::FapValues;
use crate::protocol::FAP_COUNT;
use crate::sim::listen::RealLinkStats;
use crate::sim::realtime::RealTimeSim;
use crate::sim::realtime::RealTimeSummary;
use crate::sim::trial::{TrialReport, TrialSummary};

/// How often the page is sent a trial's figures during its replay.
pub const FIGURES_EVERY: Duration = Duration::from_millis(100);
/// How often the page is sent a listening head's figures (each costs a summary of the
/// session, whose latency percentiles sort up to a million samples).
pub const HEAD_FIGURES_EVERY: Duration = Duration::from_millis(250);

/// Shows a [`RealTimeSim`]'s head on the page: the FAPs it holds as the face, its channels
/// and counters as the figures.
#[derive(Debug, Default)]
pub struct HeadWatch {
    last_seq: Option<u16>,
    frames: u64,
    names: Vec<String>,
    figures_at: Option<Instant>,
}

impl HeadWatch {
    /// A watch with nothing shown yet.
    pub fn new() -> HeadWatch {
        HeadWatch::default()
    }

    /// Shows the head's held FAPs when it applied a frame since the last call, and its
    /// figures every [`HEAD_FIGURES_EVERY`].
    pub fn show(&mut self, view: &ViewServer, link: &RealLinkStats, sim: &RealTimeSim) {
        let core = sim.head().core();
        let seq = core.last_applied_seq();
        if seq.is_some() && seq != self.last_seq {
            self.last_seq = seq;
            let mut values = FapValues::default();
            for fap in 3..=FAP_COUNT {
                if let Some(v) = core.held_fap(fap) {
                    values.set(fap, v);
                }
            }
            self.frames += 1;
            // The host's rate is not known here: 0.
            view.offer(&values, self.frames, 0.0);
        }
        if self
            .figures_at
            .is_none_or(|t| t.elapsed() >= HEAD_FIGURES_EVERY)
        {
            self.figures_at = Some(Instant::now());
            if self.names.is_empty() {
                let profile = sim.head().profile();
                self.names = profile.channels.iter().map(|c| c.name.clone()).collect();
            }
            view.publish(listener_status(link, &sim.summary(), &self.names));
        }
    }
}

/// The page's figures of a head listening on a real link.
pub fn listener_status(link: &RealLinkStats, s: &RealTimeSummary, names: &[String]) -> PageStatus {
    let address = format!("{} (sim --listen, head {})", link.listen, s.profile);
    let lost = s.link_to_head.fap_frames.lost + s.link_to_head.fap_frames.lost_disconnected;
    PageStatus {
        clock: Some(ClockLine {
            elapsed_s: s.elapsed_ms / 1e3,
            rate_hz: 0.0,
            measured_rate_hz: if s.elapsed_ms > 0.0 {
                s.frames_in as f64 / (s.elapsed_ms / 1e3)
            } else {
                0.0
            },
            ..ClockLine::default()
        }),
        links: vec![LinkRow {
            address: address.clone(),
            sent: s.frames_offered,
            dropped: lost,
            corrupted: Some(s.frames_corrupted_detected + link.rejected),
            watchdog_trips: Some(s.watchdog_trips),
            errors: link.write_errors,
            state: "up",
        }],
        heads: vec![HeadRow::new(&address, names, &s.commanded, &s.actual)],
        playing: Some(mode_name(s.mode).to_string()),
    }
}

fn mode_name(mode: u8) -> &'static str {
    match mode {
        0 => "head idle",
        1 => "head following",
        2 => "head: watchdog (neutral)",
        3 => "head parked",
        4 => "head: emergency stop",
        _ => "head: unknown mode",
    }
}

/// A trial's frames and trace, replayed on the page at real time: the face from the frames
/// the host sent, the head's channels from the trace, the trial's counters (as at its end).
#[derive(Debug, Default)]
pub struct TrialReplay {
    /// Frames the host sent, at most one per [`TrialReplay::FRAME_EVERY_US`]: (time µs, FAPs).
    frames: Vec<(u64, FapValues)>,
}

impl TrialReplay {
    /// The finest spacing of the frames kept, µs (a 1 kHz trial is shown at 100 Hz).
    pub const FRAME_EVERY_US: u64 = 10_000;

    /// An empty replay.
    pub fn new() -> TrialReplay {
        TrialReplay::default()
    }

    /// Keeps the frame the host sends at `t_us` (called with growing times).
    pub fn record(&mut self, t_us: u64, values: &FapValues) {
        if self
            .frames
            .last()
            .is_none_or(|(t, _)| t_us >= t + Self::FRAME_EVERY_US)
        {
            self.frames.push((t_us, *values));
        }
    }

    /// Plays the trial on `view` at real time (blocks for the trial's duration); the
    /// channels move when the trial recorded a trace
    /// ([`crate::sim::trial::TrialConfig::trace_interval_us`]).
    pub fn play(&self, view: &ViewServer, report: &TrialReport) {
        let s = &report.summary;
        let trace = &report.trace;
        let start = Instant::now();
        let end_us = (s.duration_ms * 1e3) as u64;
        let (mut frame, mut sample) = (0usize, 0usize);
        let mut figures_at: Option<Instant> = None;
        loop {
            let t_us = u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX);
            let shown = frame;
            while frame + 1 < self.frames.len() && self.frames[frame + 1].0 <= t_us {
                frame += 1;
            }
            if let Some((_, values)) = self.frames.get(frame)
                && (frame != shown || t_us < Self::FRAME_EVERY_US)
            {
                view.offer(values, frame as u64, f64::from(s.fps));
            }
            while sample + 1 < trace.t_ms.len() && trace.t_ms[sample + 1] * 1e3 <= t_us as f64 {
                sample += 1;
            }
            if figures_at.is_none_or(|t| t.elapsed() >= FIGURES_EVERY) {
                figures_at = Some(Instant::now());
                let at = |v: &Vec<Vec<f32>>| -> Vec<f32> {
                    v.iter().filter_map(|c| c.get(sample).copied()).collect()
                };
                let head = HeadRow::new(
                    "simulated head",
                    &trace.names,
                    &at(&trace.commanded),
                    &at(&trace.actual),
                );
                view.publish(trial_status(s, t_us, head));
            }
            if t_us >= end_us {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// The page's figures at `t_us` of a trial replayed: its counters as at its end.
fn trial_status(s: &TrialSummary, t_us: u64, head: HeadRow) -> PageStatus {
    PageStatus {
        clock: Some(ClockLine {
            elapsed_s: t_us as f64 / 1e6,
            rate_hz: f64::from(s.fps),
            measured_rate_hz: f64::from(s.fps),
            ..ClockLine::default()
        }),
        links: vec![LinkRow {
            address: format!("trial over {:?}, replayed (counters at its end)", s.link),
            sent: s.frames_sent,
            dropped: s.frames_dropped_at_sender + s.frames_lost + s.frames_lost_disconnected,
            corrupted: Some(s.frames_corrupted_detected),
            watchdog_trips: Some(s.watchdog_trips),
            errors: 0,
            state: "up",
        }],
        heads: vec![head],
        playing: Some("trial replay".to_string()),
    }
}
