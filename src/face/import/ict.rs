//! The ICT-FaceKit "Face Model Light", face region (9409 vertices), packed into
//! `ict_face9409.npz`: neutral, 100 identity deltas, 53 ARKit-named expression deltas (with
//! `_L` / `_R` halves), quads and the 68 Multi-PIE landmark vertices. Units are cm; the
//! importer converts to mm.

use std::collections::BTreeMap;
use std::path::Path;

use super::ImportError;
use super::ModelKind;
use super::landmarks::features_from_landmarks;
use super::recipes;
use super::shapes::{Shape, ShapeModel, ShapeSide};
use crate::face::npy::{self, NpyError};

/// The archive's file name inside the model folder.
pub const FILE: &str = "ict_face9409.npz";

/// The ICT face region as stored (cm).
#[derive(Clone, Debug, PartialEq)]
pub struct IctModel {
    /// Neutral face, flat (cm).
    pub neutral: Vec<f64>,
    /// Identity deltas, each flat (cm per unit coefficient).
    pub identity: Vec<Vec<f64>>,
    /// Expression deltas, each flat (cm at weight 1).
    pub expressions: Vec<Vec<f64>>,
    /// Expression names, aligned with `expressions`.
    pub expression_names: Vec<String>,
    /// Quads.
    pub quads: Vec<[u32; 4]>,
    /// The 68 landmark vertices in Multi-PIE order (index 0 = ibug landmark 1).
    pub landmarks68: Vec<usize>,
}

fn rows(
    a: npy::FloatArray,
    path: &Path,
    n3: usize,
    what: &str,
) -> Result<Vec<Vec<f64>>, ImportError> {
    match a.shape[..] {
        [_, n, 3] if 3 * n == n3 => Ok(a.data.chunks_exact(n3).map(<[f64]>::to_vec).collect()),
        _ => Err(NpyError::Shape {
            path: path.to_path_buf(),
            found: a.shape,
            expected: format!("[K, {}, 3] for {what}", n3 / 3),
        }
        .into()),
    }
}

/// Reads `ict_face9409.npz` from `dir`.
pub fn read_model(dir: &Path) -> Result<IctModel, ImportError> {
    let path = dir.join(FILE);
    let neutral = npy::read_npz_array(&path, "neutral")?;
    let n = match neutral.shape[..] {
        [n, 3] if n > 0 => n,
        _ => {
            return Err(NpyError::Shape {
                path,
                found: neutral.shape,
                expected: "[N, 3] for neutral".into(),
            }
            .into());
        }
    };
    let identity = rows(
        npy::read_npz_array(&path, "identity_deltas")?,
        &path,
        3 * n,
        "identity_deltas",
    )?;
    let expressions = rows(
        npy::read_npz_array(&path, "expression_deltas")?,
        &path,
        3 * n,
        "expression_deltas",
    )?;
    let expression_names = npy::read_npz_strings(&path, "expression_names")?;
    if expression_names.len() != expressions.len() {
        return Err(ImportError::Format {
            path,
            message: format!(
                "{} expression names for {} expression deltas",
                expression_names.len(),
                expressions.len()
            ),
        });
    }
    let (qshape, qdata) = npy::read_npz_ints(&path, "faces_quad")?;
    if qshape.len() != 2 || qshape[1] != 4 || qdata.iter().any(|&i| i < 0 || i as usize >= n) {
        return Err(ImportError::Format {
            path,
            message: format!("faces_quad: shape {qshape:?} or indices not [F, 4] within 0..{n}"),
        });
    }
    let quads = qdata
        .chunks_exact(4)
        .map(|q| [q[0] as u32, q[1] as u32, q[2] as u32, q[3] as u32])
        .collect();
    let (lshape, ldata) = npy::read_npz_ints(&path, "landmarks68")?;
    if lshape != [68] || ldata.iter().any(|&i| i < 0 || i as usize >= n) {
        return Err(ImportError::Format {
            path,
            message: format!("landmarks68: shape {lshape:?} or indices not [68] within 0..{n}"),
        });
    }
    Ok(IctModel {
        neutral: neutral.data,
        identity,
        expressions,
        expression_names,
        quads,
        landmarks68: ldata.iter().map(|&i| i as usize).collect(),
    })
}

/// The ICT face region in common form (mm). Identity deltas are used as unit-variance
/// modes. `mouthClose` (meant only to close the lips of an open jaw) is dropped.
pub fn shape_model(dir: &Path) -> Result<ShapeModel, ImportError> {
    Ok(shape_model_from(&read_model(dir)?))
}

/// [`shape_model`] from an already read model.
pub fn shape_model_from(m: &IctModel) -> ShapeModel {
    let mm = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x * 10.0).collect() };
    let mean = mm(&m.neutral);
    let shapes = m
        .expression_names
        .iter()
        .zip(&m.expressions)
        .filter(|(name, _)| name.as_str() != "mouthClose")
        .map(|(name, d)| Shape {
            name: name.clone(),
            side: if name.ends_with("_L") {
                ShapeSide::Left
            } else if name.ends_with("_R") {
                ShapeSide::Right
            } else {
                ShapeSide::Centre
            },
            delta: mm(d),
        })
        .collect();
    let landmarks: BTreeMap<u8, usize> = m
        .landmarks68
        .iter()
        .enumerate()
        .map(|(i, &v)| (i as u8 + 1, v))
        .collect();
    let features = features_from_landmarks(&mean, &landmarks, true);
    let mut model = ShapeModel {
        kind: ModelKind::Ict,
        identity: m.identity.iter().map(|d| mm(d)).collect(),
        mean,
        shapes,
        recipes: Vec::new(),
        topology: m.quads.iter().map(|q| q.to_vec()).collect(),
        features,
    };
    model.add_recipes(recipes::ICT);
    model
}
