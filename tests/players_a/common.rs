//! Frames, pacing and an independent `.fap` text reader (as Xface's and VREng's readers take
//! the format: header, then a 68-token mask line and a value line per frame).

use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use fapstream::FapValues;
use fapstream::sink::{OutFrame, SinkHandle, StreamInfo};

/// Frame `i`'s values: FAPs 3..=20 and 48..=50 driven, different every frame, each a
/// multiple of its FBA quantiser step (so the FBA codec carries them exactly).
pub fn values(i: u64) -> FapValues {
    let mut v = FapValues::default();
    for fap in (3..=20usize).chain(48..=50) {
        let step = i32::from(fapstream::fap::FAPS[fap - 1].quant_step).max(1);
        let raw = (i as i32 * 7 + fap as i32 * 13) % 400 - 200;
        v.set(fap, raw - raw.rem_euclid(step));
    }
    v
}

/// A TCP port that was free on 127.0.0.1 a moment ago.
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free TCP port")
        .port()
}

/// The FAPs 3..=68 of `v` as numbers (0 outside the mask).
pub fn low(v: &FapValues) -> Vec<i32> {
    (3..=68).map(|n| v.get(n).unwrap_or(0)).collect()
}

/// Asserts `got` is `want[k..]` for some `k` (a receiver that joined late), at least
/// `min_len` long; returns `k`.
pub fn assert_suffix(got: &[FapValues], want: &[FapValues], min_len: usize, what: &str) -> usize {
    assert!(
        got.len() >= min_len,
        "{what}: {} frames, wanted at least {min_len}",
        got.len()
    );
    let k = want
        .len()
        .checked_sub(got.len())
        .unwrap_or_else(|| panic!("{what}: more frames than sent"));
    assert_eq!(
        got,
        &want[k..],
        "{what}: not the last {} frames sent",
        got.len()
    );
    k
}

/// Asserts every frame of `got` is among `sent`, in order (none reordered or invented;
/// some may be missing).
pub fn assert_in_order<T: PartialEq + std::fmt::Debug>(got: &[T], sent: &[T], what: &str) {
    let mut at = 0;
    for (k, g) in got.iter().enumerate() {
        let j = sent[at..]
            .iter()
            .position(|w| w == g)
            .unwrap_or_else(|| panic!("{what}: frame {k} was not sent (after {at}): {g:?}"));
        at += j + 1;
    }
}

/// A stream description at `rate_hz`.
pub fn stream(rate_hz: f64) -> StreamInfo {
    StreamInfo {
        rate_hz,
        name: "players-test".to_string(),
        origin: Instant::now(),
    }
}

/// Sends frames `range` (of [`values`]) at `period` intervals.
pub fn pace(tx: &Sender<OutFrame>, range: std::ops::Range<u64>, period: Duration, s: &StreamInfo) {
    pace_values(tx, range, period, s, values)
}

/// Sends frames `range`, frame `i` holding `frame(i)`, at `period` intervals.
pub fn pace_values(
    tx: &Sender<OutFrame>,
    range: std::ops::Range<u64>,
    period: Duration,
    s: &StreamInfo,
    frame: impl Fn(u64) -> FapValues,
) {
    let start = Instant::now();
    for (k, i) in range.enumerate() {
        let due = start + period * k as u32;
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let ts = (i as f64 * 1e6 / s.rate_hz) as u64;
        tx.send(OutFrame::new(frame(i), i, ts))
            .expect("sink worker alive");
    }
}

/// The sink at `address` for the stream `s`, spawned on a fresh frame channel.
pub fn spawn_sink(address: &str, s: &StreamInfo) -> (Sender<OutFrame>, SinkHandle) {
    let (tx, rx) = crossbeam_channel::bounded(64);
    let handle = fapstream::registry::sinks()
        .spawn(address, rx, s.clone())
        .unwrap_or_else(|e| panic!("{address}: {e}"));
    (tx, handle)
}

/// Waits (up to 10 s) until the sink's own figures satisfy `ready`, failing with `what`.
pub fn await_figures(handle: &SinkHandle, what: &str, ready: impl Fn(&serde_json::Value) -> bool) {
    assert!(
        wait_for(Duration::from_secs(10), || handle
            .stats()
            .own
            .is_some_and(|o| ready(&o.value))),
        "{what}"
    );
}

pub use crate::cli_support::wait_for;

/// One frame as a player's reader sees it: frame number and (FAP number, value) pairs of
/// the low-level FAPs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TextFrame {
    pub number: i64,
    pub faps: Vec<(usize, i64)>,
}

/// The low-level FAPs of `v` as (FAP number, value) pairs.
pub fn pairs(v: &FapValues) -> Vec<(usize, i64)> {
    v.mask
        .iter()
        .filter(|&n| n >= 3)
        .map(|n| (n, i64::from(v.values[n - 1])))
        .collect()
}

/// Reads `.fap` tokens the way the players do (whitespace-separated; FAP 1 takes 4 fields
/// and FAP 2 six): the header's (fps, count) and the frames. Written for these tests from
/// reference §6.1, not from fapstream's reader.
pub fn read_fap_tokens(text: &str) -> Result<((f64, i64), Vec<TextFrame>), String> {
    let mut t = text.split_ascii_whitespace();
    let mut next = |what: &str| t.next().ok_or_else(|| format!("missing {what}"));
    let _version = next("version")?;
    let _name = next("name")?;
    let fps: f64 = next("fps")?.parse().map_err(|e| format!("fps: {e}"))?;
    let count: i64 = next("count")?.parse().map_err(|e| format!("count: {e}"))?;
    let mut frames = Vec::new();
    loop {
        let mut mask = [false; 68];
        for (k, m) in mask.iter_mut().enumerate() {
            match next("mask") {
                Ok(tok) if k == 0 => *m = tok == "1",
                Ok(tok) => *m = tok == "1",
                Err(_) if k == 0 => return Ok(((fps, count), frames)),
                Err(e) => return Err(e),
            }
        }
        let number: i64 = next("frame number")?
            .parse()
            .map_err(|e| format!("frame number: {e}"))?;
        for (n, fields) in [(0usize, 4), (1, 6)] {
            if mask[n] {
                for _ in 0..fields {
                    next("FAP 1/2 field")?;
                }
            }
        }
        let mut faps = Vec::new();
        for (i, _) in mask.iter().enumerate().skip(2).filter(|(_, m)| **m) {
            let v: i64 = next("value")?.parse().map_err(|e| format!("value: {e}"))?;
            faps.push((i + 1, v));
        }
        frames.push(TextFrame { number, faps });
    }
}
