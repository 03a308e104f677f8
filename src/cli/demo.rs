//! `fapstream demo`: the main job end to end on the built-in default. Builds the built-in
//! face (several people, each going neutral -> expression -> neutral), learns the generative
//! model, synthesises a new expression (mixed geometry and motion styles, caricature gamma,
//! intensity tau) through the feature-point fast path, extracts MPEG-4 FAPs frame by frame,
//! writes and re-reads them as a `.fap` file, sends them through a real UDP socket on
//! 127.0.0.1, through the COBS serial framing and through classic CAN and CAN FD
//! segmentation, checks that every link delivers exactly the frames sent, prints sizes and
//! link rates, and drives a simulated head (the firmware's device core) with the decoded
//! frames.

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use super::style_args::StyleArgs;
use anyhow::{Context, bail, ensure};
use fapstream::engine::ModelFapSource;
use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::fap::extract::ExtractOptions;
use fapstream::fap::text::{FapFile, WriteOptions, read_fap, write_fap};
use fapstream::model::{FaceModel, FitConfig, Style};
use fapstream_protocol::FapValues;
use fapstream_protocol::can::{CanKind, Reassembler, Segmenter, default_priority};
use fapstream_protocol::device::{
    self, ChannelConfig, Device, DeviceInfo, FapTerm, FapTerms, Handled, Head, HeadConfig,
    SlewLimits, TravelRange,
};
use fapstream_protocol::message::{Body, FapFrame, Header, MAX_MESSAGE_LEN, Message};
use fapstream_protocol::serial::{MAX_FRAME_LEN, SerialReceiver, encode_frame};
use fapstream_protocol::udp;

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
    /// Nominal frame rate, frames per second (timestamps and the simulated head's clock).
    #[arg(long, default_value_t = 60)]
    pub rate: u16,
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

/// Learns the model on the built-in face and synthesises `n` FAP frames of one cycle in the
/// style `style` (defaults: geometry p0/p1, motion p2/p3 when not given).
pub fn synthesise(people: usize, style: &StyleArgs, n: u16) -> anyhow::Result<Synthesised> {
    ensure!(people >= 2, "--people must be at least 2");
    let t0 = Instant::now();
    let data = builtin::try_dataset(&BuiltinOptions {
        people,
        ..Default::default()
    })
    .context("building the built-in face")?;
    println!(
        "built-in face: {} people x {} expressions x {} frames, {} vertices, {} feature points ({:.2} s)",
        data.people().len(),
        data.expressions().len(),
        data.sequences[0].frames.n_frames(),
        data.n_vertices(),
        data.features.len(),
        t0.elapsed().as_secs_f64()
    );
    let t1 = Instant::now();
    let model = FaceModel::fit(&data, &FitConfig::default()).context("fitting the model")?;
    println!(
        "model: GRBF ({} centres, thin-plate) + bilinear styles fitted in {:.2} s",
        model.config().centres,
        t1.elapsed().as_secs_f64()
    );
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

/// FapFrame messages for `frames`, one per period of `rate` Hz, sequence numbers from
/// `first_seq` (wrapping), a key frame every `rate` frames.
pub fn frame_messages(
    frames: &[FapValues],
    head_id: u8,
    rate: u16,
    first_seq: u16,
) -> Vec<Message> {
    let period_us = 1_000_000 / u32::from(rate.max(1));
    frames
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let header = Header {
                head_id,
                seq: first_seq.wrapping_add(i as u16),
                timestamp_us: (i as u32).wrapping_mul(period_us),
                from_device: false,
            };
            let key_frame = i % usize::from(rate.max(1)) == 0;
            Message::new(
                header,
                Body::FapFrame(FapFrame {
                    key_frame,
                    values: *v,
                }),
            )
        })
        .collect()
}

/// What one link did with a batch of messages.
#[derive(Debug, Clone, Default)]
pub struct LinkReport {
    /// Link name.
    pub link: String,
    /// Messages decoded at the far end, in order.
    pub received: Vec<Message>,
    /// Bytes on the link for the whole batch (framing included).
    pub bytes: usize,
    /// CAN frames (0 for other links).
    pub can_frames: usize,
    /// Wall time of the transfer (only meaningful for the UDP socket).
    pub elapsed: Duration,
}

fn encode(m: &Message) -> anyhow::Result<Vec<u8>> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m
        .encode(&mut buf)
        .map_err(|e| anyhow::anyhow!("encode seq {}: {e}", m.header.seq))?;
    Ok(buf[..n].to_vec())
}

/// Sends every message as one datagram from one socket to another on 127.0.0.1.
pub fn through_udp(msgs: &[Message]) -> anyhow::Result<LinkReport> {
    let rx = UdpSocket::bind("127.0.0.1:0").context("bind receiving UDP socket")?;
    rx.set_read_timeout(Some(Duration::from_secs(2)))?;
    let tx = UdpSocket::bind("127.0.0.1:0").context("bind sending UDP socket")?;
    let to = rx.local_addr()?;
    let mut report = LinkReport {
        link: format!("UDP 127.0.0.1:{}", to.port()),
        ..LinkReport::default()
    };
    let start = Instant::now();
    let mut buf = [0u8; udp::MAX_DATAGRAM_LEN + 1];
    for m in msgs {
        let bytes = encode(m)?;
        tx.send_to(&bytes, to).context("send datagram")?;
        let (n, _) = rx.recv_from(&mut buf).context("receive datagram")?;
        report.bytes += n;
        let got = udp::decode_datagram(&buf[..n])
            .map_err(|e| anyhow::anyhow!("decode datagram seq {}: {e}", m.header.seq))?;
        report.received.push(got);
    }
    report.elapsed = start.elapsed();
    Ok(report)
}

/// Frames every message for serial, concatenates the stream and decodes it byte stream-wise.
pub fn through_serial(msgs: &[Message]) -> anyhow::Result<LinkReport> {
    let mut stream = vec![0u8]; // leading delimiter, as a sender opening the port sends
    for m in msgs {
        let mut framed = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(m, &mut framed).map_err(|e| anyhow::anyhow!("frame: {e}"))?;
        stream.extend_from_slice(&framed[..n]);
    }
    let mut rx = SerialReceiver::new();
    let mut report = LinkReport {
        link: "serial (COBS + 0x00)".into(),
        bytes: stream.len(),
        ..LinkReport::default()
    };
    let mut rest = &stream[..];
    while !rest.is_empty() {
        let (used, got) = rx.feed(rest);
        match got {
            Some(Ok(m)) => report.received.push(m),
            Some(Err(e)) => bail!("serial receiver rejected a frame: {e}"),
            None => {}
        }
        rest = &rest[used..];
    }
    Ok(report)
}

/// Segments every message into CAN frames of `kind` and reassembles them.
pub fn through_can(msgs: &[Message], kind: CanKind) -> anyhow::Result<LinkReport> {
    let mut rx = Reassembler::<4>::new(kind);
    let mut report = LinkReport {
        link: match kind {
            CanKind::Classic => "classic CAN".into(),
            CanKind::Fd => "CAN FD".into(),
        },
        ..LinkReport::default()
    };
    for m in msgs {
        let bytes = encode(m)?;
        let seg = Segmenter::new(&bytes, default_priority(&m.body), 0, kind)
            .map_err(|e| anyhow::anyhow!("segment: {e}"))?;
        for f in seg {
            report.can_frames += 1;
            report.bytes += f.data().len();
            match rx.push(&f, 0) {
                Some(Ok(got)) => report.received.push(got),
                Some(Err(e)) => bail!("CAN reassembly failed: {e}"),
                None => {}
            }
        }
    }
    Ok(report)
}

/// The demo head's calibration: jaw, both lip corners (stretch + raise), both cheeks and
/// head pitch, servo pulse widths in µs (1000..2000, neutral 1500).
pub fn demo_channels() -> anyhow::Result<Vec<ChannelConfig>> {
    let range = TravelRange {
        min: 1000.0,
        neutral: 1500.0,
        max: 2000.0,
    };
    let limits = SlewLimits {
        max_velocity: 2000.0,
        max_acceleration: 40_000.0,
    };
    let corner = |stretch: u8, raise: u8| {
        FapTerms::new(&[
            FapTerm {
                fap: stretch,
                weight: 0.6,
            },
            FapTerm {
                fap: raise,
                weight: 0.4,
            },
        ])
    };
    let err = |e| anyhow::anyhow!("demo calibration: {e:?}");
    Ok(vec![
        ChannelConfig::new(FapTerms::one(3), range, limits).with_gain(1.5),
        ChannelConfig::new(corner(6, 12).map_err(err)?, range, limits).with_gain(1.2),
        ChannelConfig::new(corner(7, 13).map_err(err)?, range, limits)
            .with_gain(1.2)
            .with_inverted(true),
        ChannelConfig::new(FapTerms::one(41), range, limits),
        ChannelConfig::new(FapTerms::one(42), range, limits).with_inverted(true),
        ChannelConfig::new(FapTerms::one(48), range, limits).with_gain(0.05),
    ])
}

/// Plays `msgs` into a simulated head at `rate` Hz of simulated time; returns the positions
/// after each frame.
pub fn drive_head(msgs: &[Message], head_id: u8, rate: u16) -> anyhow::Result<Vec<Vec<f32>>> {
    let channels = demo_channels()?;
    let head = Head::<8>::new(&channels, HeadConfig::default())
        .map_err(|e| anyhow::anyhow!("demo head: {e:?}"))?;
    let mut dev = Device::new(head, DeviceInfo::new(head_id));
    let period_us = 1_000_000 / u64::from(rate.max(1));
    let mut out = Vec::with_capacity(msgs.len());
    for (i, m) in msgs.iter().enumerate() {
        let now = i as u64 * period_us;
        let handled = dev.handle(m, now);
        ensure!(
            matches!(handled, Handled::Frame(device::ApplyOutcome::Applied)),
            "frame {i} not applied: {handled:?}"
        );
        dev.head_mut().tick(now + period_us - 1);
        out.push(dev.head().positions().collect());
    }
    // Telemetry goes back through the same encoder.
    let page = Body::Telemetry(dev.telemetry());
    let t = dev.message(page, 0);
    let bytes = encode(&t)?;
    ensure!(
        Message::decode(&bytes).as_ref() == Ok(&t),
        "telemetry round trip"
    );
    Ok(out)
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    ensure!(args.frames > 0, "--frames must be at least 1");
    ensure!(args.rate > 0, "--rate must be at least 1");
    let synth = synthesise(args.people, &args.style, args.frames)?;
    let values = synth.frames;
    let text_bytes = through_fap_text(&values, f64::from(args.rate))?;
    println!(
        "  .fap text              {} frames written and re-read equal, {text_bytes} bytes",
        values.len()
    );
    // Start just below the wrap so the demo crosses 65535 -> 0.
    let msgs = frame_messages(&values, args.head_id, args.rate, 65_535 - args.frames / 2);
    println!(
        "streaming {} FapFrames at {} Hz to head {} ({:.0} µs of a {:.0} µs frame period spent synthesising)",
        msgs.len(),
        args.rate,
        args.head_id,
        synth.per_frame.as_secs_f64() * 1e6,
        1e6 / f64::from(args.rate)
    );

    let reports = [
        through_udp(&msgs)?,
        through_serial(&msgs)?,
        through_can(&msgs, CanKind::Classic)?,
        through_can(&msgs, CanKind::Fd)?,
    ];
    for r in &reports {
        ensure!(
            r.received == msgs,
            "{}: decoded frames differ from the frames sent",
            r.link
        );
        let frames = if r.can_frames > 0 {
            format!(", {} CAN frames", r.can_frames)
        } else {
            String::new()
        };
        println!(
            "  {:<22} {} frames decoded equal, {} bytes ({:.1} per frame{frames}){}",
            r.link,
            r.received.len(),
            r.bytes,
            r.bytes as f64 / msgs.len() as f64,
            if r.link.starts_with("UDP") {
                format!(
                    ", {:.1} µs per round trip",
                    r.elapsed.as_secs_f64() * 1e6 / msgs.len() as f64
                )
            } else {
                String::new()
            }
        );
    }

    println!("link budget (PROTOCOL.md §8), highest frame rate for one head:");
    for (name, values) in [
        ("full frame, 66 FAPs", budget::full_frame()),
        ("typical smile, 30 FAPs", budget::smile()),
    ] {
        let m = Message::new(
            Header::default(),
            Body::FapFrame(FapFrame {
                key_frame: true,
                values,
            }),
        );
        let len = m.encoded_len();
        let mut framed = [0u8; MAX_FRAME_LEN];
        let serial_len = encode_frame(&m, &mut framed).map_err(|e| anyhow::anyhow!("{e}"))?;
        let s = budget::serial(serial_len, 115_200);
        let c = budget::can_classic(len, 1_000_000);
        let f = budget::can_fd(len, 1_000_000, 5_000_000);
        println!(
            "  {name:<24} {len} B message; serial 115200: {serial_len} B, {:.0}/s; \
             CAN 1M: {} frames, {:.0}/s; CAN FD 1M/5M: {} frames, {:.0}/s",
            s.max_rate_hz.floor(),
            c.frames,
            c.max_rate_hz.floor(),
            f.frames,
            f.max_rate_hz.floor()
        );
    }

    let positions = drive_head(&reports[1].received, args.head_id, args.rate)?;
    println!(
        "simulated head (device core, 6 servo channels in µs: jaw, L/R lip corner, L/R cheek, head pitch):"
    );
    let n = positions.len();
    for i in [0, n / 4, n / 2, 3 * n / 4, n - 1] {
        let p: Vec<String> = positions[i].iter().map(|x| format!("{x:7.1}")).collect();
        println!("  frame {i:>4}: {}", p.join(" "));
    }
    Ok(())
}

/// The frames and the link arithmetic of `PROTOCOL.md` §8, for the demo's budget table.
mod budget {
    use fapstream_protocol::FapValues;
    use fapstream_protocol::can::CanKind;

    /// What one message costs on one link.
    pub struct LinkCost {
        /// CAN frames (1 for serial).
        pub frames: usize,
        /// Highest rate of such messages the link carries, per second.
        pub max_rate_hz: f64,
    }

    /// All 66 low-level FAPs, translational at ±1000 FAPU, angular at ±60000 (§8).
    pub fn full_frame() -> FapValues {
        let mut v = FapValues::default();
        for fap in 3..=68usize {
            let sign = if fap % 2 == 0 { 1 } else { -1 };
            let angular = [23, 24, 25, 26, 47, 48, 49, 50].contains(&fap);
            v.set(fap, sign * if angular { 60_000 } else { 1000 });
        }
        v
    }

    /// The 30 FAPs of a full smile (§8).
    pub fn smile() -> FapValues {
        const SMILE: [(usize, i32); 30] = [
            (3, 120),
            (4, -50),
            (5, -100),
            (6, 300),
            (7, 300),
            (8, -60),
            (9, -60),
            (10, -80),
            (11, -80),
            (12, 250),
            (13, 250),
            (19, 60),
            (20, 60),
            (21, 150),
            (22, 150),
            (33, 40),
            (34, 40),
            (41, 200),
            (42, 200),
            (48, -3000),
            (51, -60),
            (52, -110),
            (53, 320),
            (54, 320),
            (55, -70),
            (56, -70),
            (57, -90),
            (58, -90),
            (59, 270),
            (60, 270),
        ];
        let mut v = FapValues::default();
        for (fap, value) in SMILE {
            v.set(fap, value);
        }
        v
    }

    /// A serial frame of `framed_len` bytes at `baud`, 8N1.
    pub fn serial(framed_len: usize, baud: u32) -> LinkCost {
        LinkCost {
            frames: 1,
            max_rate_hz: f64::from(baud) / (10.0 * framed_len as f64),
        }
    }

    /// Worst-case stuff bits over `n` stuffed bits.
    fn stuff(n: usize) -> usize {
        n.saturating_sub(1) / 4
    }

    /// Data lengths of the frames of a `len`-byte message.
    fn frame_lens(len: usize, kind: CanKind) -> impl Iterator<Item = usize> {
        let per = kind.payload_per_frame();
        let count = kind.frame_count(len);
        (0..count).map(move |i| {
            if i + 1 < count {
                per + 1
            } else {
                kind.frame_len(len - i * per + 1)
            }
        })
    }

    /// A `len`-byte message on classic CAN at `bitrate`.
    pub fn can_classic(len: usize, bitrate: u32) -> LinkCost {
        let bits: usize = frame_lens(len, CanKind::Classic)
            .map(|n| 67 + 8 * n + stuff(54 + 8 * n))
            .sum();
        LinkCost {
            frames: CanKind::Classic.frame_count(len),
            max_rate_hz: f64::from(bitrate) / bits as f64,
        }
    }

    /// A `len`-byte message on CAN FD at `nominal` / `data` bit/s.
    pub fn can_fd(len: usize, nominal: u32, data: u32) -> LinkCost {
        let t: f64 = frame_lens(len, CanKind::Fd)
            .map(|n| {
                let crc = if n <= 16 { 17 } else { 21 };
                let dynamic = 5 + 8 * n;
                let fixed = 4 + crc;
                let d = dynamic + stuff(dynamic) + fixed + fixed.div_ceil(4);
                (36 + stuff(36) + 13) as f64 / f64::from(nominal) + d as f64 / f64::from(data)
            })
            .sum();
        LinkCost {
            frames: CanKind::Fd.frame_count(len),
            max_rate_hz: 1.0 / t,
        }
    }
}
