//! [`Dataset::load`](crate::face::Dataset::load) step by step: the manifest, its header
//! fields, each sequence's frames and head poses, the topology and the feature points.

use std::fs;
use std::path::{Path, PathBuf};

use super::{
    DatasetError, FORMAT, MANIFEST, ManifestToml, SequenceToml, features_toml, io, read_frames_any,
    read_poses_any, validate,
};
use crate::face::dataset::{Dataset, Sequence, Units};
use crate::face::features::FeatureMap;
use crate::face::mesh::{MeshSequence, Polygons};
use crate::face::obj;

/// A dataset directory being loaded: where it is and where its manifest is.
struct Loader<'a> {
    dir: &'a Path,
    manifest: PathBuf,
}

/// The first sequence's frames file and vertex count, which every other must match.
type FirstSequence = Option<(PathBuf, usize)>;

pub(crate) fn load(dir: &Path) -> Result<Dataset, DatasetError> {
    let loader = Loader {
        dir,
        manifest: dir.join(MANIFEST),
    };
    let m = loader.read_manifest()?;
    let units = loader.check_header(&m)?;
    let scale = units.to_mm();
    let mut sequences: Vec<Sequence> = Vec::with_capacity(m.sequence.len());
    let mut first: FirstSequence = None;
    for (i, s) in m.sequence.iter().enumerate() {
        loader.check_names(i, s, &sequences)?;
        sequences.push(loader.sequence(i, s, scale, &mut first)?);
    }
    let n = first.map(|f| f.1).unwrap_or(0);
    Ok(Dataset {
        units,
        fps: m.fps,
        topology: loader.topology(m.topology.as_deref(), n)?,
        features: loader.features(m.features.as_deref(), n)?,
        sequences,
    })
}

impl Loader<'_> {
    /// `dataset.toml`, parsed (a TOML error names its line).
    fn read_manifest(&self) -> Result<ManifestToml, DatasetError> {
        let mpath = &self.manifest;
        if !mpath.is_file() {
            return Err(DatasetError::NotADataset {
                dir: self.dir.to_path_buf(),
            });
        }
        let text = fs::read_to_string(mpath).map_err(io(mpath))?;
        toml::from_str(&text).map_err(|e| DatasetError::Manifest {
            path: mpath.clone(),
            line: e
                .span()
                .map(|s| features_toml::line_of(&text, s.start))
                .unwrap_or(0),
            message: e.message().trim().to_string(),
        })
    }

    /// A bad value of manifest field `field`.
    fn field(&self, field: &str, message: String) -> DatasetError {
        DatasetError::Field {
            path: self.manifest.clone(),
            field: field.into(),
            message,
        }
    }

    /// The file `rel` names (relative to the dataset directory), which must exist.
    fn resolve(&self, field: &str, rel: &str) -> Result<PathBuf, DatasetError> {
        let p = self.dir.join(rel);
        if p.exists() {
            Ok(p)
        } else {
            Err(DatasetError::MissingFile {
                manifest: self.manifest.clone(),
                field: field.into(),
                path: p,
            })
        }
    }

    /// The format, units, rate and presence of sequences; returns the units.
    fn check_header(&self, m: &ManifestToml) -> Result<Units, DatasetError> {
        if m.format != FORMAT {
            return Err(self.field(
                "format",
                format!("{:?} is not supported (expected {FORMAT:?})", m.format),
            ));
        }
        let units = Units::parse(&m.units).ok_or_else(|| {
            self.field(
                "units",
                format!("{:?} is not a unit (use mm, cm or m)", m.units),
            )
        })?;
        if !(m.fps.is_finite() && m.fps > 0.0) {
            return Err(self.field("fps", format!("{} is not a positive rate", m.fps)));
        }
        if m.sequence.is_empty() {
            return Err(self.field("sequence", "no [[sequence]] entries".into()));
        }
        Ok(units)
    }

    /// Sequence `i` names a person and an expression, a pair no earlier sequence has.
    fn check_names(
        &self,
        i: usize,
        s: &SequenceToml,
        earlier: &[Sequence],
    ) -> Result<(), DatasetError> {
        for (name, v) in [("person", &s.person), ("expression", &s.expression)] {
            if v.trim().is_empty() {
                return Err(self.field(&format!("sequence[{i}].{name}"), "is empty".into()));
            }
        }
        if earlier
            .iter()
            .any(|q| q.person == s.person && q.expression == s.expression)
        {
            return Err(self.field(
                &format!("sequence[{i}]"),
                format!(
                    "person {:?} with expression {:?} appears twice",
                    s.person, s.expression
                ),
            ));
        }
        Ok(())
    }

    /// Sequence `i`'s frames (scaled to mm by `scale`) and head poses; the first sequence
    /// sets the vertex count in `first`, every later one must match it.
    fn sequence(
        &self,
        i: usize,
        s: &SequenceToml,
        scale: f64,
        first: &mut FirstSequence,
    ) -> Result<Sequence, DatasetError> {
        let fpath = self.resolve(&format!("sequence[{i}].frames"), &s.frames)?;
        let (n, mut frames) = read_frames_any(&fpath)?;
        if n == 0 {
            return Err(DatasetError::Field {
                path: fpath,
                field: format!("sequence[{i}].frames"),
                message: "frames have no vertices".into(),
            });
        }
        validate::frames(&fpath, &frames)?;
        match first {
            None => *first = Some((fpath.clone(), n)),
            Some((fp, n0)) if *n0 != n => {
                return Err(DatasetError::VertexCount {
                    path: fpath,
                    found: n,
                    first: fp.clone(),
                    expected: *n0,
                });
            }
            _ => {}
        }
        for f in &mut frames {
            f.iter_mut().for_each(|x| *x *= scale);
        }
        let t = frames.len();
        let mut seq = MeshSequence::new(n, frames).map_err(|e| DatasetError::Field {
            path: fpath.clone(),
            field: "frames".into(),
            message: e.to_string(),
        })?;
        if let Some(hp) = &s.head_pose {
            let ppath = self.resolve(&format!("sequence[{i}].head_pose"), hp)?;
            let poses = read_poses_any(&ppath, t, scale)?;
            seq = seq.with_head_pose(poses).map_err(|e| DatasetError::Field {
                path: ppath.clone(),
                field: "head_pose".into(),
                message: e.to_string(),
            })?;
        }
        Ok(Sequence {
            person: s.person.clone(),
            expression: s.expression.clone(),
            frames: seq,
        })
    }

    /// The polygons of the topology OBJ `rel`, which must have `n` vertices (none: empty).
    fn topology(&self, rel: Option<&str>, n: usize) -> Result<Polygons, DatasetError> {
        let Some(rel) = rel else {
            return Ok(Vec::new());
        };
        let tpath = self.resolve("topology", rel)?;
        let mesh = obj::read_obj(&tpath)?;
        if mesh.len() != n {
            return Err(DatasetError::TopologyVertices {
                path: tpath,
                found: mesh.len(),
                expected: n,
            });
        }
        Ok(mesh.polygons)
    }

    /// The feature points of `features.toml` `rel`, vertices below `n` (none: empty).
    fn features(&self, rel: Option<&str>, n: usize) -> Result<FeatureMap, DatasetError> {
        let Some(rel) = rel else {
            return Ok(FeatureMap::default());
        };
        let fpath = self.resolve("features", rel)?;
        let text = fs::read_to_string(&fpath).map_err(io(&fpath))?;
        features_toml::parse(&text, n).map_err(|(line, message)| DatasetError::Features {
            path: fpath.clone(),
            line,
            message,
        })
    }
}
