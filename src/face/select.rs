//! Meshes picked from a dataset by person, expression and frame, each with a label
//! (`p0/smile#37`): what `fapstream render` draws.

use super::dataset::Dataset;
use super::mesh::Mesh;

/// Which frames of one sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FramePick {
    /// Eight frames spread over the sequence.
    Spread,
    /// These frames.
    List(Vec<usize>),
    /// Every k-th frame (k >= 1).
    Every(usize),
}

/// What to pick from a dataset.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshSelection {
    /// One person (default: every person).
    pub person: Option<String>,
    /// One expression (without it, see [`Dataset::select_meshes`]: a person's neutral face and
    /// each expression's peak, or every person's neutral face).
    pub expression: Option<String>,
    /// Frames of the sequence (anything but [`FramePick::Spread`] needs both a person and
    /// an expression; with both, `Spread` picks eight frames).
    pub frames: FramePick,
}

/// Why a selection picks nothing sensible.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SelectError {
    /// No such person.
    #[error("no person {0:?} in the dataset (people: {1})")]
    NoPerson(String, String),
    /// No such expression.
    #[error("no expression {0:?} in the dataset (expressions: {1})")]
    NoExpression(String, String),
    /// That person has no sequence of that expression.
    #[error("the dataset has no sequence {0}/{1}")]
    NoSequence(String, String),
    /// A frame past the sequence's end.
    #[error("frame {frame} is out of range: {sequence} has {frames} frames")]
    FrameOutOfRange {
        /// The frame asked for.
        frame: usize,
        /// `person/expression`.
        sequence: String,
        /// Frames it has.
        frames: usize,
    },
    /// Frames picked without naming one sequence.
    #[error("--frames and --every need both --person and --expression")]
    FramesNeedSequence,
}

/// The frame farthest (sum of squares) from frame 0.
pub fn peak_frame(frames: &[Vec<f64>]) -> usize {
    let Some(first) = frames.first() else {
        return 0;
    };
    let mut best = (0, 0.0);
    for (t, f) in frames.iter().enumerate() {
        let d: f64 = f.iter().zip(first).map(|(a, b)| (a - b) * (a - b)).sum();
        if d > best.1 {
            best = (t, d);
        }
    }
    best.0
}

impl Dataset {
    /// The meshes `selection` picks, each with its label: with a person and an expression
    /// the frames asked for; with a person only, its neutral face and each expression's
    /// peak; with an expression only, each person's peak; with neither, each person's
    /// neutral face.
    pub fn select_meshes(
        &self,
        selection: &MeshSelection,
    ) -> Result<Vec<(Mesh, String)>, SelectError> {
        let people = self.people();
        let exprs = self.expressions();
        if let Some(p) = &selection.person
            && !people.contains(p)
        {
            return Err(SelectError::NoPerson(p.clone(), people.join(", ")));
        }
        if let Some(e) = &selection.expression
            && !exprs.contains(e)
        {
            return Err(SelectError::NoExpression(e.clone(), exprs.join(", ")));
        }
        let mut out = Vec::new();
        let mut put = |seq: &super::dataset::Sequence, f: usize, label: String| {
            out.push((seq.frames.mesh(f, self.topology.clone()), label));
        };
        match (&selection.person, &selection.expression) {
            (Some(p), Some(e)) => {
                let seq = self
                    .sequence(p, e)
                    .ok_or_else(|| SelectError::NoSequence(p.clone(), e.clone()))?;
                let t = seq.frames.n_frames();
                let frames: Vec<usize> = match &selection.frames {
                    FramePick::List(f) => f.clone(),
                    FramePick::Every(k) => (0..t).step_by((*k).max(1)).collect(),
                    FramePick::Spread => (0..8).map(|i| i * t / 8).collect(),
                };
                for f in frames {
                    if f >= t {
                        return Err(SelectError::FrameOutOfRange {
                            frame: f,
                            sequence: format!("{p}/{e}"),
                            frames: t,
                        });
                    }
                    put(seq, f, format!("{p}/{e}#{f}"));
                }
            }
            _ if selection.frames != FramePick::Spread => {
                return Err(SelectError::FramesNeedSequence);
            }
            (Some(p), None) => {
                let mut first = true;
                for seq in exprs.iter().filter_map(|e| self.sequence(p, e)) {
                    if std::mem::take(&mut first) {
                        put(seq, 0, format!("{p}/neutral"));
                    }
                    let f = peak_frame(seq.frames.frames());
                    put(seq, f, format!("{p}/{}#{f}", seq.expression));
                }
            }
            (None, Some(e)) => {
                for seq in people.iter().filter_map(|p| self.sequence(p, e)) {
                    let f = peak_frame(seq.frames.frames());
                    put(seq, f, format!("{}/{e}#{f}", seq.person));
                }
            }
            (None, None) => {
                for p in &people {
                    if let Some(seq) = self.sequences.iter().find(|s| &s.person == p) {
                        put(seq, 0, format!("{p}/neutral"));
                    }
                }
            }
        }
        Ok(out)
    }
}
