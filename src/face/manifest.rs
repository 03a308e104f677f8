//! The dataset directory format (`fapstream-dataset/1`): `dataset.toml` naming the frames of
//! every sequence (NPY/NPZ `[T, N, 3]` or a folder of OBJ frames), optional head poses
//! `[T, 4, 4]`, an optional topology OBJ and an optional `features.toml`.
//!
//! [`Dataset::load`] converts everything to mm and validates it (every problem names the file
//! and the field, line or frame); [`Dataset::save`] writes the same layout back, converting
//! mm to the dataset's `units`.

mod features_toml;
mod load;
mod validate;

use std::fs;
use std::path::{Path, PathBuf};

use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

use super::dataset::Dataset;
use super::npy::{self, NpyError, Precision};
use super::obj::{self, ObjError};

pub use validate::MIN_FRAMES;

/// The `format` value this version reads and writes.
pub const FORMAT: &str = "fapstream-dataset/1";
/// The manifest file name inside a dataset directory.
pub const MANIFEST: &str = "dataset.toml";

/// Why a dataset directory could not be loaded or saved.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// `dataset.toml` is not valid TOML or has unknown, missing or mistyped keys.
    #[error("{path}: line {line}: {message}")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A manifest field has a bad value.
    #[error("{path}: {field}: {message}")]
    Field {
        /// The manifest.
        path: PathBuf,
        /// The field, e.g. `units` or `sequence[2].frames`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// The directory has no `dataset.toml`.
    #[error("{dir}: not a dataset directory (no {MANIFEST})")]
    NotADataset {
        /// The directory.
        dir: PathBuf,
    },
    /// A file named by the manifest does not exist.
    #[error("{manifest}: {field}: file {path} not found")]
    MissingFile {
        /// The manifest.
        manifest: PathBuf,
        /// The field naming the file.
        field: String,
        /// The missing path.
        path: PathBuf,
    },
    /// An array file is unreadable or has the wrong shape or dtype.
    #[error(transparent)]
    Npy(#[from] NpyError),
    /// An OBJ file or folder is unreadable.
    #[error(transparent)]
    Obj(#[from] ObjError),
    /// A sequence has fewer frames than the model needs.
    #[error("{path}: {frames} frames, at least {min} needed (neutral -> peak -> neutral)")]
    TooFewFrames {
        /// The frames file.
        path: PathBuf,
        /// Frames found.
        frames: usize,
        /// The minimum.
        min: usize,
    },
    /// A sequence's vertex count differs from the first sequence's.
    #[error("{path}: {found} vertices, but {first} has {expected}")]
    VertexCount {
        /// The frames file (or `person/expression` in memory).
        path: PathBuf,
        /// Its vertex count.
        found: usize,
        /// The first sequence's file.
        first: PathBuf,
        /// The first sequence's vertex count.
        expected: usize,
    },
    /// A NaN or infinite coordinate.
    #[error("{path}: frame {frame}, vertex {vertex}: value {value} is not finite")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 0-based frame.
        frame: usize,
        /// 0-based vertex (or matrix entry for poses).
        vertex: usize,
        /// The value.
        value: f64,
    },
    /// Head poses and frames disagree in count.
    #[error("{path}: {poses} head poses for {frames} frames")]
    PoseCount {
        /// The head pose file.
        path: PathBuf,
        /// Poses found.
        poses: usize,
        /// Frames of the sequence.
        frames: usize,
    },
    /// A head pose is not a rigid transform.
    #[error("{path}: frame {frame}: head pose is not rigid: {message}")]
    NotRigid {
        /// The head pose file.
        path: PathBuf,
        /// 0-based frame.
        frame: usize,
        /// What is wrong.
        message: String,
    },
    /// A bad `features.toml` entry.
    #[error("{path}: line {line}: {message}")]
    Features {
        /// The features file.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The topology OBJ's vertex count differs from the sequences'.
    #[error("{path}: topology has {found} vertices, the sequences have {expected}")]
    TopologyVertices {
        /// The topology file.
        path: PathBuf,
        /// Its vertex count.
        found: usize,
        /// The sequences' vertex count.
        expected: usize,
    },
}

/// `dataset.toml` as stored.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct ManifestToml {
    format: String,
    units: String,
    fps: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    topology: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    features: Option<String>,
    #[serde(default)]
    sequence: Vec<SequenceToml>,
}

/// One `[[sequence]]` entry.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct SequenceToml {
    person: String,
    expression: String,
    frames: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    head_pose: Option<String>,
}

/// How [`Dataset::save_with`] stores frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FrameStorage {
    /// One `[T, N, 3]` `.npy` per sequence.
    #[default]
    Npy,
    /// One folder of OBJ files per sequence.
    ObjFolder,
}

/// Options of [`Dataset::save_with`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct SaveOptions {
    /// Float width of `.npy` files (frames and poses).
    pub precision: Precision,
    /// NPY files or OBJ folders for frames.
    pub frames: FrameStorage,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A file or folder name safe on every file system, from a person or expression id.
fn safe_name(s: &str) -> String {
    let out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if out.is_empty() { "_".into() } else { out }
}

impl Dataset {
    /// Loads a dataset directory (see the module docs), converting to mm and validating.
    pub fn load(dir: &Path) -> Result<Dataset, DatasetError> {
        load::load(dir)
    }

    /// Checks the in-memory dataset: same vertex count everywhere, at least
    /// [`MIN_FRAMES`] frames, finite values, rigid poses, features and topology in range.
    pub fn validate(&self) -> Result<(), DatasetError> {
        validate::dataset(self)
    }

    /// Saves as a dataset directory: `.npy` float32 frames, `dataset.toml`, topology and
    /// features when present.
    pub fn save(&self, dir: &Path) -> Result<(), DatasetError> {
        self.save_with(dir, SaveOptions::default())
    }

    /// Saves as a dataset directory with the given storage options.
    /// Long (about 100 lines): every file of the dataset directory written in one pass (per
    /// sequence its arrays or meshes, then the features, then the manifest that lists them).
    pub fn save_with(&self, dir: &Path, opts: SaveOptions) -> Result<(), DatasetError> {
        self.validate()?;
        fs::create_dir_all(dir).map_err(io(dir))?;
        let to_units = 1.0 / self.units.to_mm();
        let mut entries = Vec::with_capacity(self.sequences.len());
        let mut used: Vec<String> = Vec::new();
        for s in &self.sequences {
            let pdir = safe_name(&s.person);
            let mut stem = format!("{pdir}/{}", safe_name(&s.expression));
            let base = stem.clone();
            let mut k = 1;
            while used.contains(&stem) {
                stem = format!("{base}_{k}");
                k += 1;
            }
            used.push(stem.clone());
            fs::create_dir_all(dir.join(&pdir)).map_err(io(&dir.join(&pdir)))?;
            let seq = &s.frames;
            let scaled: Vec<Vec<f64>> = seq
                .frames()
                .iter()
                .map(|f| f.iter().map(|x| x * to_units).collect())
                .collect();
            let frames_rel = match opts.frames {
                FrameStorage::Npy => {
                    let rel = format!("{stem}.npy");
                    let flat: Vec<f64> = scaled.concat();
                    npy::write_array(
                        &dir.join(&rel),
                        &[seq.n_frames(), seq.n_vertices(), 3],
                        &flat,
                        opts.precision,
                    )?;
                    rel
                }
                FrameStorage::ObjFolder => {
                    let rel = stem.clone();
                    obj::write_obj_folder(&dir.join(&rel), &scaled, &self.topology, 1.0)?;
                    rel
                }
            };
            let head_pose = match &seq.head_pose {
                None => None,
                Some(poses) => {
                    let rel = format!("{stem}_pose.npy");
                    let mut flat = Vec::with_capacity(poses.len() * 16);
                    for p in poses {
                        for r in 0..4 {
                            for c in 0..4 {
                                let v = p[(r, c)];
                                flat.push(if c == 3 && r < 3 { v * to_units } else { v });
                            }
                        }
                    }
                    npy::write_array(&dir.join(&rel), &[poses.len(), 4, 4], &flat, opts.precision)?;
                    Some(rel)
                }
            };
            entries.push(SequenceToml {
                person: s.person.clone(),
                expression: s.expression.clone(),
                frames: frames_rel,
                head_pose,
            });
        }
        let topology = if self.topology.is_empty() {
            None
        } else {
            let rel = "topology.obj".to_string();
            let neutral = self
                .sequences
                .first()
                .map(|s| s.frames.mesh(0, self.topology.clone()));
            if let Some(mesh) = neutral {
                obj::write_obj_scaled(&dir.join(&rel), &mesh, to_units)?;
            }
            Some(rel)
        };
        let features = if self.features.is_empty() {
            None
        } else {
            let rel = "features.toml".to_string();
            let p = dir.join(&rel);
            fs::write(&p, features_toml::write(&self.features)).map_err(io(&p))?;
            Some(rel)
        };
        let manifest = ManifestToml {
            format: FORMAT.into(),
            units: self.units.as_str().into(),
            fps: self.fps,
            topology,
            features,
            sequence: entries,
        };
        let mpath = dir.join(MANIFEST);
        let text = toml::to_string(&manifest).map_err(|e| DatasetError::Field {
            path: mpath.clone(),
            field: "(manifest)".into(),
            message: e.to_string(),
        })?;
        fs::write(&mpath, text).map_err(io(&mpath))
    }
}

/// Reads frames from a `.npy`, a `.npz` (array `frames`, or its only array) or an OBJ folder,
/// in file units. Returns the vertex count and the flat frames.
fn read_frames_any(path: &Path) -> Result<(usize, Vec<Vec<f64>>), DatasetError> {
    if path.is_dir() {
        let (meshes, _) = obj::read_obj_folder(path)?;
        let n = meshes.first().map(|m| m.len()).unwrap_or(0);
        return Ok((n, meshes.iter().map(|m| m.to_flat()).collect()));
    }
    let a = read_float_any(path, "frames")?;
    let (t, n) = npy::frames_shape(&a, path)?;
    let frames = if n == 0 {
        vec![Vec::new(); t]
    } else {
        a.data.chunks_exact(3 * n).map(<[f64]>::to_vec).collect()
    };
    Ok((n, frames))
}

fn read_float_any(path: &Path, member: &str) -> Result<npy::FloatArray, DatasetError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "npy" => Ok(npy::read_array(path)?),
        "npz" => {
            let names = npy::npz_names(path)?;
            let name = if names.len() == 1 {
                names[0].clone()
            } else {
                member.to_string()
            };
            Ok(npy::read_npz_array(path, &name)?)
        }
        _ => Err(DatasetError::Field {
            path: path.to_path_buf(),
            field: member.into(),
            message: "unsupported file type (expected .npy, .npz or a folder of .obj files)".into(),
        }),
    }
}

/// Reads `t` head poses, converting translations by `scale` (file units -> mm).
fn read_poses_any(path: &Path, t: usize, scale: f64) -> Result<Vec<Matrix4<f64>>, DatasetError> {
    let a = read_float_any(path, "head_pose")?;
    let n = npy::poses_shape(&a, path)?;
    if n != t {
        return Err(DatasetError::PoseCount {
            path: path.to_path_buf(),
            poses: n,
            frames: t,
        });
    }
    let mut out = Vec::with_capacity(n);
    for (k, block) in a.data.chunks_exact(16).enumerate() {
        let mut m = Matrix4::from_row_slice(block);
        validate::pose(path, k, &m)?;
        for r in 0..3 {
            m[(r, 3)] *= scale;
        }
        out.push(m);
    }
    Ok(out)
}
