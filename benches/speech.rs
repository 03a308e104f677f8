//! The speech layer's figures (issue #22): the lip-sync offset, each word's audio onset in
//! espeak-ng's WAV against the mouth's opening in the FAPs streamed at 25 frames/s (p50 and
//! max, ms; target within 40 ms), and the cost per frame of the speech layer (the mouth's
//! coarticulation blend and its laying over the expression), on the clock thread's path.
//!
//! `cargo bench --bench speech` (release). Without espeak-ng's library it says SKIPPED.

use std::time::Instant;

use fapstream::engine::FrameSource;
use fapstream::fap::FapValues;
use fapstream::speech::espeak;
use fapstream::speech::measure::builtin_table;
use fapstream::speech::mouth::{Mouth, MouthParams};
use fapstream::speech::sync::{SyncReport, lip_sync};
use fapstream::speech::talking::Talking;

const SENTENCES: [&str; 6] = [
    "Hello, I am a talking head",
    "Bob made a map of the park",
    "Five thick fish swim by the shore",
    "Would you go out with me?",
    "The quick brown fox jumps over the lazy dog",
    "Please pass me the butter and the bread",
];

/// An expression source that holds one pose (its cost is not the speech layer's).
struct Hold(FapValues);

impl FrameSource for Hold {
    fn frame(&mut self, _now_ns: u64, out: &mut FapValues) -> bool {
        out.clone_from(&self.0);
        true
    }
}

fn main() {
    if let Err(e) = espeak::available() {
        println!("SKIPPED: {e}");
        return;
    }
    let fps = 25.0;
    let frame_ms = 1000.0 / fps;
    let table = builtin_table(0).expect("measure the viseme table");
    let mut offsets = Vec::new();
    let (mut connected, mut unmeasured) = (0, 0);
    let mut cost_ns = Vec::new();
    for s in SENTENCES {
        let u = espeak::synthesise(s, "en").expect("espeak-ng");
        let audio = u.audio.clone().expect("audio");
        let frames = ((u.duration_ms() + 100.0) / frame_ms) as usize;
        let mut t = Talking::new(Hold(FapValues::default()), frame_ms).with_trace(frames + 1);
        t.say(Mouth::new(&u, table.clone(), MouthParams::default()));
        let trace = t.trace();
        let mut v = FapValues::default();
        for k in 0..frames {
            let now = (k as f64 * frame_ms * 1e6) as u64;
            let t0 = Instant::now();
            t.frame(now, &mut v);
            cost_ns.push(t0.elapsed().as_nanos() as f64);
        }
        let r = lip_sync(&u, &audio, &trace.lock().unwrap());
        println!(
            "{s:?}: {} words measured ({} connected), p50 {:.1} ms, max {:.1} ms, offsets {:?}",
            r.offsets_ms.len(),
            r.connected,
            r.p50_ms,
            r.max_ms,
            r.offsets_ms.iter().map(|o| o.round()).collect::<Vec<_>>()
        );
        offsets.extend(r.offsets_ms);
        connected += r.connected;
        unmeasured += r.unmeasured;
    }
    let all = SyncReport::from_offsets(offsets, connected, unmeasured);
    println!(
        "lip-sync offset (mouth opening - audio onset), {} words at {fps} fps: p50 {:.1} ms, max {:.1} ms (target 40 ms); {connected} words in connected speech (no onset in the samples), {unmeasured} unmeasured",
        all.offsets_ms.len(),
        all.p50_ms,
        all.max_ms
    );
    // Cost per frame, over many more frames of the longest sentence's mouth.
    let u = espeak::synthesise(SENTENCES[4], "en").expect("espeak-ng");
    let mouth = Mouth::new(&u, table, MouthParams::default());
    let mut t = Talking::new(Hold(FapValues::default()), frame_ms);
    let mut v = FapValues::default();
    let n = 200_000u64;
    let step = (u.duration_ms() * 1e6 / n as f64) as u64;
    let t0 = Instant::now();
    for k in 0..n {
        if k % 1000 == 0 {
            t.say_now(mouth.clone());
        }
        t.frame((k % 1000) * step * 200, &mut v);
    }
    let per = t0.elapsed().as_nanos() as f64 / n as f64;
    cost_ns.sort_by(f64::total_cmp);
    println!(
        "speech layer cost per frame: mean {:.0} ns over {n} frames; in the sentences above p50 {:.0} ns, max {:.0} ns",
        per,
        cost_ns[cost_ns.len() / 2],
        cost_ns[cost_ns.len() - 1]
    );
}
