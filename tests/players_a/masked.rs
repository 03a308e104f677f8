//! The masked-FAP policy per output on the Xface, VAPS and FBA sinks (`masked=`): frames
//! sending the left inner brow (FAP 31) but never its right twin (32), and the jaw (FAP 3)
//! only every other frame. With `masked=mirror,hold` every player's bytes carry FAP 32 at
//! FAP 31's value and FAP 3 held in the frames that left it out; with no `masked=` they
//! carry what was sent. A policy that does not parse is refused naming the key.

use std::time::Duration;

use fapstream::fap::FapValues;

use super::common::{
    await_figures, free_tcp_port, pace_values, pairs, spawn_sink, stream, wait_for,
};
use super::fba::{decode_all, player};
use super::vaps::vreng;
use super::xface::{Faults, stand_in};

/// Frame `i`: FAP 31 always, FAP 3 in even frames (multiples of their FBA steps, so the
/// codec carries them exactly).
fn frame(i: u64) -> FapValues {
    let mut v = FapValues::default();
    let step = |fap: usize| i32::from(fapstream::fap::FAPS[fap - 1].quant_step).max(1);
    v.set(31, step(31) * (10 + i as i32));
    if i.is_multiple_of(2) {
        v.set(3, step(3) * (50 + i as i32));
    }
    v
}

/// What a player should see of frame `i` under `mirror,hold` (`filled`) or no policy.
fn expected(i: u64, filled: bool) -> Vec<(usize, i64)> {
    let mut v = frame(i);
    if filled {
        v.set(32, v.get(31).unwrap());
        if !i.is_multiple_of(2) {
            v.set(3, frame(i - 1).get(3).unwrap());
        }
    }
    pairs(&v)
}

const FRAMES: u64 = 20;

/// Spawns the sink at `address`, waits for `ready` (its figures), sends the frames at
/// 50 fps and returns its own figures.
fn feed(address: &str, ready: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let s = stream(50.0);
    let (tx, handle) = spawn_sink(address, &s);
    await_figures(
        &handle,
        &format!("{address}: the player never connected"),
        ready,
    );
    pace_values(&tx, 0..FRAMES, Duration::from_millis(20), &s, frame);
    let status = handle.shutdown();
    status.own.expect("the sink's figures").value
}

fn check(what: &str, got: &[Vec<(usize, i64)>], filled: bool) {
    let want: Vec<Vec<(usize, i64)>> = (0..FRAMES).map(|i| expected(i, filled)).collect();
    assert_eq!(got, want, "{what} (masked filled: {filled})");
}

#[test]
fn each_sink_writes_masked_off_faps_as_its_policy_says() {
    for filled in [true, false] {
        let policy = if filled { "&masked=mirror,hold" } else { "" };
        // Xface: the FAP text of every accepted upload.
        let (xface, seen) = stand_in(Faults::default());
        let own = feed(&format!("{xface}{policy}"), |o| o["owner_id"] != 0);
        assert!(wait_for(Duration::from_secs(5), || seen
            .lock()
            .unwrap()
            .frames
            .len()
            >= FRAMES as usize));
        let xf: Vec<_> = seen
            .lock()
            .unwrap()
            .frames
            .iter()
            .map(|f| f.faps.clone())
            .collect();
        check("xface", &xf, filled);
        assert_eq!(own["masked_filled"], if filled { 30 } else { 0 }, "{own}");

        // VREng: the datagrams its parser plays.
        let port = free_tcp_port();
        let client = vreng(port, "50.00", false);
        let own = feed(&format!("vaps://127.0.0.1:{port}?ttl=1{policy}"), |o| {
            o["playing"] == 1
        });
        let vr: Vec<_> = client
            .join()
            .unwrap()
            .frames
            .iter()
            .map(|(_, faps)| faps.iter().map(|&(n, x)| (n, x as i64)).collect())
            .collect();
        check("vreng", &vr, filled);
        assert_eq!(own["masked_filled"], if filled { 30 } else { 0 }, "{own}");

        // An FBA player: the FAP layer's decoder on the bitstream.
        let port = free_tcp_port();
        let reader = player(port);
        let own = feed(
            &format!("fba+tcp://127.0.0.1:{port}?intra_every=25{policy}"),
            |o| o["receivers"] == 1,
        );
        let fb: Vec<_> = decode_all(&reader.join().unwrap(), "fba")
            .iter()
            .map(pairs)
            .collect();
        check("fba", &fb, filled);
        assert_eq!(own["masked_filled"], if filled { 30 } else { 0 }, "{own}");
    }
}

#[test]
fn a_bad_policy_is_refused_naming_the_key() {
    for address in [
        "xface://127.0.0.1:9?masked=left",
        "vaps://127.0.0.1:9?masked=hold,zero",
        "fba+tcp://127.0.0.1:9?masked=mirror,mirror",
        "fba+udp://127.0.0.1:9?masked=",
    ] {
        let e = fapstream::registry::sinks()
            .create(address)
            .err()
            .unwrap_or_else(|| panic!("{address} was taken"))
            .to_string();
        assert!(e.contains("masked"), "{address}: {e}");
    }
}
