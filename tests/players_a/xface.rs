//! `xface://`: an Xface stand-in written from the player's task protocol (reference
//! "Exact wire formats"; Xface's `XMLUtils.cpp`, `ServerThread.cpp`, `FaceView.cpp`): it
//! greets with CONNECTION_OK (ownerId = its client count), reads NUL-terminated tasks,
//! answers each with `<notify .../>` and two NULs, and reads every uploaded `.fap` with the
//! tests' own reader.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::Duration;

use super::common::{TextFrame, pace, pairs, read_fap_tokens, stream, values};

/// What the stand-in saw.
#[derive(Default, Debug)]
pub(super) struct Seen {
    /// Frames of every accepted upload, in order.
    pub(super) frames: Vec<TextFrame>,
    /// Task names in order of arrival.
    tasks: Vec<String>,
    /// Tasks whose ownerId was not the one given to the client.
    wrong_owner: usize,
    uploads_with_bad_fap: Vec<String>,
}

/// How the stand-in misbehaves.
#[derive(Clone, Copy, Default)]
pub(super) struct Faults {
    /// Answer the first upload of the first connection with status 7.
    error_first_upload: bool,
    /// Close the first connection after this many uploads.
    close_after_uploads: Option<usize>,
}

fn attr(xml: &str, name: &str) -> Option<String> {
    let key = format!("{name}=\"");
    let at = xml.find(&key)? + key.len();
    let end = xml[at..].find('"')?;
    Some(xml[at..at + end].to_string())
}

fn notify(s: &mut TcpStream, name: &str, owner: &str, task: &str, status: u8) {
    let msg = format!(
        "<notify name=\"{name}\" ownerId=\"{owner}\" taskId=\"{task}\" status=\"{status}\"/>\0\0"
    );
    let _ = s.write_all(msg.as_bytes());
}

fn serve(listener: TcpListener, seen: Arc<Mutex<Seen>>, faults: Faults) {
    let mut clients = 0u64;
    for conn in listener.incoming() {
        let Ok(mut s) = conn else { return };
        clients += 1;
        let owner = clients.to_string();
        notify(&mut s, "CONNECTION_OK", &owner, "0", 0);
        let mut buf = Vec::new();
        let mut chunk = [0u8; 8192];
        let mut uploads = 0usize;
        'conn: loop {
            let n = match s.read(&mut chunk) {
                Ok(0) | Err(_) => break,
                Ok(n) => n,
            };
            buf.extend_from_slice(&chunk[..n]);
            while let Some(end) = buf.iter().position(|&b| b == 0) {
                let task: Vec<u8> = buf.drain(..=end).collect();
                let xml = String::from_utf8_lossy(&task[..task.len() - 1]).into_owned();
                let (Some(name), Some(o), Some(id)) = (
                    attr(&xml, "name"),
                    attr(&xml, "ownerId"),
                    attr(&xml, "taskId"),
                ) else {
                    notify(&mut s, "ERROR", "0", "0", 7);
                    continue;
                };
                let mut g = seen.lock().unwrap();
                g.tasks.push(name.clone());
                if o != owner {
                    g.wrong_owner += 1;
                }
                if name == "UPLOAD_FAP" {
                    uploads += 1;
                    if faults.error_first_upload && clients == 1 && uploads == 1 {
                        drop(g);
                        notify(&mut s, &name, &o, &id, 7);
                        continue;
                    }
                    let body = xml
                        .split_once("<param>")
                        .and_then(|(_, r)| r.split_once("</param>"))
                        .map(|(p, _)| {
                            p.replace("&lt;", "<")
                                .replace("&gt;", ">")
                                .replace("&amp;", "&")
                        })
                        .unwrap_or_default();
                    match read_fap_tokens(&body) {
                        Ok((_, frames)) => g.frames.extend(frames),
                        Err(e) => g.uploads_with_bad_fap.push(e),
                    }
                }
                drop(g);
                notify(&mut s, &name, &o, &id, 1);
                notify(&mut s, &name, &o, &id, 3);
                if clients == 1
                    && faults.close_after_uploads == Some(uploads)
                    && name == "RESUME_PLAYBACK"
                {
                    break 'conn;
                }
            }
        }
    }
}

/// A stand-in Xface on a free port: its `xface://` address (100 ms windows) and what it saw.
pub(super) fn stand_in(faults: Faults) -> (String, Arc<Mutex<Seen>>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let seen = Arc::new(Mutex::new(Seen::default()));
    let s2 = seen.clone();
    thread::spawn(move || serve(listener, s2, faults));
    (format!("xface://127.0.0.1:{port}?min_window_ms=100"), seen)
}

#[test]
fn every_frame_reaches_xface_in_acknowledged_windows_with_the_values_sent() {
    let (address, seen) = stand_in(Faults::default());
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, s.clone())
        .unwrap();
    pace(&tx, 0..60, Duration::from_millis(20), &s);
    let status = handle.shutdown();
    let g = seen.lock().unwrap();
    assert!(
        g.uploads_with_bad_fap.is_empty(),
        "{:?}",
        g.uploads_with_bad_fap
    );
    assert_eq!(g.wrong_owner, 0);
    let got: Vec<_> = g.frames.iter().map(|f| f.faps.clone()).collect();
    let sent: Vec<_> = (0..60).map(|i| pairs(&values(i))).collect();
    assert_eq!(got, sent, "the player read other values than were sent");
    // Every upload was followed by its RESUME_PLAYBACK before the next upload.
    for pair in g.tasks.chunks(2) {
        assert_eq!(pair, ["UPLOAD_FAP", "RESUME_PLAYBACK"], "{:?}", g.tasks);
    }
    assert_eq!(status.sent, 60, "{status:?}");
    let own = status.own.expect("xface figures");
    assert_eq!(own.key, "xface");
    assert_eq!(own.value["owner_id"], 1);
    // 100 ms windows at 50 fps: 5 frames each.
    assert_eq!(own.value["window_frames"], 5, "{}", own.value);
    assert!(own.value["played"].as_u64().unwrap() >= 12, "{}", own.value);
    assert!(own.value["latency_ms"].as_f64().unwrap() >= 100.0);
}

#[test]
fn player_errors_and_a_dropped_connection_are_reported_and_retried() {
    let (address, seen) = stand_in(Faults {
        error_first_upload: true,
        close_after_uploads: Some(3),
    });
    let s = stream(50.0);
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(&address, rx, s.clone())
        .unwrap();
    pace(&tx, 0..100, Duration::from_millis(20), &s);
    let status = handle.shutdown();
    let own = status.own.clone().expect("xface figures");
    assert_eq!(own.value["player_errors"], 1, "{}", own.value);
    assert_eq!(own.value["disconnects"], 1, "{}", own.value);
    assert_eq!(status.reconnects, 1, "{status:?}");
    assert_eq!(own.value["owner_id"], 2, "the second connection's id");
    assert!(status.errors >= 2, "{status:?}");
    let g = seen.lock().unwrap();
    assert_eq!(g.wrong_owner, 0);
    // What arrived is each frame as sent, in order, with frames after the reconnect.
    let all: Vec<_> = (0..100).map(|i| pairs(&values(i))).collect();
    let mut at = 0;
    for f in &g.frames {
        let k = all[at..]
            .iter()
            .position(|v| *v == f.faps)
            .expect("a frame that was sent, in order");
        at += k + 1;
    }
    assert!(g.frames.len() >= 50, "{} frames arrived", g.frames.len());
    assert_eq!(g.frames.last().unwrap().faps, all[99]);
}
