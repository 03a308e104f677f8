//! The view's endpoints over real sockets, against a real `fapstream stream`: the page, its
//! script, the mesh, the status, the control commands (answered exactly as the control port
//! answers them), the WebSocket's vertex frames; clients that read slowly, never, or close
//! at once change nothing on the links; `sim --view` and `trial --view`.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde_json::Value;
use tokio_tungstenite::tungstenite::{self, Message};

use crate::cli_support::{free_udp_port, perform_smile, wait_for};
use crate::support::{PROFILE, START, Viewed, get, http, start_stream, start_viewed};

const FAP_COUNT: usize = 68;
const HEADER: usize = 16 + 4 * FAP_COUNT;

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

/// A WebSocket client of the view.
pub(crate) fn ws_connect(addr: SocketAddr) -> Ws {
    let (ws, _) = tungstenite::connect(format!("ws://{addr}/ws")).expect("WebSocket upgrade");
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        s.set_read_timeout(Some(Duration::from_secs(20))).ok();
    }
    ws
}

/// A vertex frame: tick, FAP values (None where absent) and vertex count.
pub(crate) struct Frame {
    pub faps: Vec<Option<i32>>,
    pub vertices: usize,
}

fn parse_frame(b: &[u8]) -> Frame {
    assert!(b.len() >= HEADER, "a frame of {} bytes", b.len());
    assert_eq!(&b[..4], b"FSV1", "the frame's magic");
    let u = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize;
    let n = u(8);
    assert_eq!(u(12), FAP_COUNT, "the FAP count");
    assert_eq!(
        b.len(),
        HEADER + 12 * n,
        "the frame's length for {n} vertices"
    );
    let faps = (0..FAP_COUNT)
        .map(|k| {
            let v = i32::from_le_bytes(b[16 + 4 * k..20 + 4 * k].try_into().unwrap());
            (v != i32::MIN).then_some(v)
        })
        .collect();
    Frame { faps, vertices: n }
}

/// Reads until a binary frame comes (acknowledging everything), up to `limit`.
pub(crate) fn next_frame(ws: &mut Ws, statuses: &mut Vec<Value>) -> Frame {
    loop {
        let m = ws.read().expect("a WebSocket message");
        let frame = match &m {
            Message::Binary(b) => Some(parse_frame(b)),
            Message::Text(t) => {
                statuses.push(serde_json::from_str(t.as_str()).expect("status JSON"));
                None
            }
            _ => None,
        };
        if m.is_binary() || m.is_text() {
            ws.send(Message::text("a")).expect("ack");
        }
        if let Some(f) = frame {
            return f;
        }
    }
}

/// Reads frames until one carries a FAP (3..=68) of magnitude over 50, up to `timeout`;
/// returns the largest magnitude of the last frame read.
pub(crate) fn wait_for_motion(ws: &mut Ws, statuses: &mut Vec<Value>, timeout: Duration) -> i32 {
    let until = Instant::now() + timeout;
    loop {
        let f = next_frame(ws, statuses);
        let biggest = f.faps[2..]
            .iter()
            .flatten()
            .map(|v| v.abs())
            .max()
            .unwrap_or(0);
        if biggest > 50 || Instant::now() > until {
            return biggest;
        }
    }
}

/// Connects to the view's WebSocket and asserts that within `timeout` a frame carries a FAP
/// of magnitude over 50 (`what` is the assertion's text); returns the socket, still open.
pub(crate) fn assert_face_moves(addr: SocketAddr, timeout: Duration, what: &str) -> Ws {
    let mut ws = ws_connect(addr);
    let mut statuses = Vec::new();
    let moved = wait_for_motion(&mut ws, &mut statuses, timeout);
    assert!(moved > 50, "{what} (largest {moved})");
    ws
}

/// Sends one request line to the control port and returns its reply.
fn control_port(addr: SocketAddr, line: &str) -> Value {
    let mut s = TcpStream::connect(addr).expect("connect to the control port");
    s.set_read_timeout(Some(Duration::from_secs(20))).ok();
    s.write_all(line.as_bytes()).unwrap();
    s.write_all(b"\n").unwrap();
    let mut reply = String::new();
    BufReader::new(s)
        .read_line(&mut reply)
        .expect("a reply line");
    serde_json::from_str(&reply).expect("reply JSON")
}

fn page_control(addr: SocketAddr, line: &str) -> Value {
    let r = http(addr, "POST", "/control", line.as_bytes());
    assert_eq!(r.status, 200, "POST /control {line}");
    r.json()
}

#[test]
fn page_script_mesh_status_and_frames_over_http_and_websocket() {
    let control = format!("127.0.0.1:{}", free_tcp_port());
    let Viewed { run, addr } = start_stream(&["--duration", "60s", "--control", &control]);
    let control: SocketAddr = control.parse().unwrap();

    let page = get(addr, "/");
    assert_eq!(page.status, 200);
    assert!(page.content_type.starts_with("text/html"), "{page:?}");
    let html = String::from_utf8_lossy(&page.body);
    assert!(html.contains(r#"<canvas id="face""#) && html.contains("app.js"));
    let js = get(addr, "/app.js");
    assert_eq!(js.status, 200);
    assert!(js.content_type.starts_with("text/javascript"));
    assert!(String::from_utf8_lossy(&js.body).contains("getContext(\"webgl\""));
    assert_eq!(get(addr, "/no-such-thing").status, 404);

    let mesh = get(addr, "/mesh.json").json();
    let n = mesh["vertices"].as_u64().unwrap() as usize;
    assert!(n > 100, "the built-in face has {n} vertices");
    assert_eq!(mesh["neutral"].as_array().unwrap().len(), 3 * n);
    let tris = mesh["triangles"].as_array().unwrap();
    assert!(!tris.is_empty() && tris.len().is_multiple_of(3));
    assert!(tris.iter().all(|v| (v.as_u64().unwrap() as usize) < n));
    let features = mesh["features"].as_array().unwrap();
    assert!(
        features.iter().any(|f| f[0] == "8.3"),
        "lip corner 8.3 among the feature points"
    );

    // Frames at the stream's rate, with the face's vertex count; the status names the link.
    let mut ws = ws_connect(addr);
    let mut statuses = Vec::new();
    let first = next_frame(&mut ws, &mut statuses);
    assert_eq!(first.vertices, n);
    // The page is told of the control port just after the pipeline starts (the first frame
    // can come before it): wait for it, briefly.
    let until = Instant::now() + Duration::from_secs(10);
    let mut status = get(addr, "/status").json();
    while status["control"] != true && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(50));
        status = get(addr, "/status").json();
    }
    assert_eq!(status["control"], true, "{status}");
    let links = status["status"]["links"].as_array().unwrap();
    assert!(
        links
            .iter()
            .any(|l| l["address"].as_str().unwrap().starts_with("loopback")),
        "{status}"
    );
    assert!(
        links
            .iter()
            .all(|l| !l["address"].as_str().unwrap().starts_with("view:")),
        "the view's own sink is not a link: {status}"
    );

    // The same validation as the control port: the same replies to bad requests.
    for bad in [
        r#"{"cmd":"play","expression":"smile","gamma":"much"}"#,
        r#"{"cmd":"play","expression":"no-such-expression"}"#,
        r#"{"cmd":"neutral","ms":-3}"#,
        r#"{"cmd":"launch"}"#,
        r#"not json"#,
    ] {
        let from_page = page_control(addr, bad);
        assert_eq!(from_page["ok"], false, "{bad}: {from_page}");
        assert_eq!(from_page, control_port(control, bad), "{bad}");
    }
    let big = vec![b' '; 70 * 1024];
    assert_eq!(http(addr, "POST", "/control", &big).status, 413);

    // Play from the page: the frames' FAPs move; e-stop latches (a play is refused), resume.
    let reply = page_control(
        addr,
        r#"{"cmd":"play","expression":"smile","ms":3000,"gamma":1.2,"tau":1.0}"#,
    );
    assert_eq!(reply["ok"], true, "{reply}");
    let moved = wait_for_motion(&mut ws, &mut statuses, Duration::from_secs(20));
    assert!(
        moved > 50,
        "the smile moves the FAPs (largest |FAP| {moved})"
    );
    let stop = page_control(addr, r#"{"cmd":"estop"}"#);
    assert_eq!(stop["ok"], true, "{stop}");
    let refused = page_control(addr, r#"{"cmd":"play","expression":"smile"}"#);
    assert_eq!(refused["ok"], false, "a play during the e-stop: {refused}");
    let latched = get(addr, "/status").json();
    assert_eq!(latched["status"]["playing"], "emergency_stop", "{latched}");
    assert_eq!(page_control(addr, r#"{"cmd":"resume"}"#)["ok"], true);
    assert!(
        statuses.iter().any(|s| s["type"] == "status"),
        "status messages on the WebSocket"
    );
    drop(ws);
    let _ = run.interrupt();
}

/// A client that upgrades to a WebSocket and then never reads.
fn never_reading_client(addr: SocketAddr) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(
        format!(
            "GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        )
        .as_bytes(),
    )
    .unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).unwrap();
    assert_eq!(&head, b"HTTP/1.1 101", "the upgrade");
    s
}

/// Every sink's frames were sent (none dropped, replaced or rejected); returns the
/// loopback's count and the clock's skipped ticks.
fn links_whole(summary: &Value) -> (u64, u64) {
    let mut loopback = None;
    for s in summary["sinks"].as_array().unwrap() {
        let field = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} in {s}"));
        assert_eq!(field("sent"), field("offered"), "every frame sent: {s}");
        for k in ["replaced_oldest", "rejected", "dropped_at_sender", "errors"] {
            assert_eq!(field(k), 0, "{k}: {s}");
        }
        if s["address"].as_str().unwrap().starts_with("loopback") {
            let head = &s["sim_head"];
            assert_eq!(head["frames_corrupted_detected"], 0, "{head}");
            // The head's watchdog may trip once the stream has ended (frame silence while
            // the head settles): at most once, in both runs alike.
            assert!(head["watchdog_trips"].as_u64().unwrap() <= 1, "{head}");
            loopback = Some(field("sent"));
        }
    }
    let skipped = summary["clock"]["skipped"].as_u64().unwrap();
    (loopback.expect("the loopback sink"), skipped)
}

#[test]
fn slow_never_reading_and_closed_pages_change_nothing_on_the_links() {
    let args = ["--duration", "4s", "--json", "--play", "smile:ms=4000"];
    // With three bad pages: one that never reads, one that closes at once, one that takes
    // a message every 300 ms.
    let Viewed { mut run, addr } = start_stream(&args);
    let stalled = never_reading_client(addr);
    drop(ws_connect(addr));
    let slow = std::thread::spawn(move || {
        let mut ws = ws_connect(addr);
        let mut taken = 0u32;
        while let Ok(m) = ws.read() {
            if m.is_binary() || m.is_text() {
                taken += 1;
                std::thread::sleep(Duration::from_millis(300));
                if ws.send(Message::text("a")).is_err() {
                    break;
                }
            }
        }
        taken
    });
    std::thread::sleep(Duration::from_millis(2500));
    let during = get(addr, "/status").json();
    let with_pages = run.finish().json("stream with bad pages");
    let taken = slow.join().unwrap();
    drop(stalled);
    let view = &during["view"];
    assert!(view["clients"].as_u64().unwrap() >= 2, "{view}");
    assert!(
        view["frames_skipped"].as_u64().unwrap() > 100,
        "the slow page skipped frames: {view}"
    );
    assert!(taken < 30, "the slow page took {taken} messages");

    // Without any page.
    let Viewed { mut run, .. } = start_stream(&args);
    let alone = run.finish().json("stream without pages");

    let (sent_pages, skipped_pages) = links_whole(&with_pages);
    let (sent_alone, skipped_alone) = links_whole(&alone);
    assert!(
        sent_pages.abs_diff(sent_alone) <= skipped_pages + skipped_alone + 2,
        "the loopback sent {sent_pages} frames with the bad pages, {sent_alone} without"
    );
}

pub(crate) fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .unwrap()
        .port()
}

#[test]
fn sim_view_shows_the_listening_heads_faps_channels_and_counters() {
    let port = free_udp_port();
    let listen = format!("udp://127.0.0.1:{port}");
    let Viewed { run: sim, addr } =
        start_viewed(&["sim", "--listen", &listen, "--duration", "40s"]);
    let to = format!("udp://127.0.0.1:{port}");
    let host = perform_smile(&to, &["--one-way"]);
    let ws = assert_face_moves(addr, START, "the head's held FAPs move the face");
    // The page's status is refreshed apart from the face's frames: wait (leniently) until it
    // shows the head's first reply sent, instead of asserting it at the first moving frame.
    let mut status = get(addr, "/status").json();
    wait_for(Duration::from_secs(10), || {
        status = get(addr, "/status").json();
        status["status"]["links"][0]["sent"].as_u64() > Some(0)
    });
    let s = &status["status"];
    assert_eq!(
        s["heads"][0]["channels"].as_array().unwrap().len(),
        3,
        "{status}"
    );
    assert!(s["links"][0]["sent"].as_u64().unwrap() > 0, "{status}");
    assert_eq!(s["links"][0]["watchdog_trips"], 0, "{status}");
    assert_eq!(status["control"], false);
    let refused = page_control(addr, r#"{"cmd":"estop"}"#);
    assert_eq!(refused["ok"], false, "sim takes no commands: {refused}");
    drop(ws);
    let _ = host.interrupt();
    let _ = sim.interrupt();
}

#[test]
fn trial_view_replays_the_trial_at_real_time() {
    let start = Instant::now();
    let Viewed { mut run, addr } = start_viewed(&[
        "trial",
        "--profile",
        PROFILE,
        "--duration",
        "3s",
        "--people",
        "3",
        "--json",
    ]);
    let mut ws = ws_connect(addr);
    let mut statuses = Vec::new();
    let mut frames = 0;
    while frames < 20 {
        next_frame(&mut ws, &mut statuses);
        frames += 1;
    }
    let status = get(addr, "/status").json();
    let s = &status["status"];
    assert_eq!(
        s["heads"][0]["channels"].as_array().unwrap().len(),
        3,
        "{status}"
    );
    assert!(
        s["heads"][0]["channels"][0]["actual"].is_number(),
        "{status}"
    );
    assert!(s["links"][0]["sent"].as_u64().unwrap() >= 300, "{status}");
    drop(ws);
    let summary = run.finish().json("trial --view");
    assert_eq!(summary["frames_sent"], s["links"][0]["sent"]);
    assert!(
        start.elapsed() >= Duration::from_secs(3),
        "the replay takes real time"
    );
}

#[test]
fn view_from_a_udp_source_shows_the_stream() {
    let port = free_udp_port();
    let from = format!("udp://127.0.0.1:{port}");
    let Viewed { run: view, addr } = start_viewed(&["view", "--from", &from, "--duration", "60s"]);
    assert!(addr.ip().is_loopback());
    let host = perform_smile(&from, &["--one-way"]);
    let ws = assert_face_moves(addr, START, "the relayed FAPs move the face");
    let status = get(addr, "/status").json();
    assert!(
        status["status"]["clock"]["elapsed_s"].as_f64().unwrap() > 0.0,
        "{status}"
    );
    drop(ws);
    let _ = host.interrupt();
    let _ = view.interrupt();
}
