//! `say` on the control port: `fapstream say --control ADDR` takes `{"cmd":"say",...}`
//! (queued, or interrupting with `"interrupt": true`), refuses a bad field by name, and
//! `stop` ends the run, whose summary counts the utterances begun.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::Duration;

use super::cli_support::Running;
use super::synthesise;

/// `say Hi --control CONTROL --to loopback --one-way --people 2`: a short sentence, then
/// the control port's.
pub fn say_hi_with_control(control: &str) -> [&str; 10] {
    [
        "say",
        "Hi",
        "--control",
        control,
        "--to",
        "loopback",
        "--one-way",
        "--people",
        "2",
        "--json",
    ]
}

/// Sends `line` on the control port and reads the reply.
pub fn ask(w: &mut TcpStream, r: &mut BufReader<TcpStream>, line: &str) -> serde_json::Value {
    w.write_all(format!("{line}\n").as_bytes()).unwrap();
    let mut reply = String::new();
    r.read_line(&mut reply).unwrap();
    serde_json::from_str(&reply).unwrap_or_else(|e| panic!("{e}: {reply:?}"))
}

#[test]
fn say_on_the_control_port_queues_interrupts_and_refuses_by_name() {
    if synthesise("hi").is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let control = format!("127.0.0.1:{port}");
    let wav = dir.path().join("c.wav");
    let mut args = say_hi_with_control(&control).to_vec();
    args.extend(["--wav", wav.to_str().unwrap()]);
    let mut run = Running::start(&args);
    assert!(
        run.wait_for_stderr("control: listening", Duration::from_secs(120)),
        "the control port did not open"
    );
    let mut w = TcpStream::connect(&control).unwrap();
    w.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut r = BufReader::new(w.try_clone().unwrap());
    // "Hi" (about half a second) has been said by now.
    std::thread::sleep(Duration::from_millis(1500));
    let a = ask(
        &mut w,
        &mut r,
        r#"{"cmd":"say","text":"Bob made a map of the park"}"#,
    );
    assert_eq!(a["ok"], true, "{a}");
    assert!(a["duration_ms"].as_f64().unwrap() > 500.0, "{a}");
    assert_eq!(a["interrupt"], false, "{a}");
    let b = ask(&mut w, &mut r, r#"{"cmd":"say","text":"Queued behind it"}"#);
    assert_eq!(b["ok"], true, "{b}");
    std::thread::sleep(Duration::from_millis(400));
    let c = ask(
        &mut w,
        &mut r,
        r#"{"cmd":"say","text":"Stop that","interrupt":true}"#,
    );
    assert_eq!(c["interrupt"], true, "{c}");
    let bad = ask(&mut w, &mut r, r#"{"cmd":"say","text":"x","loud":true}"#);
    assert_eq!(bad["ok"], false, "{bad}");
    assert!(bad.to_string().contains("loud"), "{bad}");
    std::thread::sleep(Duration::from_millis(1500));
    let s = ask(&mut w, &mut r, r#"{"cmd":"stop"}"#);
    assert_eq!(s["ok"], true, "{s}");
    let out = run.finish().json("say --control");
    // "Hi", then "Bob ...", then "Stop that" replacing it and the queued one.
    assert_eq!(out["speech"]["utterances_started"], 3, "{}", out["speech"]);
}
