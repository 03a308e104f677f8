//! Shared fixtures: a model fitted once on the built-in face, and test sinks (one that
//! records what it receives, one that never reads its channel).

use std::sync::{Arc, Mutex, OnceLock};
use std::time::Instant;

use crossbeam_channel::Receiver;
use fapstream::engine::Repertoire;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::ExtractOptions;
use fapstream::model::{FaceModel, FitConfig, Style};
use fapstream::sink::{
    Address, HeadCommand, OutFrame, Sink, SinkBase, SinkContext, SinkControl, SinkError,
    SinkFactory, SinkIo, SinkRegistry, StatsRecorder, StreamInfo,
};
use fapstream_protocol::message::{AckResult, CommandAck};

/// The built-in face (4 people) fitted once per test binary.
pub fn model() -> Arc<FaceModel> {
    static MODEL: OnceLock<Arc<FaceModel>> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            let data = builtin::try_dataset(&BuiltinOptions {
                people: 4,
                ..Default::default()
            })
            .expect("built-in face");
            Arc::new(FaceModel::fit(&data, &FitConfig::default()).expect("fit"))
        })
        .clone()
}

/// A repertoire over [`model`] in the mean style.
pub fn repertoire() -> Repertoire {
    let m = model();
    let p = m.people().len();
    Repertoire::new(m, Style::mean(p), ExtractOptions::default()).expect("repertoire")
}

/// Frames a `record` sink received, with their arrival times.
pub type Received = Arc<Mutex<Vec<(Instant, OutFrame)>>>;

struct RecordSink {
    address: String,
    got: Received,
    stats: Option<StatsRecorder>,
}

impl SinkIo for RecordSink {
    type Event = ();

    fn address(&self) -> &str {
        &self.address
    }
    async fn open(&mut self, _: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        stats.set_connected(true);
        self.stats = Some(stats.clone());
        Ok(())
    }
    async fn frame(&mut self, f: &OutFrame) {
        if let Some(stats) = &self.stats {
            stats.frame_sent(f.key_frame);
        }
        self.got.lock().unwrap().push((Instant::now(), *f));
    }
    async fn finish(&mut self) {}
}

/// A sink that never reads its channel: on the raw [`Sink`] trait, since the sink base
/// would take a frame before stalling.
struct StallSink {
    address: String,
    release: Receiver<()>,
}

impl Sink for StallSink {
    fn address(&self) -> &str {
        &self.address
    }
    fn open(&mut self, _: &StreamInfo, _: &StatsRecorder) -> Result<(), SinkError> {
        Ok(())
    }
    fn run(self: Box<Self>, _ctx: SinkContext) {
        // Never reads a frame: blocks until the test releases it (or drops the sender).
        let _ = self.release.recv();
    }
}

struct Factory {
    scheme: &'static str,
    got: Received,
    release: Receiver<()>,
}

impl SinkFactory for Factory {
    fn scheme(&self) -> &'static str {
        self.scheme
    }
    fn usage(&self) -> &'static str {
        "test sink"
    }
    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        let address = address.to_string();
        Ok(match self.scheme {
            "record" => SinkBase::boxed(RecordSink {
                address,
                got: self.got.clone(),
                stats: None,
            }),
            _ => Box::new(StallSink {
                address,
                release: self.release.clone(),
            }),
        })
    }
}

/// Device commands a `device` sink received, with their arrival times.
pub type Commands = Arc<Mutex<Vec<(Instant, HeadCommand)>>>;

/// A sink with a device to command: records frames as `record` does and every device
/// command it is handed, and answers each as a device would (a CommandAck: accepted, with
/// the mode it leads to) in its statistics.
struct DeviceSink {
    address: String,
    got: Received,
    commands: Commands,
}

impl Sink for DeviceSink {
    fn address(&self) -> &str {
        &self.address
    }
    fn supports_commands(&self) -> bool {
        true
    }
    fn open(&mut self, _: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        stats.set_connected(true);
        Ok(())
    }
    fn run(self: Box<Self>, ctx: SinkContext) {
        let mut seq = 0u16;
        loop {
            crossbeam_channel::select! {
                recv(ctx.control) -> c => match c {
                    Ok(SinkControl::Command(c)) => {
                        self.commands.lock().unwrap().push((Instant::now(), c));
                        seq = seq.wrapping_add(1);
                        let (code, mode) = match c {
                            HeadCommand::Neutral => (1, 3),
                            HeadCommand::EmergencyStop => (2, 4),
                            HeadCommand::Resume => (3, 0),
                        };
                        ctx.stats.update_device(|d| {
                            d.last_ack = Some(CommandAck {
                                code,
                                result: AckResult::Accepted,
                                mode,
                                command_seq: seq,
                                session: 1,
                                watchdog_timeout_ms: 500,
                                stop_id: 1,
                            })
                        });
                    }
                    Ok(SinkControl::Shutdown) | Err(_) => return,
                },
                recv(ctx.frames) -> f => match f {
                    Ok(f) => {
                        ctx.stats.frame_in();
                        ctx.stats.frame_sent(f.key_frame);
                        self.got.lock().unwrap().push((Instant::now(), f));
                    }
                    Err(_) => return,
                },
            }
        }
    }
}

struct DeviceFactory {
    got: Received,
    commands: Commands,
}

impl SinkFactory for DeviceFactory {
    fn scheme(&self) -> &'static str {
        "device"
    }
    fn usage(&self) -> &'static str {
        "test sink with a device"
    }
    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        Ok(Box::new(DeviceSink {
            address: address.to_string(),
            got: self.got.clone(),
            commands: self.commands.clone(),
        }))
    }
}

/// A registry with `device` (frames and device commands into the returned lists, see
/// [`DeviceSink`]) and `record` sinks (frames into a list of their own, ignored).
pub fn device_registry() -> (SinkRegistry, Received, Commands) {
    let (mut r, _, _) = test_registry();
    let got: Received = Arc::default();
    let commands: Commands = Arc::default();
    r.register(Box::new(DeviceFactory {
        got: got.clone(),
        commands: commands.clone(),
    }));
    (r, got, commands)
}

/// A registry with `record` (frames into the returned list) and `stall` (never reads until
/// the returned sender is dropped) sinks.
/// An engine whose clock runs at `hz` without real-time priority, otherwise as by default.
pub fn offline_at(hz: f64) -> fapstream::engine::EngineConfig {
    use fapstream::engine::{ClockConfig, EngineConfig};
    EngineConfig {
        clock: ClockConfig {
            realtime: false,
            ..ClockConfig::at(hz)
        },
        ..EngineConfig::default()
    }
}

pub fn test_registry() -> (SinkRegistry, Received, crossbeam_channel::Sender<()>) {
    let got: Received = Arc::default();
    let (release_tx, release) = crossbeam_channel::bounded(1);
    let mut r = SinkRegistry::empty();
    for scheme in ["record", "stall"] {
        r.register(Box::new(Factory {
            scheme,
            got: got.clone(),
            release: release.clone(),
        }));
    }
    (r, got, release_tx)
}

/// Max over FAPs 3..=68 of |a - b| (absent FAPs count as 0).
pub fn max_fap_step(a: &fapstream::fap::FapValues, b: &fapstream::fap::FapValues) -> i64 {
    (3..=68)
        .map(|n| {
            let x = a.get(n).unwrap_or(0) as i64;
            let y = b.get(n).unwrap_or(0) as i64;
            (x - y).abs()
        })
        .max()
        .unwrap_or(0)
}
