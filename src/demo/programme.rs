//! The demo's programme as FAP frames at the demo's rate: each expression synthesised by
//! the model in its style and extracted to FAPs (the feature-point fast path,
//! [`ModelFapSource`]), then the spoken sentence: the coarticulated mouth
//! ([`crate::speech::mouth`]) laid over the neutral face by the talking head's one rule
//! ([`blend_speech`]).

use std::time::{Duration, Instant};

use fapstream_protocol::FapValues;

use super::spoken::Spoken;
use super::synth::StyleChoice;
use super::{DemoError, check};
use crate::engine::ModelFapSource;
use crate::fap::ExtractOptions;
use crate::model::FaceModel;
use crate::speech::measure::builtin_table;
use crate::speech::mouth::{Mouth, MouthFrame, MouthParams};
use crate::speech::talking::blend_speech;

/// One part of the programme.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// What it is, e.g. `smile (geometry ..., gamma 1, tau 1)` or `"Hello, ..." spoken`.
    pub label: String,
    /// Its first frame.
    pub start: usize,
    /// Its frames.
    pub len: usize,
}

/// The programme's frames and parts.
pub struct Programme {
    /// Every frame, at the demo's rate.
    pub frames: Vec<FapValues>,
    /// The parts, in order, covering every frame.
    pub segments: Vec<Segment>,
    /// FAPs each expression frame carries.
    pub faps_per_frame: usize,
    /// Mean time to synthesise and extract one expression frame.
    pub per_frame: Duration,
}

/// Composes the programme: `frames` frames of each of `expressions` (one cycle, neutral
/// -> peak -> neutral) on `model`, then `spoken` at `rate` frames per second.
pub fn compose(
    model: &FaceModel,
    expressions: &[StyleChoice],
    frames: u16,
    spoken: &Spoken,
    rate: u16,
) -> Result<Programme, DemoError> {
    check(frames >= 8, || "--frames must be at least 8".into())?;
    let mut out = Vec::new();
    let mut segments = Vec::new();
    let mut faps = 0;
    let t0 = Instant::now();
    for choice in expressions {
        let expression = model.require_expression(&choice.expression)?;
        let style = choice.style(model)?;
        let mut source = ModelFapSource::new(model, expression, &style, ExtractOptions::default())?;
        let (cycle, _) = source.cycle(usize::from(frames))?;
        faps = faps.max(source.extractor().mask().count() as usize);
        segments.push(Segment {
            label: choice.describe(),
            start: out.len(),
            len: cycle.len(),
        });
        out.extend(cycle);
    }
    let synthesised = out.len().max(1) as u32;
    let per_frame = t0.elapsed() / synthesised;
    // The sentence on the neutral face: the expressions' FAPs at 0, the mouth over them.
    let neutral = FapValues {
        mask: out.first().map(|v| v.mask).unwrap_or_default(),
        ..FapValues::default()
    };
    let spoken_frames = speech_frames(spoken, &neutral, rate)?;
    segments.push(Segment {
        label: format!(
            "{:?} spoken, the head turning and nodding and the eyes looking about",
            spoken.sentence
        ),
        start: out.len(),
        len: spoken_frames.len(),
    });
    out.extend(spoken_frames);
    Ok(Programme {
        frames: out,
        segments,
        faps_per_frame: faps,
        per_frame,
    })
}

/// The frames of `spoken` at `rate` over `base`: the utterance and a fifth of a second of
/// silence after it, so the mouth closes.
fn speech_frames(
    spoken: &Spoken,
    base: &FapValues,
    rate: u16,
) -> Result<Vec<FapValues>, DemoError> {
    let table = builtin_table(0)?;
    let mouth = Mouth::new(&spoken.utterance, table, MouthParams::default());
    let frame_ms = 1000.0 / f64::from(rate.max(1));
    let n = ((mouth.duration_ms() + 200.0) / frame_ms).ceil() as usize;
    let mut m = MouthFrame::default();
    Ok((0..n)
        .map(|i| {
            mouth.at(i as f64 * frame_ms, frame_ms, &mut m);
            let mut v = *base;
            blend_speech(&mut v, &m);
            gaze(&mut v, i as f64 / n.max(1) as f64);
            v
        })
        .collect())
}

/// Head and eye FAPs (1e-5 rad) of the sentence at `s` (0..1 of it): the head turns
/// (0.15 rad) and nods (0.05 rad), the eyes look the other way first, all from and back
/// to neutral (a sin² envelope), so every channel of the example head moves.
fn gaze(v: &mut FapValues, s: f64) {
    use std::f64::consts::TAU;
    let envelope = (std::f64::consts::PI * s).sin().powi(2);
    let yaw = 15_000.0 * (TAU * s).sin() * envelope;
    let nod = 5_000.0 * (2.0 * TAU * s).sin() * envelope;
    let eye_yaw = -20_000.0 * (TAU * s).sin() * envelope;
    let eye_pitch = 8_000.0 * (1.5 * TAU * s).sin() * envelope;
    for (fap, x) in [
        (YAW_L_EYEBALL, eye_yaw),
        (YAW_L_EYEBALL + 1, eye_yaw),
        (PITCH_L_EYEBALL, eye_pitch),
        (PITCH_L_EYEBALL + 1, eye_pitch),
        (HEAD_PITCH, nod),
        (HEAD_PITCH + 1, yaw),
    ] {
        v.set(fap, x.round() as i32);
    }
}

/// FAP 23, yaw_l_eyeball (24 is the right eye's).
const YAW_L_EYEBALL: usize = 23;
/// FAP 25, pitch_l_eyeball (26 is the right eye's).
const PITCH_L_EYEBALL: usize = 25;
/// FAP 48, head_pitch (49 is head_yaw).
const HEAD_PITCH: usize = 48;
