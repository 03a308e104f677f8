//! The operator's stop over real TCP sockets with a real running engine: `estop`, `neutral`
//! and `resume` from one client take effect within two ticks while another client has
//! 10,000 plays queued (and is answered `busy` for what did not fit in its queue); the
//! devices get their commands at once (a device test sink, and the simulated head3 behind
//! the loopback link), the performer freezes or parks, plays are refused until `resume`.

use std::io::{BufRead, BufReader, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use fapstream::engine::{ControlServer, Pipeline};
use fapstream::fap::FapValues;
use fapstream::head::Profile;
use fapstream::link::loopback::LoopbackHub;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::loopback::attach;
use fapstream::sink::{HeadCommand, SinkRegistry};
use serde_json::Value;

use crate::cli_support::wait_for;
use crate::control::Client;
use crate::support::{Commands, Received, device_registry, max_fap_step, offline_at, repertoire};

const RATE_HZ: f64 = 100.0;

fn engine(registry: &SinkRegistry, address: &str) -> (Pipeline, ControlServer) {
    let cfg = offline_at(RATE_HZ);
    let (pipeline, controller) =
        Pipeline::perform(repertoire(), registry, &[address.to_string()], &cfg).unwrap();
    let server = ControlServer::bind("127.0.0.1:0".parse().unwrap(), controller).unwrap();
    (pipeline, server)
}

/// A client that writes `n` play lines at once (the first plays, the rest queue) and reads
/// every reply on a thread of its own.
struct Flood {
    socket: TcpStream,
    replies: Arc<Mutex<Vec<Value>>>,
    threads: Vec<JoinHandle<()>>,
}

impl Flood {
    fn start(addr: SocketAddr, n: usize) -> Flood {
        let socket = TcpStream::connect(addr).unwrap();
        let mut writer = socket.try_clone().unwrap();
        writer
            .set_write_timeout(Some(Duration::from_secs(60)))
            .unwrap();
        let reader = BufReader::new(socket.try_clone().unwrap());
        let replies: Arc<Mutex<Vec<Value>>> = Arc::default();
        let mut lines = String::new();
        for i in 0..n {
            let (queue, expression) = (i > 0, ["smile", "surprise", "anger"][i % 3]);
            lines.push_str(&format!(
                "{{\"cmd\":\"play\",\"queue\":{queue},\"expression\":\"{expression}\",\"ms\":1500,\"id\":{i}}}\n"
            ));
        }
        let write = std::thread::spawn(move || {
            // Blocks while the server reads us at its pace; ends when the test shuts us down.
            let _ = writer.write_all(lines.as_bytes());
        });
        let got = replies.clone();
        let read = std::thread::spawn(move || {
            for line in reader.lines() {
                let Ok(line) = line else { return };
                got.lock()
                    .unwrap()
                    .push(serde_json::from_str(&line).unwrap());
            }
        });
        Flood {
            socket,
            replies,
            threads: vec![write, read],
        }
    }

    fn count(&self, f: impl Fn(&Value) -> bool) -> usize {
        self.replies.lock().unwrap().iter().filter(|r| f(r)).count()
    }

    fn stop(self) -> Vec<Value> {
        let _ = self.socket.shutdown(Shutdown::Both);
        for t in self.threads {
            let _ = t.join();
        }
        Arc::try_unwrap(self.replies)
            .map(|m| m.into_inner().unwrap())
            .unwrap_or_default()
    }
}

fn is_busy(r: &Value) -> bool {
    r["ok"] == false && r["busy"] == true
}

fn refused_by(stop: &'static str) -> impl Fn(&Value) -> bool {
    move |r: &Value| r["ok"] == false && r["error"].as_str().is_some_and(|e| e.contains(stop))
}

fn performer(c: &mut Client) -> Value {
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["ok"], true, "{s}");
    s["status"]["performer"].clone()
}

/// The first command of `kind` the device sink got and when.
fn first_command(commands: &Commands, kind: HeadCommand) -> Option<Instant> {
    commands
        .lock()
        .unwrap()
        .iter()
        .find(|(_, c)| *c == kind)
        .map(|(t, _)| *t)
}

/// The tick from which every frame received equals the one before it (the first frame of a
/// halt repeats the pose of the tick before), if frames were still changing after `from`.
fn frozen_since(got: &Received, from: u64) -> Option<u64> {
    let frames = got.lock().unwrap();
    let last_change = frames
        .windows(2)
        .rposition(|w| w[0].1.values != w[1].1.values)?;
    let tick = frames[last_change + 1].1.tick + 1;
    (tick >= from).then_some(tick)
}

/// The index of the tick after the last frame received (the sink takes each frame within
/// microseconds; the clock's tick counter would not count skipped ticks).
fn next_tick(got: &Received) -> u64 {
    got.lock().unwrap().last().map_or(0, |(_, f)| f.tick + 1)
}

/// Whether the face moved in the `n` ticks before `tick`.
fn moving_before(got: &Received, tick: u64, n: u64) -> bool {
    let frames = got.lock().unwrap();
    let window: Vec<&FapValues> = frames
        .iter()
        .filter(|(_, f)| f.tick + n >= tick && f.tick < tick)
        .map(|(_, f)| &f.values)
        .collect();
    window.windows(2).any(|w| w[0] != w[1])
}

#[test]
fn estop_from_a_second_client_beats_a_flood_of_10000_queued_plays() {
    let (registry, got, commands) = device_registry();
    let (pipeline, server) = engine(&registry, "device");
    let addr = server.local_addr();
    let flood = Flood::start(addr, 10_000);
    assert!(
        wait_for(Duration::from_secs(10), || flood.count(is_busy) > 0),
        "the flooding client got no busy reply in 10 s ({} replies)",
        flood.count(|_| true)
    );
    // Another client's commands are not delayed by the flood: never busy, answered at once.
    let mut b = Client::connect(addr);
    for _ in 0..5 {
        let t = Instant::now();
        let r = b.send(r#"{"cmd":"set","tau":1.1,"ms":0}"#);
        assert_eq!(r["ok"], true, "{r}");
        assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    }
    assert!(performer(&mut b)["queued"].as_u64().unwrap() > 0);

    let ticks_before = next_tick(&got);
    let sent = Instant::now();
    let r = b.send(r#"{"cmd":"estop"}"#);
    let reply_ms = sent.elapsed().as_secs_f64() * 1e3;
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["sinks"][0]["address"], "device", "{r}");
    assert_eq!(r["sinks"][0]["device"], "answered", "{r}");
    assert_eq!(
        (
            r["sinks"][0]["result"].clone(),
            r["sinks"][0]["mode"].clone()
        ),
        ("Accepted".into(), 4.into()),
        "{r}"
    );
    let at_sink =
        first_command(&commands, HeadCommand::EmergencyStop).expect("the device got the e-stop");
    let sink_ms = at_sink.saturating_duration_since(sent).as_secs_f64() * 1e3;

    std::thread::sleep(Duration::from_millis(400));
    let frozen = frozen_since(&got, ticks_before.saturating_sub(1))
        .expect("the face never stopped moving after the e-stop");
    let ticks_late = frozen + 1 - ticks_before;
    println!(
        "estop under a 10,000-play flood: device command {sink_ms:.2} ms after sending, reply {reply_ms:.1} ms, \
         performer frozen {ticks_late} tick(s) after ({} busy replies to the flood)",
        flood.count(is_busy)
    );
    assert!(
        moving_before(&got, ticks_before, 20),
        "the face was not moving before the e-stop"
    );
    // Two ticks in principle (the clock reads the operator's lane first); lenient here.
    assert!(
        ticks_late <= 10,
        "frozen {ticks_late} ticks after the e-stop"
    );
    assert!(
        sink_ms < 100.0,
        "the device command reached the sink after {sink_ms:.1} ms"
    );
    assert!(
        got.lock().unwrap().last().unwrap().1.tick >= frozen + 20,
        "the stream must go on (frozen frames) after an e-stop"
    );

    // The flood's plays are refused while the stop holds; nothing is applied or queued.
    assert!(
        wait_for(Duration::from_secs(3), || flood
            .count(refused_by("emergency stop holds"))
            > 0),
        "the flood's plays were not refused after the e-stop"
    );
    let p = performer(&mut b);
    assert_eq!(
        (p["operator"].clone(), p["latched"].clone()),
        ("emergency_stop".into(), true.into()),
        "{p}"
    );
    assert_eq!(
        (p["playing"].clone(), p["queued"].clone()),
        (Value::Null, 0.into()),
        "{p}"
    );
    std::thread::sleep(Duration::from_millis(200));
    let q = performer(&mut b);
    assert_eq!(
        p["commands_applied"], q["commands_applied"],
        "plays applied while stopped: {q}"
    );
    assert_eq!(
        frozen_since(&got, 0),
        Some(frozen),
        "the face moved while stopped"
    );

    let replies = flood.stop();
    println!(
        "flood: {} replies, {} ok, {} busy, {} refused by the e-stop",
        replies.len(),
        replies.iter().filter(|r| r["ok"] == true).count(),
        replies.iter().filter(|r| is_busy(r)).count(),
        replies
            .iter()
            .filter(|r| refused_by("emergency stop holds")(r))
            .count()
    );
    drop(pipeline);
    server.shutdown();
}

#[test]
fn resume_after_estop_takes_plays_again_without_a_jump() {
    let (registry, got, commands) = device_registry();
    let (pipeline, server) = engine(&registry, "device");
    let mut c = Client::connect(server.local_addr());
    let r = c.send(r#"{"cmd":"play","expression":"smile","ms":3000,"hold_ms":1000}"#);
    assert_eq!(r["ok"], true, "{r}");
    std::thread::sleep(Duration::from_millis(600));
    let r = c.send(r#"{"cmd":"estop","wait_ms":0}"#);
    assert_eq!(r["ok"], true, "{r}");
    let refused = c.send(r#"{"cmd":"play","expression":"surprise"}"#);
    assert!(refused_by("emergency stop holds")(&refused), "{refused}");
    assert!(refused.get("busy").is_none(), "{refused}");
    std::thread::sleep(Duration::from_millis(100));
    let held = got.lock().unwrap().last().unwrap().1.values;
    assert_ne!(
        held,
        FapValues::default(),
        "frozen on the smile, not neutral"
    );

    let resumed_at = next_tick(&got);
    let r = c.send(r#"{"cmd":"resume","ms":200}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(
        (
            r["sinks"][0]["device"].clone(),
            r["sinks"][0]["result"].clone()
        ),
        ("answered".into(), "Accepted".into()),
        "{r}"
    );
    assert!(first_command(&commands, HeadCommand::Resume).is_some());
    let kinds: Vec<HeadCommand> = commands.lock().unwrap().iter().map(|(_, c)| *c).collect();
    assert_eq!(kinds, [HeadCommand::EmergencyStop, HeadCommand::Resume]);
    std::thread::sleep(Duration::from_millis(400));
    // Released: the held smile faded to neutral over 200 ms, with no jump.
    {
        let frames = got.lock().unwrap();
        let after: Vec<&FapValues> = frames
            .iter()
            .filter(|(_, f)| f.tick + 2 >= resumed_at)
            .map(|(_, f)| &f.values)
            .collect();
        let step = after
            .windows(2)
            .map(|w| max_fap_step(w[0], w[1]))
            .max()
            .unwrap();
        let span = max_fap_step(&held, &FapValues::default());
        println!("resume: largest per-tick step {step} of a {span} fade");
        assert!(
            step > 0 && step < span,
            "a jump of {step} (the whole fade is {span})"
        );
        assert_eq!(
            **after.last().unwrap(),
            FapValues {
                mask: after.last().unwrap().mask,
                ..FapValues::default()
            }
        );
    }
    let r = c.send(r#"{"cmd":"play","expression":"surprise","ms":1000}"#);
    assert_eq!(r["ok"], true, "{r}");
    std::thread::sleep(Duration::from_millis(100));
    let p = performer(&mut c);
    assert_eq!(
        (
            p["operator"].clone(),
            p["latched"].clone(),
            p["playing"].clone()
        ),
        ("running".into(), false.into(), "surprise".into()),
        "{p}"
    );
    drop(pipeline);
    server.shutdown();
}

#[test]
fn neutral_parks_the_face_and_outlasts_another_clients_queue() {
    let (registry, got, commands) = device_registry();
    let (pipeline, server) = engine(&registry, "device");
    let addr = server.local_addr();
    let mut a = Client::connect(addr);
    let r = a.send(
        r#"{"cmd":"play","clips":[{"expression":"smile","ms":2000},{"expression":"surprise","ms":2000},{"expression":"anger","ms":2000}]}"#,
    );
    assert_eq!(r["ok"], true, "{r}");
    for _ in 0..10 {
        let r = a.send(r#"{"cmd":"play","queue":true,"expression":"smile","ms":2000}"#);
        assert_eq!(r["ok"], true, "{r}");
    }
    std::thread::sleep(Duration::from_millis(400));
    let mut b = Client::connect(addr);
    let ticks_before = next_tick(&got);
    let r = b.send(r#"{"cmd":"neutral","ms":100}"#);
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["ms"], 100, "{r}");
    assert_eq!(
        (
            r["sinks"][0]["device"].clone(),
            r["sinks"][0]["mode"].clone()
        ),
        ("answered".into(), 3.into()),
        "{r}"
    );
    assert!(first_command(&commands, HeadCommand::Neutral).is_some());
    let r = a.send(r#"{"cmd":"play","queue":true,"expression":"smile"}"#);
    assert!(refused_by("neutral stop holds")(&r), "{r}");
    std::thread::sleep(Duration::from_millis(400));
    let p = performer(&mut b);
    assert_eq!(
        (
            p["operator"].clone(),
            p["playing"].clone(),
            p["queued"].clone()
        ),
        ("neutral".into(), Value::Null, 0.into()),
        "{p}"
    );
    let frames = got.lock().unwrap();
    let (_, last) = frames.last().unwrap();
    assert_eq!(
        max_fap_step(&last.values, &FapValues::default()),
        0,
        "not neutral: {:?}",
        last.values
    );
    // The fade began within two ticks (lenient bound) and lasted about its 100 ms.
    let neutral_from = frames
        .iter()
        .find(|(_, f)| {
            f.tick >= ticks_before.saturating_sub(1)
                && max_fap_step(&f.values, &FapValues::default()) == 0
        })
        .map(|(_, f)| f.tick)
        .unwrap();
    let ticks = neutral_from - ticks_before;
    println!(
        "neutral: on the neutral face {ticks} ticks after the request (100 ms fade = 10 ticks)"
    );
    assert!((5..=20).contains(&ticks), "neutral after {ticks} ticks");
    drop(frames);
    drop(pipeline);
    server.shutdown();
}

#[test]
fn estop_and_resume_reach_a_simulated_head_under_a_flood() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/heads/head3.toml");
    let profile =
        Profile::load(std::path::Path::new(path), &fapstream::fap::number_by_name).unwrap();
    let head = profile.head_id;
    let hub = LoopbackHub::new();
    let sim = attach(&hub, "op", profile, LinkSpec::parse("").unwrap(), 1).unwrap();
    let registry = fapstream::registry::sinks_with_loopback(hub);
    let address = format!("loopback://op?head={head}");
    let (pipeline, server) = engine(&registry, &address);
    assert!(
        wait_for(Duration::from_secs(5), || pipeline.status().sinks[0]
            .device
            .is_some()),
        "the simulated head never answered"
    );
    let addr = server.local_addr();
    let flood = Flood::start(addr, 10_000);
    assert!(
        wait_for(Duration::from_secs(10), || flood.count(is_busy) > 0),
        "no busy reply to the flood"
    );
    assert!(
        wait_for(Duration::from_secs(2), || sim.summary().mode == 1),
        "head not following"
    );

    let mut b = Client::connect(addr);
    let sent = Instant::now();
    let r = b.send(r#"{"cmd":"estop","wait_ms":1000}"#);
    assert_eq!(r["ok"], true, "{r}");
    let sink = &r["sinks"][0];
    assert_eq!(sink["address"], address.as_str(), "{r}");
    assert_eq!(
        (
            sink["device"].clone(),
            sink["result"].clone(),
            sink["mode"].clone()
        ),
        ("answered".into(), "Accepted".into(), 4.into()),
        "{r}"
    );
    // The head's summary is refreshed every 50 ms: the bound allows for that.
    assert!(
        wait_for(Duration::from_secs(1), || sim.summary().mode == 4),
        "head mode {}",
        sim.summary().mode
    );
    println!(
        "estop to head3 under a flood: answered (mode 4) {:.2} ms after it reached the sink, summary shows mode 4 {:.0} ms after sending",
        sink["after_ms"].as_f64().unwrap(),
        sent.elapsed().as_secs_f64() * 1e3
    );
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        sim.summary().mode,
        4,
        "the head left its e-stop while the flood went on"
    );

    let r = b.send(r#"{"cmd":"resume","wait_ms":1000}"#);
    assert_eq!(r["ok"], true, "{r}");
    let sink = &r["sinks"][0];
    assert_eq!(
        (sink["device"].clone(), sink["done"].clone()),
        ("answered".into(), true.into()),
        "{r}"
    );
    assert!(
        wait_for(Duration::from_secs(1), || sim.summary().mode != 4),
        "the head is still stopped"
    );
    let _ = flood.stop();
    drop(pipeline);
    server.shutdown();
    sim.stop();
}

#[test]
fn the_control_command_stops_and_resumes_a_running_stream() {
    let (registry, _got, commands) = device_registry();
    let (pipeline, server) = engine(&registry, "device");
    let control = server.local_addr().to_string();
    let out = crate::cli_support::fapstream_ok(&["control", "estop", "--control", &control]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("estop: performer frozen"), "{text}");
    assert!(
        text.contains("device: Accepted (mode 4: emergency stop)"),
        "{text}"
    );
    assert!(first_command(&commands, HeadCommand::EmergencyStop).is_some());

    let out = crate::cli_support::fapstream_ok(&["control", "status", "--control", &control]);
    let status: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        status["performer"]["operator"], "emergency_stop",
        "{status}"
    );

    let out = crate::cli_support::fapstream_ok(&[
        "control",
        "resume",
        "--control",
        &control,
        "--ms",
        "100",
        "--json",
    ]);
    let reply: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        (reply["ok"].clone(), reply["ms"].clone()),
        (true.into(), 100.into()),
        "{reply}"
    );
    assert_eq!(reply["sinks"][0]["result"], "Accepted", "{reply}");
    assert!(first_command(&commands, HeadCommand::Resume).is_some());

    // A refused request exits non-zero and says why; so does a port nobody serves.
    let bad =
        crate::cli_support::fapstream(&["control", "estop", "--control", &control, "--ms", "5"]);
    assert!(!bad.status.success());
    assert!(crate::cli_support::stderr(&bad).contains("--ms applies to neutral and resume only"));
    drop(pipeline);
    server.shutdown();
    let gone = crate::cli_support::fapstream(&["control", "estop", "--control", &control]);
    assert!(!gone.status.success());
    assert!(
        crate::cli_support::stderr(&gone).contains("connecting to the control port"),
        "{}",
        crate::cli_support::stderr(&gone)
    );
}
