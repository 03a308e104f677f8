//! The performer on a real fitted model: neutral when idle, clips start and end on the
//! neutral face, and interruptions and style changes cross-fade without a jump in any FAP.

use fapstream::engine::{ClipSpec, Performer, PerformerCommand, StyleChange};
use fapstream::fap::FapValues;

use crate::support::{max_fap_step, repertoire};

const TICK: u64 = 10_000_000; // 100 Hz

fn is_neutral(v: &FapValues) -> bool {
    (3..=68).all(|n| v.get(n).unwrap_or(0) == 0)
}

fn peak_abs(v: &FapValues) -> i64 {
    (3..=68)
        .map(|n| (v.get(n).unwrap_or(0) as i64).abs())
        .max()
        .unwrap_or(0)
}

/// Runs `performer` from `from` to `to` ns, applying `at` commands at their times; returns
/// the frames.
fn run(
    p: &mut Performer,
    from: u64,
    to: u64,
    mut at: Vec<(u64, PerformerCommand)>,
) -> Vec<FapValues> {
    let mut out = Vec::new();
    let mut t = from;
    while t < to {
        while let Some(i) = at.iter().position(|(when, _)| *when <= t) {
            let (_, cmd) = at.remove(i);
            p.apply(cmd, t);
        }
        let mut v = FapValues::default();
        p.frame(t, &mut v);
        out.push(v);
        t += TICK;
    }
    out
}

fn max_step(frames: &[FapValues]) -> i64 {
    frames
        .windows(2)
        .map(|w| max_fap_step(&w[0], &w[1]))
        .max()
        .unwrap_or(0)
}

#[test]
fn idle_is_neutral_and_a_clip_returns_to_it() {
    let rep = repertoire();
    let mut p = Performer::new(rep.stage().unwrap());
    let idle = run(&mut p, 0, 500 * 1_000_000, vec![]);
    assert!(idle.iter().all(is_neutral));
    assert!(p.is_idle());
    let smile = rep
        .clip(&ClipSpec::parse("smile:ms=1000").unwrap())
        .unwrap();
    let t0 = 500 * 1_000_000;
    let frames = run(
        &mut p,
        t0,
        t0 + 1_500 * 1_000_000,
        vec![(t0, PerformerCommand::Play(vec![smile]))],
    );
    assert!(is_neutral(&frames[0]), "a clip starts on the neutral face");
    assert!(peak_abs(&frames[50]) > 50, "the smile moves FAPs");
    assert!(
        frames[100..].iter().all(is_neutral),
        "after the clip the face is neutral again"
    );
    assert!(p.is_idle());
}

#[test]
fn an_interruption_cross_fades_without_a_jump() {
    let rep = repertoire();
    let clip = |s: &str| rep.clip(&ClipSpec::parse(s).unwrap()).unwrap();
    // Reference: each clip alone, uninterrupted.
    let mut alone = Performer::new(rep.stage().unwrap());
    let smile_alone = run(
        &mut alone,
        0,
        2_000_000_000,
        vec![(
            0,
            PerformerCommand::Play(vec![clip("smile:ms=2000,hold=600ms")]),
        )],
    );
    let mut alone = Performer::new(rep.stage().unwrap());
    let surprise_alone = run(
        &mut alone,
        0,
        1_500_000_000,
        vec![(0, PerformerCommand::Play(vec![clip("surprise:ms=1500")]))],
    );
    let natural = max_step(&smile_alone).max(max_step(&surprise_alone));
    // A hard cut at 900 ms: from the smile at its peak to surprise's first frame.
    let hard_cut = max_fap_step(&smile_alone[90], &surprise_alone[0])
        .max(max_fap_step(&smile_alone[90], &surprise_alone[50]));

    let mut p = Performer::new(rep.stage().unwrap());
    let frames = run(
        &mut p,
        0,
        3_000_000_000,
        vec![
            (
                0,
                PerformerCommand::Play(vec![clip("smile:ms=2000,hold=600ms")]),
            ),
            (
                900_000_000,
                PerformerCommand::Play(vec![clip("surprise:ms=1500")]),
            ),
        ],
    );
    let across = max_step(&frames[80..140]);
    assert!(hard_cut > 100, "the two expressions differ ({hard_cut})");
    assert!(
        across <= natural + natural / 2 + 2,
        "max per-tick change across the interruption {across} vs {natural} within a clip (a hard cut would be {hard_cut})"
    );
    assert!(frames[frames.len() - 1..].iter().all(is_neutral));
}

#[test]
fn a_style_change_cross_fades() {
    let mut rep = repertoire();
    let mut p = Performer::new(rep.stage().unwrap());
    let smile = rep
        .clip(&ClipSpec::parse("smile:ms=3000,hold=2000ms").unwrap())
        .unwrap();
    let mut frames = run(
        &mut p,
        0,
        1_200_000_000,
        vec![(0, PerformerCommand::Play(vec![smile]))],
    );
    let before = frames.last().copied().unwrap();
    let (style, stage) = rep
        .stage_of(&StyleChange {
            tau: Some(2.0),
            gamma: Some(1.5),
            ..Default::default()
        })
        .unwrap();
    rep.adopt(style);
    frames.extend(run(
        &mut p,
        1_200_000_000,
        2_000_000_000,
        vec![(
            1_200_000_000,
            PerformerCommand::SetStage(Box::new(stage), 300_000_000),
        )],
    ));
    let after = frames.last().copied().unwrap();
    let total = max_fap_step(&before, &after);
    assert!(
        total > 50,
        "the stronger style moves FAPs further ({total})"
    );
    let step = max_step(&frames[115..]);
    assert!(
        step * 5 < total,
        "max per-tick change {step} over a 300 ms style fade of {total}"
    );
}

#[test]
fn unknown_names_and_bad_timing_are_refused() {
    let rep = repertoire();
    assert!(rep.clip(&ClipSpec::new("yodel")).is_err());
    let mut c = ClipSpec::new("smile");
    c.hold_ms = 5000;
    assert!(rep.clip(&c).is_err());
    let mut c = ClipSpec::new("smile");
    c.geometry = Some([("nobody".to_string(), 1.0)].into());
    assert!(rep.clip(&c).is_err());
    assert!(
        rep.stage_of(&StyleChange {
            tau: Some(f64::INFINITY),
            ..Default::default()
        })
        .is_err()
    );
}
