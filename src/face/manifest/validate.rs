//! Checks shared by loading and saving: frame counts, finite values, rigid head poses,
//! feature and topology indices.

use std::path::{Path, PathBuf};

use nalgebra::Matrix4;

use super::DatasetError;
use crate::face::dataset::Dataset;

/// The fewest frames a sequence may have (neutral -> peak -> neutral needs room).
pub const MIN_FRAMES: usize = 8;

/// Checks frame count and finiteness of flat frames read from `path`.
pub(crate) fn frames(path: &Path, frames: &[Vec<f64>]) -> Result<(), DatasetError> {
    if frames.len() < MIN_FRAMES {
        return Err(DatasetError::TooFewFrames {
            path: path.to_path_buf(),
            frames: frames.len(),
            min: MIN_FRAMES,
        });
    }
    for (t, f) in frames.iter().enumerate() {
        if let Some(i) = f.iter().position(|x| !x.is_finite()) {
            return Err(DatasetError::NonFinite {
                path: path.to_path_buf(),
                frame: t,
                vertex: i / 3,
                value: f[i],
            });
        }
    }
    Ok(())
}

/// Checks that `m` is finite, has last row (0, 0, 0, 1) and an orthonormal, right-handed
/// rotation block (tolerance 1e-3).
pub(crate) fn pose(path: &Path, frame: usize, m: &Matrix4<f64>) -> Result<(), DatasetError> {
    let bad = |message: String| DatasetError::NotRigid {
        path: path.to_path_buf(),
        frame,
        message,
    };
    if let Some(i) = m.iter().position(|x| !x.is_finite()) {
        return Err(DatasetError::NonFinite {
            path: path.to_path_buf(),
            frame,
            vertex: i,
            value: m.as_slice()[i],
        });
    }
    let last = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-6 {
        return Err(bad(format!("last row is {last:?}, expected [0, 0, 0, 1]")));
    }
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let err = (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if err > 1e-3 {
        return Err(bad(format!(
            "rotation block is not orthonormal (|R^T R - I| = {err:.2e})"
        )));
    }
    if r.determinant() < 0.0 {
        return Err(bad("rotation block is a reflection (det < 0)".into()));
    }
    Ok(())
}

/// Validates a whole in-memory dataset (used before saving).
pub(crate) fn dataset(d: &Dataset) -> Result<(), DatasetError> {
    let n = d.n_vertices();
    let name = |person: &str, expr: &str| PathBuf::from(format!("{person}/{expr}"));
    if !(d.fps.is_finite() && d.fps > 0.0) {
        return Err(DatasetError::Field {
            path: "(dataset)".into(),
            field: "fps".into(),
            message: format!("{} is not a positive rate", d.fps),
        });
    }
    let Some(first) = d.sequences.first() else {
        return Err(DatasetError::Field {
            path: "(dataset)".into(),
            field: "sequence".into(),
            message: "no sequences".into(),
        });
    };
    for s in &d.sequences {
        let p = name(&s.person, &s.expression);
        if s.frames.n_vertices() != n {
            return Err(DatasetError::VertexCount {
                path: p,
                found: s.frames.n_vertices(),
                first: name(&first.person, &first.expression),
                expected: n,
            });
        }
        frames(&p, s.frames.frames())?;
        if let Some(poses) = &s.frames.head_pose {
            for (t, m) in poses.iter().enumerate() {
                pose(&p, t, m)?;
            }
        }
    }
    if let Some(v) = d.features.max_vertex()
        && v >= n
    {
        return Err(DatasetError::Features {
            path: "(dataset)".into(),
            line: 0,
            message: format!("feature vertex {v} out of range ({n} vertices)"),
        });
    }
    if let Some(v) = d.topology.iter().flatten().copied().max()
        && v as usize >= n
    {
        return Err(DatasetError::TopologyVertices {
            path: "(dataset)".into(),
            found: v as usize + 1,
            expected: n,
        });
    }
    Ok(())
}
