//! FAP sequences for files: a dataset's captured frames extracted frame by frame, and FAP 2
//! (the MPEG-4 expression, its intensity following the motion) added to a sequence.

use super::extract::{ExtractError, ExtractOptions, FapExtractor, LipReference, eyeball_centres};
use crate::face::Dataset;
use fapstream_protocol::{Expression, FapValues};

/// MPEG-4 expression id (1 joy .. 6 surprise) of an expression name (`smile` is joy).
pub fn mpeg4_expression(name: &str) -> Option<u8> {
    match name.to_ascii_lowercase().as_str() {
        "joy" | "smile" | "happy" | "happiness" => Some(1),
        "sadness" | "sad" => Some(2),
        "anger" | "angry" => Some(3),
        "fear" | "afraid" => Some(4),
        "disgust" => Some(5),
        "surprise" | "surprised" => Some(6),
        _ => None,
    }
}

/// Sets FAP 2 in every frame: expression `id`, intensity from the motion magnitude
/// (`displacement[i]`, any unit, relative to the largest over the sequence, times 63).
pub fn add_fap2(frames: &mut [FapValues], displacement: &[f64], id: u8) {
    let peak = displacement.iter().cloned().fold(0.0f64, f64::max);
    for (v, d) in frames.iter_mut().zip(displacement) {
        let intensity = if peak > 0.0 {
            (63.0 * d / peak).round().clamp(0.0, 63.0) as u8
        } else {
            0
        };
        v.expression = Expression {
            select1: id,
            intensity1: intensity,
            ..Default::default()
        };
        v.mask.set(2, true);
    }
}

/// How a captured sequence is extracted.
#[derive(Clone, Copy, Debug, Default)]
pub struct CaptureOptions {
    /// Only FAPs whose |value| exceeds this many units enter a frame's mask.
    pub moved_threshold: Option<u32>,
    /// What lower-face FAPs are measured from while the jaw is open.
    pub lip_reference: LipReference,
    /// Add FAP 2 when the expression is one of MPEG-4's six.
    pub fap2: bool,
}

/// A dataset's sequence as FAPs.
#[derive(Clone, Debug)]
pub struct CapturedFaps {
    /// `PERSON_EXPRESSION`.
    pub name: String,
    /// The dataset's capture rate, frames per second.
    pub fps: f64,
    /// One frame per captured frame.
    pub frames: Vec<FapValues>,
}

/// Why a dataset's sequence could not be extracted.
#[derive(Debug, thiserror::Error)]
pub enum FapSequenceError {
    /// The dataset holds no sequences.
    #[error("the dataset has no sequences")]
    Empty,
    /// No sequence of that person and expression.
    #[error(
        "no sequence of person {person:?} with expression {expression:?} (people: {}; expressions: {})",
        people.join(", "),
        expressions.join(", ")
    )]
    NoSequence {
        /// The person asked for.
        person: String,
        /// The expression asked for.
        expression: String,
        /// The dataset's people.
        people: Vec<String>,
        /// The dataset's expressions.
        expressions: Vec<String>,
    },
    /// Extraction could not be set up on the neutral face, or failed on a frame.
    #[error("FAP extraction")]
    Extract(#[from] ExtractError),
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n).sqrt()
}

/// Extracts the sequence of `person` (default: the first) with `expression` from `data`,
/// frame by frame against its first (neutral) frame, with the head pose when captured.
pub fn from_dataset(
    data: &Dataset,
    person: Option<&str>,
    expression: &str,
    opts: CaptureOptions,
) -> Result<CapturedFaps, FapSequenceError> {
    let people = data.people();
    let person = match person {
        Some(p) => p.to_string(),
        None => people.first().cloned().ok_or(FapSequenceError::Empty)?,
    };
    let Some(seq) = data.sequence(&person, expression) else {
        return Err(FapSequenceError::NoSequence {
            person,
            expression: expression.into(),
            people,
            expressions: data.expressions(),
        });
    };
    let frames = &seq.frames;
    let neutral = frames.neutral();
    let extract = ExtractOptions {
        moved_threshold: opts.moved_threshold,
        lip_reference: opts.lip_reference,
        eye_centres: eyeball_centres(neutral, &data.features, &data.topology),
        ..Default::default()
    };
    let mut ex = FapExtractor::new(neutral, &data.features, extract)?;
    if let Some(poses) = &frames.head_pose {
        ex.set_reference_pose(&poses[0]);
    }
    let mut out = Vec::with_capacity(frames.n_frames());
    let mut magnitude = Vec::with_capacity(frames.n_frames());
    for t in 0..frames.n_frames() {
        let mut v = ex.extract(frames.frame(t))?;
        if let Some(poses) = &frames.head_pose {
            ex.add_head_pose(&poses[t], &mut v);
        }
        magnitude.push(rms(frames.frame(t), neutral));
        out.push(v);
    }
    if opts.fap2
        && let Some(id) = mpeg4_expression(expression)
    {
        add_fap2(&mut out, &magnitude, id);
    }
    Ok(CapturedFaps {
        name: format!("{person}_{expression}"),
        fps: data.fps,
        frames: out,
    })
}
