//! `fapstream demo --view`: the live view shows the demo's programme while it streams (the
//! face moving, the 12-channel example head's channels, the demo's links), then the demo
//! ends by itself with its page written.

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

    // The status names the demo's own links and carries the example head's 12 channels.
    let mut status = get(addr, "/status").json();
    crate::cli_support::wait_for(Duration::from_secs(10), || {
        status = get(addr, "/status").json();
        let channels = status["status"]["heads"][0]["channels"].as_array();
        channels.is_some_and(|c| c.iter().any(|c| c["name"] == "jaw"))
    });
    let s = &status["status"];
    let channels = s["heads"][0]["channels"]
        .as_array()
        .expect("the head's channels");
    assert_eq!(channels.len(), 12, "{status}");
    assert!(
        channels.iter().any(|c| c["name"] == "jaw"),
        "the jaw among the channels: {status}"
    );
    assert!(
        channels
            .iter()
            .all(|c| c["commanded"].is_number() && c["actual"].is_number()),
        "every channel's commanded and actual position: {status}"
    );
    let links: Vec<&str> = (s["links"].as_array().unwrap().iter())
        .filter_map(|l| l["address"].as_str())
        .collect();
    for scheme in ["loopback://", "udp://", "fba+udp://", "file://"] {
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
