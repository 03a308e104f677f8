//! [`HeadSink`]: a [`HostHead`] as a destination of the engine's stream. The worker applies
//! each frame to the device core as it arrives, runs the head's control loop between frames
//! (so the slew limits and the watchdog act at the control period, whatever the stream
//! does), carries out the operator's commands, and at shutdown sends the head to neutral
//! and releases torque only once every channel got there.
//!
//! What the device core says of itself (its Hello, Heartbeat, Telemetry) reaches the
//! sink's [`DeviceReport`](crate::sink::DeviceReport), as a link's device would; the head's own
//! figures are a typed [`HeadReport`], read live through a [`HeadMonitor`].

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crossbeam_channel::{RecvTimeoutError, select};
use fapstream_protocol::device::{ApplyOutcome, DeviceCommand as CoreCommand};
use fapstream_protocol::message::{Body, Message};
use serde::Serialize;

use super::driver::HeadDriver;
use super::host::{HostHead, HostHeadCounters};
use crate::sink::{
    HeadCommand, Sink, SinkContext, SinkControl, SinkError, SinkFigures, StatsRecorder, StreamInfo,
};

/// How long the head may take to reach neutral at shutdown before it gives up (torque is
/// then kept and an error recorded).
pub const NEUTRAL_TIMEOUT: Duration = Duration::from_secs(3);
/// How close to neutral, device units, counts as there at shutdown.
pub const NEUTRAL_TOLERANCE: f32 = 1.0;
/// How often the [`HeadMonitor`]'s report is refreshed.
const REPORT_EVERY: Duration = Duration::from_millis(50);

/// The figures of a host-side head.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HeadReport {
    /// The profile's name.
    pub profile: String,
    /// The driver's description.
    pub driver: String,
    /// Frames the device core applied.
    pub frames_applied: u64,
    /// Frames it refused (stale, or while stopped or parked).
    pub frames_refused: u64,
    /// Watchdog trips.
    pub watchdog_trips: u64,
    /// Mode now (0 idle, 1 following, 2 watchdog, 3 parked, 4 emergency stop).
    pub mode: u8,
    /// Commanded positions now, channel order.
    pub commanded: Vec<f32>,
    /// Actual positions read back (NaN where unknown), channel order.
    pub actual: Vec<f32>,
    /// Each channel's fault code as the driver read it (0 none; e.g. a Dynamixel's
    /// hardware error status), channel order.
    pub channel_faults: Vec<u16>,
    /// The controller's own fault bits (0 none; e.g. a Maestro's Get Errors word).
    pub controller_faults: u32,
    /// Whether every channel reached neutral at shutdown (`None` while running).
    pub neutral_at_shutdown: Option<bool>,
    /// The head's own counters (ticks, driver errors, torque).
    pub counters: HostHeadCounters,
    /// The controller's faults so far in words ([`HeadDriver::faults`]).
    pub faults: Option<String>,
}

/// A live view of a [`HeadSink`]'s [`HeadReport`] (refreshed every 50 ms and at the end).
#[derive(Clone, Debug, Default)]
pub struct HeadMonitor(Arc<Mutex<HeadReport>>);

impl HeadMonitor {
    /// The figures as last published.
    pub fn report(&self) -> HeadReport {
        self.0.lock().map(|r| r.clone()).unwrap_or_default()
    }

    fn publish<D: HeadDriver>(
        &self,
        head: &HostHead<D>,
        refused: u64,
        neutral: Option<bool>,
        stats: &StatsRecorder,
    ) {
        let counters = head.core().counters();
        let report = HeadReport {
            profile: head.profile().name.clone(),
            driver: head.driver().describe().to_string(),
            frames_applied: u64::from(counters.frames_applied),
            frames_refused: refused,
            watchdog_trips: u64::from(counters.watchdog_trips),
            mode: head.mode().as_u8(),
            commanded: head.commanded().collect(),
            actual: head.feedback().actual.clone(),
            channel_faults: head.feedback().channel_faults.clone(),
            controller_faults: head.feedback().controller_faults,
            neutral_at_shutdown: neutral,
            counters: head.counters().clone(),
            faults: head.driver().faults(),
        };
        stats.publish(&report);
        if let Ok(mut r) = self.0.lock() {
            *r = report;
        }
    }
}

impl SinkFigures for HeadReport {
    const KEY: &'static str = "head";

    fn summary(&self) -> String {
        let faults = self.channel_faults.iter().filter(|&&f| f != 0).count();
        let mut s = format!(
            "{}: {} frames applied, {} refused, {} watchdog trips, {} driver errors",
            self.driver,
            self.frames_applied,
            self.frames_refused,
            self.watchdog_trips,
            self.counters.driver_errors
        );
        if let Some(e) = &self.counters.last_driver_error {
            s.push_str(&format!(" (last: {e})"));
        }
        if faults > 0 || self.controller_faults != 0 {
            s.push_str(&format!(
                ", faults on {faults} channels, controller 0x{:X}",
                self.controller_faults
            ));
        }
        if let Some(f) = &self.faults {
            s.push_str(&format!("; {f}"));
        }
        match self.neutral_at_shutdown {
            Some(true) => s.push_str(", neutral at shutdown"),
            Some(false) => s.push_str(", NOT at neutral at shutdown"),
            None => {}
        }
        s
    }
}

/// A host-side head fed by the engine (see the module docs).
#[derive(Debug)]
pub struct HeadSink<D> {
    address: String,
    head: HostHead<D>,
    monitor: HeadMonitor,
    origin: Instant,
}

impl<D: HeadDriver> HeadSink<D> {
    /// A sink at `address` driving `head`.
    pub fn new(address: &str, head: HostHead<D>) -> Self {
        HeadSink {
            address: address.to_string(),
            head,
            monitor: HeadMonitor::default(),
            origin: Instant::now(),
        }
    }

    /// The live view of the head's figures.
    pub fn monitor(&self) -> HeadMonitor {
        self.monitor.clone()
    }

    fn now_us(&self) -> u64 {
        self.origin.elapsed().as_micros() as u64
    }
}

/// What the device said of itself goes where a link's device reports go.
fn report_device(stats: &StatsRecorder, replies: &mut Vec<Message>) {
    for m in replies.drain(..) {
        stats.update_device(|d| {
            d.messages += 1;
            match m.body {
                Body::Hello(h) => {
                    d.hello = Some(h);
                    d.hello_at = Some(Instant::now());
                }
                Body::Telemetry(t) => {
                    d.telemetry = Some(t);
                    d.telemetry_at = Some(Instant::now());
                }
                Body::Heartbeat(h) => d.heartbeat = Some((h.state, h.uptime_ms)),
                _ => {}
            }
        });
    }
}

/// Hands driver errors since `seen` to the sink's errors (the summary's `errors` and `last
/// error`: a controller's fault is never hidden); returns the count now.
fn report_driver_errors<D: HeadDriver>(
    head: &HostHead<D>,
    stats: &StatsRecorder,
    seen: u64,
) -> u64 {
    let c = head.counters();
    if c.driver_errors > seen
        && let Some(e) = &c.last_driver_error
    {
        stats.error(e.clone());
    }
    c.driver_errors
}

fn core_command(c: HeadCommand) -> CoreCommand {
    match c {
        HeadCommand::Neutral => CoreCommand::GoNeutral,
        HeadCommand::EmergencyStop => CoreCommand::EmergencyStop,
        HeadCommand::Resume => CoreCommand::Resume,
    }
}

impl<D: HeadDriver> Sink for HeadSink<D> {
    fn address(&self) -> &str {
        &self.address
    }

    fn supports_commands(&self) -> bool {
        true
    }

    fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        self.origin = Instant::now();
        self.head.set_stream_rate_hz(stream.rate_hz);
        self.head.engage().map_err(|e| SinkError::Io {
            context: format!("{}: engaging torque", self.address),
            source: std::io::Error::other(e.to_string()),
        })?;
        let mut replies = Vec::new();
        self.head.advance(0, &mut replies);
        report_device(stats, &mut replies);
        stats.set_connected(true);
        self.monitor.publish(&self.head, 0, None, stats);
        Ok(())
    }

    fn run(mut self: Box<Self>, ctx: SinkContext) {
        let period = Duration::from_micros(
            (1e6 / ctx.stream.rate_hz.max(1.0)).clamp(1_000.0, 100_000.0) as u64,
        );
        let mut replies = Vec::new();
        let mut seq = 0u16;
        let mut refused = 0u64;
        let mut last_report = Instant::now();
        let mut driver_errors = self.head.counters().driver_errors;
        loop {
            select! {
                recv(ctx.control) -> c => match c {
                    Ok(SinkControl::Command(c)) => {
                        let now = self.now_us();
                        self.head.command(core_command(c), now, &mut replies);
                    }
                    Ok(SinkControl::Shutdown) | Err(_) => break,
                },
                recv(ctx.frames) -> f => match f {
                    Ok(frame) => {
                        ctx.stats.frame_in();
                        seq = seq.wrapping_add(1);
                        let now = self.now_us();
                        match self.head.apply_frame(seq, &frame.values, now, &mut replies) {
                            ApplyOutcome::Applied => ctx.stats.frame_sent(frame.key_frame),
                            _ => refused += 1,
                        }
                    }
                    Err(_) => break,
                },
                default(period) => {}
            }
            let now = self.now_us();
            self.head.advance(now, &mut replies);
            report_device(&ctx.stats, &mut replies);
            driver_errors = report_driver_errors(&self.head, &ctx.stats, driver_errors);
            if last_report.elapsed() >= REPORT_EVERY {
                last_report = Instant::now();
                self.monitor.publish(&self.head, refused, None, &ctx.stats);
            }
        }
        let neutral = self.go_neutral(&ctx, period, &mut replies);
        report_driver_errors(&self.head, &ctx.stats, driver_errors);
        self.monitor
            .publish(&self.head, refused, Some(neutral), &ctx.stats);
    }
}

impl<D: HeadDriver> HeadSink<D> {
    /// Sends the head to neutral, waits (bounded) until it is there, then releases torque;
    /// returns whether it got there. Frames still queued are not applied (the stream ended).
    fn go_neutral(
        &mut self,
        ctx: &SinkContext,
        period: Duration,
        replies: &mut Vec<Message>,
    ) -> bool {
        let now = self.now_us();
        self.head.command(CoreCommand::GoNeutral, now, replies);
        let deadline = Instant::now() + NEUTRAL_TIMEOUT;
        while !self.head.at_neutral(NEUTRAL_TOLERANCE) && Instant::now() < deadline {
            // Commands still count: an emergency stop during the ramp freezes the head.
            match ctx.control.recv_timeout(period) {
                Ok(SinkControl::Command(c)) => {
                    let now = self.now_us();
                    self.head.command(core_command(c), now, replies);
                }
                Ok(SinkControl::Shutdown) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => std::thread::sleep(period),
            }
            let now = self.now_us();
            self.head.advance(now, replies);
            report_device(&ctx.stats, replies);
        }
        let neutral = self.head.at_neutral(NEUTRAL_TOLERANCE);
        if !neutral {
            ctx.stats.error(format!(
                "{}: not at neutral {} s after shutdown; torque kept",
                self.address,
                NEUTRAL_TIMEOUT.as_secs()
            ));
        } else if let Err(e) = self.head.release() {
            ctx.stats
                .error(format!("{}: releasing torque: {e}", self.address));
        }
        neutral
    }
}
