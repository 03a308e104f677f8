//! A FAP sequence driving a face: the face chosen (the built-in one or a dataset person's
//! neutral frame), every frame deformed, the head rotation kept as the sequence's head pose
//! (or baked into the vertices), and the result as a one-sequence [`Dataset`].

use nalgebra::Matrix4;

use super::FapDeformer;
use crate::face::{
    Dataset, FeatureMap, MIN_FRAMES, MeshSequence, Polygons, Sequence, SequenceError, Units,
};
use fapstream_protocol::FapValues;

/// The face a FAP sequence drives.
#[derive(Clone, Debug)]
pub struct FaceTarget {
    /// Whose face (`builtin` for the built-in one).
    pub person: String,
    /// Neutral vertices, flat 3N, mm.
    pub neutral: Vec<f64>,
    /// Feature points.
    pub features: FeatureMap,
    /// Polygons (may be empty).
    pub topology: Polygons,
    /// Per-vertex colours for drawing (the built-in face's skin, lips and eyes).
    pub colours: Option<Vec<[u8; 3]>>,
}

/// Why no face could be chosen.
#[derive(Debug, thiserror::Error)]
pub enum FaceTargetError {
    /// The dataset holds no sequences.
    #[error("the dataset has no sequences")]
    Empty,
    /// No such person.
    #[error("no person {person:?} (people: {})", people.join(", "))]
    NoPerson {
        /// The person asked for.
        person: String,
        /// The dataset's people.
        people: Vec<String>,
    },
}

impl FaceTarget {
    /// The built-in face (person 0), with its colours.
    pub fn builtin() -> FaceTarget {
        use crate::face::builtin;
        FaceTarget {
            person: "builtin".into(),
            neutral: builtin::neutral(0).to_flat(),
            features: builtin::features(),
            topology: builtin::topology(),
            colours: Some(builtin::vertex_colours()),
        }
    }

    /// The neutral (first) frame of `person`'s first sequence in `data` (default: the
    /// dataset's first person).
    pub fn from_dataset(
        data: &Dataset,
        person: Option<&str>,
    ) -> Result<FaceTarget, FaceTargetError> {
        let people = data.people();
        let person = match person {
            Some(p) if people.iter().any(|q| q == p) => p.to_string(),
            Some(p) => {
                return Err(FaceTargetError::NoPerson {
                    person: p.into(),
                    people,
                });
            }
            None => people.first().cloned().ok_or(FaceTargetError::Empty)?,
        };
        let seq = data
            .sequences
            .iter()
            .find(|s| s.person == person)
            .ok_or(FaceTargetError::Empty)?;
        Ok(FaceTarget {
            person,
            neutral: seq.frames.neutral().to_vec(),
            features: data.features.clone(),
            topology: data.topology.clone(),
            colours: None,
        })
    }
}

/// Deforms the target's face by each of `values` into a mesh sequence of at least
/// [`MIN_FRAMES`] frames (the last held to that length); unless `bake_head_pose` (the
/// deformer then turned the vertices itself), FAPs 48-50 become the sequence's head pose.
pub fn deform_sequence(
    deformer: &FapDeformer,
    n_vertices: usize,
    values: &[FapValues],
    bake_head_pose: bool,
) -> Result<MeshSequence, SequenceError> {
    let mut frames = Vec::with_capacity(values.len().max(MIN_FRAMES));
    let mut poses = Vec::with_capacity(frames.capacity());
    let mut any_pose = false;
    for v in values {
        frames.push(deformer.deform(v));
        let pose = if bake_head_pose {
            None
        } else {
            deformer.head_pose(v)
        };
        any_pose |= pose.is_some();
        poses.push(pose.unwrap_or_else(Matrix4::identity));
    }
    while !frames.is_empty() && frames.len() < MIN_FRAMES {
        frames.push(frames[frames.len() - 1].clone());
        poses.push(poses[poses.len() - 1]);
    }
    let seq = MeshSequence::new(n_vertices, frames)?;
    if any_pose {
        return seq.with_head_pose(poses);
    }
    Ok(seq)
}

/// `frames` on `target` as a one-sequence dataset (`expression` names the sequence).
pub fn as_dataset(
    target: &FaceTarget,
    expression: &str,
    fps: f64,
    frames: MeshSequence,
) -> Dataset {
    Dataset {
        units: Units::Millimetres,
        fps,
        topology: target.topology.clone(),
        features: target.features.clone(),
        sequences: vec![Sequence {
            person: target.person.clone(),
            expression: expression.into(),
            frames,
        }],
    }
}
