//! `fapstream demo`: the main job end to end on the built-in default. Builds the built-in
//! face (several people, each going neutral -> expression -> neutral), learns the generative
//! model, synthesises a new expression (mixed geometry and motion styles, caricature gamma,
//! intensity tau) through the feature-point fast path, extracts MPEG-4 FAPs frame by frame,
//! checks a `.fap` text round trip, and then streams the frames for real: the engine's clock
//! paces them at `--fps` into the link layer's sinks, a UDP socket on 127.0.0.1 (read by a
//! receiver thread the demo starts), an in-process loopback link (read by its peer) and a
//! `.fap` recording in a temporary directory. It checks that both receivers decoded exactly
//! the frames sent and that the recording reads back equal, prints the clock's lateness and
//! each sink's counters, the link budgets of the largest frame, and drives a simulated head
//! (the firmware's device core) with the frames the loopback peer received.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::style_args::StyleArgs;
use anyhow::{Context, ensure};
use fapstream::engine::{
    ClockConfig, EngineConfig, EngineStatus, FileSource, ModelFapSource, Pipeline,
};
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::ExtractOptions;
use fapstream::fap::text::{FapFile, WriteOptions, read_fap, read_fap_file, write_fap};
use fapstream::head::Profile;
use fapstream::link::loopback::LoopbackHub;
use fapstream::model::{FaceModel, FitConfig, Style};
use fapstream::sim::SimHead;
use fapstream::sim::head::HeadEvent;
use fapstream::sim::link::{Payload, Transport, encode_units};
use fapstream_protocol::FapValues;
use fapstream_protocol::can::CanKind;
use fapstream_protocol::device::{self, Handled};
use fapstream_protocol::message::{Body, FapFrame, Header, MAX_MESSAGE_LEN, Message};
use fapstream_protocol::{FAP_COUNT, udp};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Frames in one expression cycle (neutral -> peak -> neutral).
    #[arg(long, default_value_t = 60)]
    pub frames: u16,
    /// People of the built-in face to learn from.
    #[arg(long, default_value_t = 6)]
    pub people: usize,
    /// The expression and style to synthesise.
    #[command(flatten)]
    pub style: super::style_args::StyleArgs,
    /// Nominal frame rate, a whole number of frames per second 1..=10000 (timestamps and
    /// the simulated head's clock); `--rate` is an alias.
    #[arg(long, alias = "rate", default_value = "60", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: super::args::Fps,
    /// Head id the frames are addressed to.
    #[arg(long, default_value_t = 3)]
    pub head_id: u8,
}

/// What the model stage of the demo produced.
pub struct Synthesised {
    /// One FAP frame per tick of one expression cycle.
    pub frames: Vec<FapValues>,
    /// Mean time to synthesise and extract one frame.
    pub per_frame: Duration,
}

/// Builds the built-in face with `people` people and fits the model on it (printing what it
/// did when `verbose`).
pub fn fit_builtin(people: usize, verbose: bool) -> anyhow::Result<FaceModel> {
    ensure!(people >= 2, "--people must be at least 2");
    let t0 = Instant::now();
    let data = builtin::try_dataset(&BuiltinOptions {
        people,
        ..Default::default()
    })
    .context("building the built-in face")?;
    if verbose {
        println!(
            "built-in face: {} people x {} expressions x {} frames, {} vertices, {} feature points ({:.2} s)",
            data.people().len(),
            data.expressions().len(),
            data.sequences[0].frames.n_frames(),
            data.n_vertices(),
            data.features.len(),
            t0.elapsed().as_secs_f64()
        );
    }
    let t1 = Instant::now();
    let model = FaceModel::fit(&data, &FitConfig::default()).context("fitting the model")?;
    if verbose {
        println!(
            "model: GRBF ({} centres, thin-plate) + bilinear styles fitted in {:.2} s",
            model.config().centres,
            t1.elapsed().as_secs_f64()
        );
    }
    Ok(model)
}

/// Learns the model on the built-in face and synthesises `n` FAP frames of one cycle in the
/// style `style` (defaults: geometry p0/p1, motion p2/p3 when not given).
pub fn synthesise(people: usize, style: &StyleArgs, n: u16) -> anyhow::Result<Synthesised> {
    let model = fit_builtin(people, true)?;
    let default_geometry = [("p0".to_string(), 0.6), ("p1".to_string(), 0.4)];
    let default_motion = [("p2".to_string(), 0.7), ("p3".to_string(), 0.3)];
    let geometry = style.geometry.as_deref().unwrap_or(&default_geometry);
    let motion = style.motion.as_deref().unwrap_or(&default_motion);
    let expression = model.require_expression(&style.expression)?;
    let st = Style::from_weights(&model, Some(geometry), Some(motion), style.gamma, style.tau)?;
    let mut source = ModelFapSource::new(&model, expression, &st, ExtractOptions::default())?;
    let t2 = Instant::now();
    let mut frames = Vec::with_capacity(usize::from(n));
    for i in 0..n {
        let theta = std::f64::consts::TAU * f64::from(i) / f64::from(n);
        let mut v = FapValues::default();
        source.frame(theta, &mut v)?;
        frames.push(v);
    }
    let per_frame = t2.elapsed() / u32::from(n.max(1));
    let names = |w: &[(String, f64)]| {
        w.iter()
            .map(|(p, x)| format!("{p}={x}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    println!(
        "synthesised {:?}: geometry {}, motion {}, gamma {}, tau {}; {} FAPs per frame from {} vertices, {:.2} µs per frame (synthesis + extraction)",
        style.expression,
        names(geometry),
        names(motion),
        style.gamma,
        style.tau,
        source.extractor().mask().count(),
        source.extractor().vertices().len(),
        per_frame.as_secs_f64() * 1e6
    );
    Ok(Synthesised { frames, per_frame })
}

/// Writes `frames` as `.fap` text and reads them back with the tolerant reader.
pub fn through_fap_text(frames: &[FapValues], fps: f64) -> anyhow::Result<usize> {
    let file = FapFile::from_values("demo", fps, frames.iter().copied());
    let (bytes, _) = write_fap(&file, &WriteOptions::default());
    let back = read_fap(&bytes).map_err(|e| anyhow::anyhow!("re-reading the .fap text: {e}"))?;
    let got: Vec<FapValues> = back.file.frames.iter().map(|f| f.values).collect();
    ensure!(got == frames, ".fap text round trip changed the frames");
    Ok(bytes.len())
}

fn encode(m: &Message) -> anyhow::Result<Vec<u8>> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m
        .encode(&mut buf)
        .map_err(|e| anyhow::anyhow!("encode seq {}: {e}", m.header.seq))?;
    Ok(buf[..n].to_vec())
}

/// A UDP receiver on 127.0.0.1 that decodes every datagram until told to stop.
pub struct UdpReceiver {
    /// Where it listens.
    pub port: u16,
    stop: Arc<AtomicBool>,
    thread: JoinHandle<anyhow::Result<Vec<Message>>>,
}

impl UdpReceiver {
    /// Binds a free port and starts the receiving thread.
    pub fn start() -> anyhow::Result<UdpReceiver> {
        let socket = UdpSocket::bind("127.0.0.1:0").context("bind the receiving UDP socket")?;
        socket.set_read_timeout(Some(Duration::from_millis(20)))?;
        let port = socket.local_addr()?.port();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut got = Vec::new();
            let mut buf = [0u8; udp::MAX_DATAGRAM_LEN + 1];
            loop {
                match socket.recv_from(&mut buf) {
                    Ok((n, _)) => got.push(
                        udp::decode_datagram(&buf[..n])
                            .map_err(|e| anyhow::anyhow!("datagram {}: {e}", got.len()))?,
                    ),
                    Err(_) if flag.load(Ordering::Relaxed) => return Ok(got),
                    Err(_) => {}
                }
            }
        });
        Ok(UdpReceiver { port, stop, thread })
    }

    /// Stops after the datagrams in flight and returns every message decoded, in order.
    pub fn finish(self) -> anyhow::Result<Vec<Message>> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread
            .join()
            .map_err(|_| anyhow::anyhow!("the UDP receiver panicked"))?
    }
}

/// What streaming the frames through the engine produced.
pub struct Streamed {
    /// Every message the UDP receiver decoded (Hello, heartbeats, frames), in order.
    pub udp: Vec<Message>,
    /// Every message the in-process loopback peer received, in order.
    pub loopback: Vec<Message>,
    /// The frames the `.fap` recording holds.
    pub recorded: Vec<FapValues>,
    /// The engine's figures.
    pub status: EngineStatus,
}

/// Streams `frames` at `rate` Hz through the engine to a UDP receiver on 127.0.0.1 and an
/// in-process loopback peer (both addressed to `head_id`) and to a `.fap` recording in a
/// temporary directory.
pub fn stream_frames(frames: &[FapValues], rate: u16, head_id: u8) -> anyhow::Result<Streamed> {
    let receiver = UdpReceiver::start()?;
    let dir: PathBuf = std::env::temp_dir().join(format!("fapstream-demo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let recording = dir.join("demo.fap");
    let hub = LoopbackHub::new();
    let peer = hub
        .attach("default")
        .map_err(|e| anyhow::anyhow!("loopback: {e}"))?;
    let registry = fapstream::registry::sinks_with_loopback(hub);
    let addresses = vec![
        format!("udp://127.0.0.1:{}?head={head_id}&hb=0", receiver.port),
        format!("loopback?head={head_id}&hb=0"),
        format!("file://{}", recording.display()),
    ];
    let cfg = EngineConfig {
        clock: ClockConfig::at(f64::from(rate)),
        name: "demo".into(),
        // The demo checks that every frame arrives, so each sink's channel holds a second of
        // frames: on a loaded machine a sink thread held off the CPU for longer than the
        // default 4 frames would otherwise lose the oldest ones (as designed for a live
        // stream; 597 of 600 arrived in a run at load average 12).
        queue_depth: usize::from(rate).max(EngineConfig::default().queue_depth),
        ..EngineConfig::default()
    };
    let source = FileSource::new(frames.to_vec(), f64::from(rate))?;
    let result = (|| {
        let pipeline = Pipeline::start(Box::new(source), &registry, &addresses, &cfg)?;
        let status = pipeline.wait();
        // Let the last datagrams arrive before the receiver stops.
        std::thread::sleep(Duration::from_millis(50));
        let udp = receiver.finish()?;
        let mut loopback = Vec::new();
        while let Some(m) = peer.recv_message_timeout(Duration::from_millis(1)) {
            loopback.push(m.map_err(|e| anyhow::anyhow!("loopback message: {e}"))?);
        }
        let recorded = read_fap_file(&recording)
            .with_context(|| format!("re-reading {}", recording.display()))?
            .file
            .frames
            .iter()
            .map(|f| f.values)
            .collect();
        Ok(Streamed {
            udp,
            loopback,
            recorded,
            status,
        })
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// The FapFrame values among `msgs`, in order.
pub fn frame_values(msgs: &[Message]) -> Vec<FapValues> {
    msgs.iter()
        .filter_map(|m| match &m.body {
            Body::FapFrame(f) => Some(f.values),
            _ => None,
        })
        .collect()
}

/// Every low-level FAP (3..=68) at the extremes of the protocol's budget assumption
/// (PROTOCOL.md §8): translations at +-1000 FAPU, the 8 angular FAPs at +-0.6 rad.
pub fn full_range_frame() -> FapValues {
    let mut v = FapValues::default();
    for n in 3..=FAP_COUNT {
        v.mask.set(n, true);
        let angular = matches!(n, 23..=26 | 47..=50);
        let mag = if angular { 60_000 } else { 1000 };
        v.values[n - 1] = if n % 2 == 0 { mag } else { -mag };
    }
    v
}

/// What one message costs on one link (`PROTOCOL.md` §8), through the simulator's framing
/// arithmetic.
struct LinkCost {
    /// Bytes the link carries (serial: the COBS frame with its delimiter; CAN: data bytes).
    bytes: usize,
    /// Link frames (CAN frames; 1 for serial).
    frames: usize,
    /// Highest rate of such messages the link carries, per second.
    max_rate_hz: f64,
}

fn link_cost(m: &Message, transport: Transport) -> anyhow::Result<LinkCost> {
    let units = encode_units(m, transport, false).map_err(|e| anyhow::anyhow!("{e}"))?;
    let wire_us: f64 = units.iter().map(|u| u.wire_us).sum();
    let bytes = units
        .iter()
        .map(|u| match &u.payload {
            Payload::Bytes(b) => b.len(),
            Payload::Can(f) => f.data().len(),
        })
        .sum();
    Ok(LinkCost {
        bytes,
        frames: units.len(),
        max_rate_hz: 1e6 / wire_us,
    })
}

fn print_budgets(largest: &FapValues) -> anyhow::Result<()> {
    println!("link budget (PROTOCOL.md §8), highest frame rate for one head:");
    for (name, values) in [
        ("largest frame streamed", *largest),
        ("all 66 FAPs, full range", full_range_frame()),
    ] {
        let m = Message::new(
            Header {
                head_id: 0,
                seq: 0,
                timestamp_us: 0,
                from_device: false,
            },
            Body::FapFrame(FapFrame {
                key_frame: true,
                values,
            }),
        );
        let len = m.encoded_len();
        let serial = link_cost(&m, Transport::Serial { baud: 115_200 })?;
        let serial_len = serial.bytes;
        let s = serial;
        let c = link_cost(
            &m,
            Transport::Can {
                kind: CanKind::Classic,
                bitrate: 1_000_000,
                data_bitrate: 1_000_000,
            },
        )?;
        let f = link_cost(
            &m,
            Transport::Can {
                kind: CanKind::Fd,
                bitrate: 1_000_000,
                data_bitrate: 5_000_000,
            },
        )?;
        println!(
            "  {name:<24} {} FAPs, {len} B message; serial 115200: {serial_len} B, {:.0}/s; \
             CAN 1M: {} frames, {:.0}/s; CAN FD 1M/5M: {} frames, {:.0}/s",
            values.mask.count(),
            s.max_rate_hz.floor(),
            c.frames,
            c.max_rate_hz.floor(),
            f.frames,
            f.max_rate_hz.floor()
        );
    }
    Ok(())
}

/// The demo head's profile (`examples/heads/demo6.toml`, built in): jaw, both lip corners
/// (stretch + raise), both cheeks and head pitch, servo pulse widths in µs (1000..2000,
/// neutral 1500), answering to `head_id`.
pub fn demo_profile(head_id: u8) -> anyhow::Result<Profile> {
    let mut profile = Profile::parse(
        DEMO_PROFILE,
        "examples/heads/demo6.toml (built in)",
        &super::trial::fap_by_name,
    )?;
    profile.head_id = head_id;
    Ok(profile)
}

/// The built-in demo head.
const DEMO_PROFILE: &str = include_str!("../../examples/heads/demo6.toml");

/// Plays `msgs` into the demo's simulated head (the host-side head with simulated servos) at
/// `rate` Hz of its clock, as bytes through the firmware's receive path; returns the
/// commanded positions after each frame and the profile.
pub fn drive_head(
    msgs: &[Message],
    head_id: u8,
    rate: u16,
) -> anyhow::Result<(Profile, Vec<Vec<f32>>)> {
    let profile = demo_profile(head_id)?;
    let mut head = SimHead::new(profile.clone(), Transport::Datagram { bitrate: None })?;
    let period_us = 1_000_000 / u64::from(rate.max(1));
    let mut out = Vec::with_capacity(msgs.len());
    let mut replies = Vec::new();
    let mut events = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        let now = i as u64 * period_us;
        events.clear();
        head.receive_payload(&Payload::Bytes(encode(m)?), now, &mut events, &mut replies);
        ensure!(
            matches!(
                events.as_slice(),
                [HeadEvent::Decoded { handled, .. }]
                    if matches!(**handled, Handled::Frame(device::ApplyOutcome::Applied))
            ),
            "frame {i} not applied: {events:?}"
        );
        head.advance(now + period_us - 1, &mut replies);
        out.push(head.commanded().collect());
    }
    // Telemetry goes back through the same encoder.
    let t = replies
        .iter()
        .rev()
        .find(|r| matches!(r.body, Body::Telemetry(_)))
        .context("the simulated head sent no Telemetry")?;
    let bytes = head.encode_reply(t)?;
    ensure!(
        Message::decode(&bytes).as_ref() == Ok(t),
        "telemetry round trip"
    );
    Ok((profile, out))
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    ensure!(args.frames > 0, "--frames must be at least 1");
    // Fps::MAX fits a u16.
    let rate = u16::try_from(args.fps.get()).unwrap_or(u16::MAX);
    let synth = synthesise(args.people, &args.style, args.frames)?;
    let values = synth.frames;
    let text_bytes = through_fap_text(&values, f64::from(rate))?;
    println!(
        "  .fap text              {} frames written and re-read equal, {text_bytes} bytes",
        values.len()
    );
    println!(
        "streaming {} frames at {} Hz to head {} through the engine ({:.1} µs of a {:.0} µs frame period spent synthesising)",
        values.len(),
        rate,
        args.head_id,
        synth.per_frame.as_secs_f64() * 1e6,
        1e6 / f64::from(rate)
    );
    let streamed = stream_frames(&values, rate, args.head_id)?;
    let udp_frames = frame_values(&streamed.udp);
    ensure!(
        udp_frames.len() >= values.len() && udp_frames[..values.len()] == values[..],
        "UDP: the receiver decoded {} frames, not the {} sent in order",
        udp_frames.len(),
        values.len()
    );
    // After the stream, the session's shutdown sends the head to neutral.
    ensure!(
        udp_frames[values.len()..]
            .iter()
            .all(|v| v.values.iter().all(|&x| x == 0)),
        "UDP: a frame after the stream was not neutral"
    );
    let loop_frames = frame_values(&streamed.loopback);
    ensure!(
        loop_frames.len() >= values.len() && loop_frames[..values.len()] == values[..],
        "loopback: the peer received {} frames, not the {} sent in order",
        loop_frames.len(),
        values.len()
    );
    ensure!(
        streamed.recorded.len() >= values.len() && streamed.recorded[..values.len()] == values[..],
        ".fap recording: {} frames read back, not the {} sent",
        streamed.recorded.len(),
        values.len()
    );
    let c = &streamed.status.clock;
    println!(
        "  clock                  {} ticks at {} Hz, {} skipped; lateness p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        c.ticks, c.rate_hz, c.skipped, c.lateness.p50_us, c.lateness.p99_us, c.lateness.max_us
    );
    let others = streamed.udp.len() - udp_frames.len();
    for k in &streamed.status.sinks {
        let what = if k.address.starts_with("udp") {
            format!(
                "{} frames decoded equal by the receiver, then {} neutral at shutdown (+{others} Hello/heartbeat)",
                values.len(),
                udp_frames.len() - values.len()
            )
        } else if k.address.starts_with("loopback") {
            format!(
                "{} frames received equal by the in-process peer, {} neutral at shutdown",
                values.len(),
                loop_frames.len() - values.len()
            )
        } else {
            format!("{} frames read back equal", streamed.recorded.len())
        };
        println!(
            "  {:<22} {what}; {} bytes, {} key frames, {} dropped",
            k.address.split('?').next().unwrap_or(&k.address),
            k.bytes,
            k.key_frames,
            k.drops()
        );
    }
    let largest = values
        .iter()
        .max_by_key(|v| v.mask.count())
        .copied()
        .unwrap_or_default();
    print_budgets(&largest)?;

    // The simulated head runs on what the loopback peer received.
    let frames: Vec<Message> = streamed
        .loopback
        .iter()
        .filter(|m| matches!(m.body, Body::FapFrame(_)))
        .take(values.len())
        .cloned()
        .collect();
    let (profile, positions) = drive_head(&frames, args.head_id, rate)?;
    let names: Vec<&str> = profile.channels.iter().map(|c| c.name.as_str()).collect();
    println!(
        "simulated head {} (device core, {} servo channels in µs: {}):",
        profile.name,
        names.len(),
        names.join(", ")
    );
    let n = positions.len();
    for i in [0, n / 4, n / 2, 3 * n / 4, n - 1] {
        let p: Vec<String> = positions[i].iter().map(|x| format!("{x:7.1}")).collect();
        println!("  frame {i:>4}: {}", p.join(" "));
    }
    Ok(())
}
