//! `fapstream sim --listen ADDR`: a simulated head on a real link, for a real host (another
//! fapstream process, or firmware test tools) to talk to.
//!
//! The bridge reads the real link (a UDP socket, one end of a pty pair or any serial port, a
//! SocketCAN interface), checks the framing with the protocol crate's receivers, and hands
//! the bytes of every message, exactly as the host sent them (a signature covers the bytes,
//! `PROTOCOL.md` §10), to a [`RealTimeSim`]: a simulated link (`--link`, perfect by default)
//! in front of a simulated head running the firmware's device core. What the head sends back
//! (its Hello in answer to the host's, Telemetry at the profile's rate; signed when it holds
//! a key, `--keyfile`) crosses the simulated return link and is written to the real link as
//! sent, to the address the host sent from. A status line
//! is drawn on stderr when it is a terminal; the JSON (or text) summary is printed at the end
//! (`--duration`, or Ctrl-C: the binary turns SIGINT/SIGTERM into a stop flag).

use std::io::{IsTerminal, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use fapstream::link::keyfile;
use fapstream::sim::head::HeadOptions;
use fapstream::sim::link::spec::parse_duration_us;
use fapstream::sim::{LinkSpec, Profile, RealTimeSim};
use fapstream_protocol::serial::{MAX_FRAME_LEN, SerialReceiver, frame_bytes};
use fapstream_protocol::udp;
use serde::Serialize;

/// After a stop, how long the link must be quiet before the summary is read, in steps of
/// [`DRAIN_STEP`], and the bound on that drain.
const DRAIN_QUIET: Duration = Duration::from_millis(20);
const DRAIN_STEP: Duration = Duration::from_millis(2);
const DRAIN_LIMIT: Duration = Duration::from_millis(500);

/// The profile used without `--profile`: the minimal 3-servo head.
const DEFAULT_PROFILE: &str = include_str!("../../examples/heads/head3.toml");

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where to listen: udp://HOST:PORT, serial:///dev/pts/N[?baud=115200], can://IFACE.
    #[arg(long)]
    pub listen: String,
    /// The head's calibration profile (default: examples/heads/head3.toml, built in).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Faults between the real link and the head, as for `trial --link` (default: none).
    #[arg(long, default_value = "")]
    pub link: String,
    /// Stop after this long, e.g. 10s (default: run until Ctrl-C).
    #[arg(long)]
    pub duration: Option<String>,
    /// Seed of the simulated link's random choices.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the summary at the end as JSON.
    #[arg(long)]
    pub json: bool,
    /// A signing key file (as for `keyfile=` of a link address; mode 0600): the head then
    /// requires every Hello, frame and command signed with it, rejects and counts the rest
    /// (`auth_rejected`), and signs what it sends.
    #[arg(long)]
    pub keyfile: Option<PathBuf>,
    /// Where the keyed head keeps its replay floor (`PROTOCOL.md` §10.4 P4), so a restarted
    /// head rejects replays of what it took before; default: the key file's path with
    /// `.floor` appended. Only with `--keyfile`.
    #[arg(long, requires = "keyfile")]
    pub floor_file: Option<PathBuf>,
    /// Run the time-sync exchange with the host (`PROTOCOL.md` §11.1): the summary then
    /// shows the head's clock offset and round trip.
    #[arg(long)]
    pub time_sync: bool,
}

/// Where the bridge listens.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Listen {
    /// A UDP socket bound to this address.
    Udp(SocketAddr),
    /// A serial device (a pty end or a real port) at `baud`.
    Serial {
        /// Device path.
        path: String,
        /// Baud rate.
        baud: u32,
    },
    /// A SocketCAN interface.
    Can(String),
}

/// Parses `udp://127.0.0.1:9000`, `serial:///dev/pts/3?baud=115200`, `can://vcan0`.
pub fn parse_listen(s: &str) -> anyhow::Result<Listen> {
    if let Some(rest) = s.strip_prefix("udp://") {
        let addr: SocketAddr = rest.parse().with_context(|| {
            format!("--listen {s}: {rest:?} is not HOST:PORT (e.g. 127.0.0.1:9000)")
        })?;
        return Ok(Listen::Udp(addr));
    }
    if let Some(rest) = s.strip_prefix("serial://") {
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        if path.is_empty() {
            bail!("--listen {s}: no device path (e.g. serial:///dev/pts/3)");
        }
        let mut baud = 115_200;
        for kv in query.split('&').filter(|q| !q.is_empty()) {
            match kv.split_once('=') {
                Some(("baud", v)) => {
                    baud =
                        v.parse().ok().filter(|&b| b > 0).with_context(|| {
                            format!("--listen {s}: baud={v} is not a baud rate")
                        })?;
                }
                _ => bail!("--listen {s}: unknown option {kv:?} (baud=N)"),
            }
        }
        return Ok(Listen::Serial {
            path: path.to_string(),
            baud,
        });
    }
    if let Some(iface) = s.strip_prefix("can://") {
        if iface.is_empty() || iface.contains(['/', '?']) {
            bail!("--listen {s}: expected can://IFACE (e.g. can://vcan0)");
        }
        return Ok(Listen::Can(iface.to_string()));
    }
    bail!("--listen {s}: use udp://HOST:PORT, serial:///dev/PATH or can://IFACE")
}

/// Counters of the real link.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RealLinkStats {
    /// The address listened on.
    pub listen: String,
    /// Messages received whole from the real link (their bytes handed to the head, whose
    /// receiver and signature check judge them).
    pub messages_received: u64,
    /// Frames, datagrams or transfers the real link's receiver rejected.
    pub rejected: u64,
    /// Messages written back to the real link.
    pub messages_sent: u64,
    /// Write errors on the real link.
    pub write_errors: u64,
    /// The last host address (UDP).
    pub peer: Option<String>,
}

/// The summary printed at the end.
#[derive(Serialize)]
struct BridgeSummary {
    real_link: RealLinkStats,
    #[serde(flatten)]
    sim: fapstream::sim::realtime::RealTimeSummary,
}

/// One real link end.
enum Port {
    Udp {
        socket: UdpSocket,
        peer: Option<SocketAddr>,
    },
    Serial {
        port: Box<dyn serialport::SerialPort>,
        rx: Box<SerialReceiver>,
    },
    Can(Box<super::sim_can::CanPort>),
}

impl Port {
    fn open(listen: &Listen) -> anyhow::Result<Port> {
        Ok(match listen {
            Listen::Udp(addr) => {
                let socket =
                    UdpSocket::bind(addr).with_context(|| format!("binding udp://{addr}"))?;
                Port::Udp { socket, peer: None }
            }
            Listen::Serial { path, baud } => {
                let port = serialport::new(path, *baud)
                    .timeout(Duration::from_millis(5))
                    .open()
                    .with_context(|| format!("opening serial://{path}"))?;
                Port::Serial {
                    port,
                    rx: Box::default(),
                }
            }
            Listen::Can(iface) => Port::Can(Box::new(super::sim_can::CanPort::open(iface)?)),
        })
    }

    /// Waits up to `wait` for data and pushes the bytes of every whole message (header, body,
    /// CRC and signature, as sent) to `out`.
    fn receive(
        &mut self,
        wait: Duration,
        out: &mut Vec<Vec<u8>>,
        stats: &mut RealLinkStats,
    ) -> anyhow::Result<()> {
        let before = out.len();
        let wait = wait.max(Duration::from_micros(200));
        match self {
            Port::Udp { socket, peer } => {
                socket.set_read_timeout(Some(wait))?;
                let mut buf = [0u8; udp::MAX_DATAGRAM_LEN + 1];
                match socket.recv_from(&mut buf) {
                    Ok((n, from)) => match udp::decode_datagram(&buf[..n]) {
                        Ok(_) => {
                            *peer = Some(from);
                            stats.peer = Some(from.to_string());
                            out.push(buf[..n].to_vec());
                        }
                        Err(_) => stats.rejected += 1,
                    },
                    Err(e) if is_timeout(&e) => {}
                    Err(e) => return Err(e).context("receiving a datagram"),
                }
            }
            Port::Serial { port, rx } => {
                port.set_timeout(wait)?;
                let mut buf = [0u8; 512];
                match port.read(&mut buf) {
                    Ok(n) => {
                        let mut rest = &buf[..n];
                        while !rest.is_empty() {
                            let (used, got) = rx.feed(rest);
                            match got {
                                Some(Ok(_)) => out.push(rx.last_message_bytes().to_vec()),
                                Some(Err(_)) => stats.rejected += 1,
                                None => {}
                            }
                            rest = &rest[used.max(1).min(rest.len())..];
                        }
                    }
                    Err(e) if is_timeout(&e) => {}
                    Err(e) => return Err(e).context("reading the serial port"),
                }
            }
            Port::Can(port) => port.receive(wait, out, stats)?,
        }
        stats.messages_received += (out.len() - before) as u64;
        Ok(())
    }

    /// Writes the bytes of one message, as the head sent them, to the real link (to the last
    /// host address for UDP; COBS-framed on serial; one transfer on CAN).
    fn send(&mut self, message: &[u8], stats: &mut RealLinkStats) {
        let ok = match self {
            Port::Udp { socket, peer } => match peer {
                Some(to) => socket.send_to(message, *to).is_ok(),
                None => return,
            },
            Port::Serial { port, .. } => {
                let mut buf = [0u8; MAX_FRAME_LEN];
                frame_bytes(message, &mut buf)
                    .ok()
                    .is_some_and(|n| port.write_all(&buf[..n]).is_ok())
            }
            Port::Can(port) => port.send(message),
        };
        if ok {
            stats.messages_sent += 1;
        } else {
            stats.write_errors += 1;
        }
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock
            | std::io::ErrorKind::TimedOut
            | std::io::ErrorKind::Interrupted
    )
}

/// Runs the subcommand until `--duration` ends or `stop` is set (Ctrl-C).
pub fn run(args: Args, stop: &AtomicBool) -> anyhow::Result<()> {
    let listen = parse_listen(&args.listen)?;
    let spec = LinkSpec::parse(&args.link)?;
    let resolve = super::trial::fap_by_name;
    let profile = match &args.profile {
        Some(p) => Profile::load(p, &resolve)?,
        None => Profile::parse(
            DEFAULT_PROFILE,
            "examples/heads/head3.toml (built in)",
            &resolve,
        )?,
    };
    let duration = match &args.duration {
        Some(d) => Some(Duration::from_micros(
            parse_duration_us("--duration", d).map_err(|e| anyhow::anyhow!(e.message))?,
        )),
        None => None,
    };
    let key = match &args.keyfile {
        // The error names the file and its fault once (its source is part of its text).
        Some(p) => Some(keyfile::load(p, None).map_err(|e| anyhow::anyhow!("--keyfile: {e}"))?),
        None => None,
    };
    let options = HeadOptions {
        key: key.as_ref().map(keyfile::LinkKey::signing_key),
        time_sync: args.time_sync,
        floor_file: args.keyfile.as_ref().map(|k| {
            args.floor_file.clone().unwrap_or_else(|| {
                let mut p = k.clone().into_os_string();
                p.push(".floor");
                PathBuf::from(p)
            })
        }),
    };
    let mut port = Port::open(&listen)?;
    let mut sim = RealTimeSim::with_options(profile, spec, args.seed, options)?;
    let mut stats = RealLinkStats {
        listen: args.listen.clone(),
        ..RealLinkStats::default()
    };
    let status = std::io::stderr().is_terminal();
    let start = Instant::now();
    let mut last_status = Instant::now();
    let mut incoming = Vec::new();
    let mut outgoing = Vec::new();
    eprintln!(
        "sim: head {:?} (id {}, {} channels{}) listening on {}",
        sim.head().profile().name,
        sim.head().profile().head_id,
        sim.head().profile().channels.len(),
        match &key {
            Some(k) => format!(", signing required, key id {}", k.key_id),
            None => String::new(),
        },
        args.listen
    );
    while !stop.load(Ordering::Relaxed) && duration.is_none_or(|d| start.elapsed() < d) {
        let now = sim.now_us();
        let wait =
            Duration::from_micros(sim.next_wakeup_us().saturating_sub(now).clamp(200, 20_000));
        incoming.clear();
        port.receive(wait, &mut incoming, &mut stats)?;
        for bytes in &incoming {
            // The simulated link carries any bytes the real one delivered whole; should it
            // refuse some, they are lost as on a real link.
            let _ = sim.send_bytes_to_head(bytes);
        }
        outgoing.clear();
        sim.poll_bytes(&mut outgoing);
        for m in &outgoing {
            port.send(m, &mut stats);
        }
        if status && last_status.elapsed() >= Duration::from_millis(250) {
            last_status = Instant::now();
            let s = sim.summary();
            eprint!(
                "\r\x1b[2K{:7.1} s  in {}  applied {}  rejected {}  auth rejected {}  watchdog {}  mode {}  telemetry {}",
                s.elapsed_ms / 1e3,
                stats.messages_received,
                s.frames_applied,
                s.frames_corrupted_detected + stats.rejected,
                s.auth_rejected,
                s.watchdog_trips,
                s.mode,
                s.telemetry_sent
            );
            let _ = std::io::stderr().flush();
        }
    }
    // Stopped: what the host sent just before (its neutral frames at shutdown) may still be
    // in the socket, the tty or the CAN queue. Take it in, until the link has been quiet for a
    // few ms (bounded), and let it cross the simulated link before the figures are read.
    let settle_until = Instant::now() + DRAIN_LIMIT;
    let mut quiet = Duration::ZERO;
    while quiet < DRAIN_QUIET && Instant::now() < settle_until {
        incoming.clear();
        port.receive(DRAIN_STEP, &mut incoming, &mut stats)?;
        if incoming.is_empty() {
            quiet += DRAIN_STEP;
        } else {
            quiet = Duration::ZERO;
        }
        for bytes in &incoming {
            let _ = sim.send_bytes_to_head(bytes);
        }
        outgoing.clear();
        sim.poll_bytes(&mut outgoing);
        for m in &outgoing {
            port.send(m, &mut stats);
        }
    }
    if status {
        eprintln!();
    }
    let summary = BridgeSummary {
        real_link: stats,
        sim: sim.summary(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        let s = &summary.sim;
        println!(
            "sim: {:.1} s, {} messages in ({} frames), {} applied, {} rejected by the head ({} by signature), {} corrupted and {} stale applied, {} watchdog trips, {} Hellos answered, {} telemetry sent, clock {}",
            s.elapsed_ms / 1e3,
            summary.real_link.messages_received,
            s.frames_in,
            s.frames_applied,
            s.frames_corrupted_detected,
            s.auth_rejected,
            s.frames_corrupted_applied,
            s.frames_stale_applied,
            s.watchdog_trips,
            s.hellos_answered,
            s.telemetry_sent,
            match (s.clock_offset_us, s.clock_rtt_us) {
                (Some(o), Some(r)) => format!("offset {o} us (rtt {r} us)"),
                _ => "not synchronised".to_string(),
            }
        );
    }
    Ok(())
}
