//! The control protocol over a real TCP socket: good commands work; malformed JSON, an
//! unknown command, an over-long line and an unknown expression each get an error reply and
//! change nothing; a client that floods the port and never reads its replies does not slow
//! the clock.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use fapstream::engine::{ControlServer, Pipeline};
use serde_json::Value;

use crate::support::{offline_at, repertoire, test_registry};

/// A line-at-a-time client of the control port.
pub struct Client {
    reader: BufReader<TcpStream>,
    writer: TcpStream,
}

impl Client {
    /// Connects (replies awaited up to 5 s).
    pub fn connect(addr: std::net::SocketAddr) -> Client {
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        Client {
            reader: BufReader::new(s.try_clone().unwrap()),
            writer: s,
        }
    }

    /// Writes `bytes`, reads one reply line.
    pub fn send_raw(&mut self, bytes: &[u8]) -> Value {
        self.writer.write_all(bytes).unwrap();
        let mut line = String::new();
        self.reader.read_line(&mut line).unwrap();
        serde_json::from_str(&line).unwrap_or_else(|e| panic!("reply {line:?}: {e}"))
    }

    /// Sends one request line, reads its reply.
    pub fn send(&mut self, line: &str) -> Value {
        self.send_raw(format!("{line}\n").as_bytes())
    }
}

fn start() -> (Pipeline, ControlServer, crossbeam_channel::Sender<()>) {
    let (registry, _, release) = test_registry();
    let cfg = offline_at(100.0);
    let (pipeline, controller) =
        Pipeline::perform(repertoire(), &registry, &["record".to_string()], &cfg).unwrap();
    let server = ControlServer::bind("127.0.0.1:0".parse().unwrap(), controller).unwrap();
    (pipeline, server, release)
}

/// The parts of a status reply a refused command must not change.
fn state(c: &mut Client) -> Value {
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["ok"], true, "{s}");
    let p = &s["status"]["performer"];
    serde_json::json!([p["playing"], p["queued"], p["commands_applied"], p["style"]])
}

#[test]
fn good_commands_over_tcp() {
    let (pipeline, server, _release) = start();
    let mut c = Client::connect(server.local_addr());
    let r = c.send(r#"{"cmd":"status","id":7}"#);
    assert_eq!(
        (r["ok"].clone(), r["id"].clone()),
        (Value::Bool(true), 7.into())
    );
    assert!(r["expressions"].as_array().unwrap().len() >= 4, "{r}");
    assert!(r["status"]["clock"]["rate_hz"] == 100.0, "{r}");
    assert_eq!(r["status"]["sinks"][0]["address"], "record");

    let r = c.send(r#"{"cmd":"play","expression":"smile","ms":2000,"hold_ms":500,"tau":1.3}"#);
    assert_eq!(r["ok"], true, "{r}");
    std::thread::sleep(Duration::from_millis(100));
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["status"]["performer"]["playing"], "smile", "{s}");

    let r = c.send(
        r#"{"cmd":"play","clips":[{"expression":"surprise","ms":500},{"expression":"anger"}]}"#,
    );
    assert_eq!(
        (r["ok"].clone(), r["clips"].clone()),
        (Value::Bool(true), 2.into()),
        "{r}"
    );
    let r = c.send(r#"{"cmd":"play","queue":true,"clip":{"expression":"sadness","ms":300}}"#);
    assert_eq!(r["ok"], true, "{r}");
    std::thread::sleep(Duration::from_millis(100));
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["status"]["performer"]["playing"], "surprise", "{s}");
    assert_eq!(s["status"]["performer"]["queued"], 2, "{s}");

    let r =
        c.send(r#"{"cmd":"set","gamma":1.2,"tau":1.5,"geometry":{"p0":0.5,"p1":0.5},"ms":200}"#);
    assert_eq!(r["ok"], true, "{r}");
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["status"]["performer"]["style"]["tau"], 1.5, "{s}");
    assert_eq!(
        s["status"]["performer"]["style"]["geometry"]["p0"], 0.5,
        "{s}"
    );

    let r = c.send(r#"{"cmd":"neutral","ms":100}"#);
    assert_eq!(r["ok"], true, "{r}");
    std::thread::sleep(Duration::from_millis(100));
    let s = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(s["status"]["performer"]["playing"], Value::Null, "{s}");
    assert_eq!(s["status"]["performer"]["queued"], 0, "{s}");

    let r = c.send(r#"{"cmd":"stop"}"#);
    assert_eq!(r["ok"], true, "{r}");
    let end = pipeline.wait();
    assert!(!end.clock.running);
    server.shutdown();
}

#[test]
fn bad_commands_get_errors_and_change_nothing() {
    let (pipeline, server, _release) = start();
    let mut c = Client::connect(server.local_addr());
    let before = state(&mut c);
    let mut long = vec![b'{'; 70 * 1024];
    long.push(b'\n');
    let bad: Vec<(&str, Vec<u8>)> = vec![
        ("malformed JSON", b"{\"cmd\":\"play\",\n".to_vec()),
        ("not an object", b"[1,2]\n".to_vec()),
        ("no cmd", b"{\"expression\":\"smile\"}\n".to_vec()),
        ("unknown command", b"{\"cmd\":\"dance\"}\n".to_vec()),
        ("over-long line", long),
        (
            "unknown expression",
            b"{\"cmd\":\"play\",\"expression\":\"yodel\"}\n".to_vec(),
        ),
        (
            "unknown expression in a sequence",
            b"{\"cmd\":\"play\",\"clips\":[{\"expression\":\"smile\"},{\"expression\":\"yodel\"}]}\n"
                .to_vec(),
        ),
        (
            "unknown field",
            b"{\"cmd\":\"play\",\"expression\":\"smile\",\"speed\":2}\n".to_vec(),
        ),
        (
            "bad timing",
            b"{\"cmd\":\"play\",\"expression\":\"smile\",\"ms\":100,\"hold_ms\":900}\n".to_vec(),
        ),
        (
            "unknown person",
            b"{\"cmd\":\"set\",\"geometry\":{\"nobody\":1.0}}\n".to_vec(),
        ),
        ("weights not summing to 1", b"{\"cmd\":\"set\",\"motion\":{\"p0\":0.3}}\n".to_vec()),
        ("empty set", b"{\"cmd\":\"set\"}\n".to_vec()),
        ("bad fade", b"{\"cmd\":\"neutral\",\"ms\":-5}\n".to_vec()),
        ("stop with a field", b"{\"cmd\":\"stop\",\"now\":true}\n".to_vec()),
    ];
    for (what, bytes) in bad {
        let r = c.send_raw(&bytes);
        assert_eq!(r["ok"], false, "{what}: {r}");
        assert!(
            r["error"].as_str().is_some_and(|e| !e.is_empty()),
            "{what}: {r}"
        );
        assert_eq!(state(&mut c), before, "{what} changed the state");
    }
    assert!(pipeline.is_running(), "a bad stop must not stop the stream");
    // The connection still works after the over-long line.
    let r = c.send(r#"{"cmd":"play","expression":"smile"}"#);
    assert_eq!(r["ok"], true, "{r}");
    drop(pipeline);
    server.shutdown();
}

#[test]
fn a_flooding_client_does_not_slow_the_clock() {
    let (pipeline, server, _release) = start();
    let addr = server.local_addr();
    let status0 = pipeline.status().clock.ticks;
    let t0 = Instant::now();
    // Writes commands as fast as it can and never reads a reply.
    let flooder = std::thread::spawn(move || {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_write_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let line =
            b"{\"cmd\":\"play\",\"expression\":\"smile\",\"ms\":500}\n{\"cmd\":\"status\"}\n";
        let start = Instant::now();
        let mut sent = 0u64;
        while start.elapsed() < Duration::from_millis(1500) {
            match s.write_all(line) {
                Ok(()) => sent += 1,
                Err(_) => break, // the server stopped reading us: fine
            }
        }
        sent
    });
    // Meanwhile another client is still served.
    std::thread::sleep(Duration::from_millis(300));
    let mut c = Client::connect(addr);
    let r = c.send(r#"{"cmd":"status"}"#);
    assert_eq!(r["ok"], true);
    let sent = flooder.join().unwrap();
    let elapsed = t0.elapsed().as_secs_f64();
    let status = pipeline.status();
    let ticks = status.clock.ticks - status0;
    let expected = elapsed * 100.0;
    assert!(sent > 100, "the flooder only sent {sent} lines");
    assert!(
        ticks as f64 > 0.85 * expected - 5.0,
        "{ticks} ticks in {elapsed:.2} s at 100 Hz under a flood"
    );
    assert!(
        status.clock.lateness.p50_us < 2000.0,
        "median lateness {} µs",
        status.clock.lateness.p50_us
    );
    drop(pipeline);
    server.shutdown();
}
