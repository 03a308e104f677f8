//! `fapstream demo --view`: the live view shows the demo's programme while it streams (the
//! face moving, the 12-channel example head's channels and the servo boards', the demo's
//! links), then the demo ends by itself with its page written.

use std::time::Duration;

use crate::endpoints::{next_frame, ws_connect};
use crate::support::{START, Viewed, get, start_viewed};

#[test]
fn demo_view_shows_the_programme_and_the_head_while_it_streams() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo-out");
    let Viewed { mut run, addr } = start_viewed(&[
        "demo",
        "--people",
        "4",
        "--frames",
        "100",
        "--out",
        out.to_str().unwrap(),
    ]);
    let page = get(addr, "/");
    assert_eq!(page.status, 200, "the view's page");

    // Frames of the programme reach the page: the smile (lip corners) moves the face.
    let mut ws = ws_connect(addr);
    let mut statuses = Vec::new();
    let mut largest = 0;
    let until = std::time::Instant::now() + START;
    while largest <= 50 && std::time::Instant::now() < until {
        let f = next_frame(&mut ws, &mut statuses);
        largest = f.faps[2..]
            .iter()
            .flatten()
            .map(|v| v.abs())
            .max()
            .unwrap_or(0);
    }
    assert!(
        largest > 50,
        "the programme moves the face (largest |FAP| {largest})"
    );

    // The status carries the simulated head's 12 named channels, commanded and actual (the
    // servo boards' heads are shown too, by their own addresses).
    let head = |status: &serde_json::Value, scheme: &str| -> Option<serde_json::Value> {
        (status["status"]["heads"].as_array()?.iter())
            .find(|h| h["address"].as_str().is_some_and(|a| a.starts_with(scheme)))
            .cloned()
    };
    let named = |h: &serde_json::Value| {
        h["channels"].as_array().is_some_and(|c| {
            c.len() == 12
                && c.iter().any(|c| c["name"] == "jaw")
                && c.iter().all(|c| c["commanded"].is_number())
        })
    };
    let mut status = get(addr, "/status").json();
    crate::cli_support::wait_for(Duration::from_secs(10), || {
        status = get(addr, "/status").json();
        head(&status, "loopback://").is_some_and(|h| named(&h))
    });
    let sim = head(&status, "loopback://").expect("the simulated head in the status");
    assert!(named(&sim), "its 12 named channels, commanded: {status}");
    assert!(
        (sim["channels"].as_array().unwrap().iter()).all(|c| c["actual"].is_number()),
        "every simulated channel's actual position: {status}"
    );
    for board in ["maestro://", "dynamixel://"] {
        let h = head(&status, board).unwrap_or_else(|| panic!("the {board} board: {status}"));
        assert_eq!(h["channels"].as_array().map(Vec::len), Some(12), "{status}");
    }
    let s = &status["status"];
    let links: Vec<&str> = (s["links"].as_array().unwrap().iter())
        .filter_map(|l| l["address"].as_str())
        .collect();
    for scheme in [
        "loopback://",
        "udp://",
        "fba+udp://",
        "file://",
        "maestro://",
        "dynamixel://",
    ] {
        assert!(
            links.iter().any(|a| a.starts_with(scheme)),
            "a {scheme} link among {links:?}"
        );
    }
    drop(ws);

    // The demo ends by itself (the view does not hold it) and leaves its page.
    let done = run.finish();
    assert!(done.status.success(), "demo --view: {}", done.stderr);
    assert!(out.join("index.html").is_file(), "the page is written");
}
