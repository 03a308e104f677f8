//! The Surrey Face Model (low resolution, 3448 vertices): cereal binary shape model and
//! expression blendshapes, and the ibug -> SFM landmark table.
//!
//! Files read from the model folder: `sfm_shape_3448.bin`, `expression_blendshapes_3448.bin`,
//! `ibug_to_sfm.txt`. Units are mm; +x is the face's left, +y up, +z out of the face.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::ImportError;
use super::ModelKind;
use super::landmarks::features_from_landmarks;
use super::recipes;
use super::shapes::{Shape, ShapeModel, ShapeSide, split_shapes};

/// The SFM as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct SfmModel {
    /// Mean shape, flat x,y,z (mm).
    pub mean: Vec<f32>,
    /// Orthonormal basis, column-major `3N x K`.
    pub basis: Vec<f32>,
    /// Number of modes K.
    pub n_modes: usize,
    /// PCA eigenvalues (variances, mm^2).
    pub eigenvalues: Vec<f32>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Expression blendshapes: name and flat displacement (mm).
    pub blendshapes: Vec<(String, Vec<f32>)>,
    /// ibug landmark (1..=68) -> vertex.
    pub landmarks: BTreeMap<u8, usize>,
}

struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn err(&self, what: &str) -> ImportError {
        ImportError::Format {
            path: self.path.to_path_buf(),
            message: format!("at byte {}: {what}", self.pos),
        }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ImportError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| self.err(&format!("file ends inside {what}")))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn u32(&mut self, what: &str) -> Result<u32, ImportError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn i32(&mut self, what: &str) -> Result<i32, ImportError> {
        Ok(self.u32(what)? as i32)
    }
    fn u64(&mut self, what: &str) -> Result<u64, ImportError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f32>, ImportError> {
        let len = n.checked_mul(4).ok_or_else(|| self.err("size overflow"))?;
        let b = self.take(len, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
    /// An Eigen matrix: i32 rows, i32 cols, f32 data (column-major).
    fn matrix(&mut self, what: &str) -> Result<(usize, usize, Vec<f32>), ImportError> {
        let r = self.i32(what)?;
        let c = self.i32(what)?;
        if r < 0 || c < 0 || (r as u64) * (c as u64) > (self.bytes.len() as u64) {
            return Err(self.err(&format!("{what}: bad size {r} x {c}")));
        }
        let data = self.f32s(r as usize * c as usize, what)?;
        Ok((r as usize, c as usize, data))
    }
}

fn read(path: &Path) -> Result<Vec<u8>, ImportError> {
    std::fs::read(path).map_err(|source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses `ibug_to_sfm.txt` (its `[landmark_mappings]` table).
pub fn parse_landmarks(text: &str, path: &Path) -> Result<BTreeMap<u8, usize>, ImportError> {
    let fmt = |message: String| ImportError::Format {
        path: path.to_path_buf(),
        message,
    };
    let table: toml::Table = toml::from_str(text).map_err(|e| fmt(e.message().to_string()))?;
    let map = table
        .get("landmark_mappings")
        .and_then(|v| v.as_table())
        .ok_or_else(|| fmt("no [landmark_mappings] table".into()))?;
    let mut out = BTreeMap::new();
    for (k, v) in map {
        let lm: u8 = k
            .parse()
            .ok()
            .filter(|l| (1..=68).contains(l))
            .ok_or_else(|| fmt(format!("landmark {k:?} is not 1..68")))?;
        let vertex = v
            .as_integer()
            .filter(|&i| i >= 0)
            .ok_or_else(|| fmt(format!("landmark {k}: {v} is not a vertex index")))?;
        out.insert(lm, vertex as usize);
    }
    Ok(out)
}

/// Reads the SFM files from `dir`.
pub fn read_model(dir: &Path) -> Result<SfmModel, ImportError> {
    let shape_path: PathBuf = dir.join("sfm_shape_3448.bin");
    let bytes = read(&shape_path)?;
    let mut c = Cursor {
        bytes: &bytes,
        pos: 0,
        path: &shape_path,
    };
    let version = c.u32("version")?;
    if version != 1 {
        return Err(c.err(&format!("version {version}, expected 1")));
    }
    let (mr, mc, mean) = c.matrix("mean")?;
    let (br, n_modes, basis) = c.matrix("basis")?;
    let (er, _, eigenvalues) = c.matrix("eigenvalues")?;
    if mc != 1 || mr % 3 != 0 || br != mr || er != n_modes {
        return Err(c.err(&format!(
            "inconsistent sizes: mean {mr}x{mc}, basis {br}x{n_modes}, eigenvalues {er}"
        )));
    }
    let n = mr / 3;
    let ntri = c.u64("triangle count")? as usize;
    if ntri > bytes.len() / 12 {
        return Err(c.err(&format!("triangle count {ntri} exceeds file size")));
    }
    let mut triangles = Vec::with_capacity(ntri);
    for _ in 0..ntri {
        let mut t = [0u32; 3];
        for x in &mut t {
            let i = c.i32("triangles")?;
            if i < 0 || i as usize >= n {
                return Err(c.err(&format!("triangle vertex {i} out of range ({n})")));
            }
            *x = i as u32;
        }
        triangles.push(t);
    }
    let bs_path = dir.join("expression_blendshapes_3448.bin");
    let bytes = read(&bs_path)?;
    let mut c = Cursor {
        bytes: &bytes,
        pos: 0,
        path: &bs_path,
    };
    let count = c.u64("blendshape count")? as usize;
    if count > 1000 {
        return Err(c.err(&format!("implausible blendshape count {count}")));
    }
    let mut blendshapes = Vec::with_capacity(count);
    for _ in 0..count {
        let len = c.u64("name length")? as usize;
        let name = String::from_utf8_lossy(c.take(len, "name")?).into_owned();
        let (r, cols, d) = c.matrix("blendshape")?;
        if r != 3 * n || cols != 1 {
            return Err(c.err(&format!(
                "blendshape {name:?} is {r}x{cols}, expected {}x1",
                3 * n
            )));
        }
        blendshapes.push((name, d));
    }
    let lm_path = dir.join("ibug_to_sfm.txt");
    let text = std::fs::read_to_string(&lm_path).map_err(|source| ImportError::Io {
        path: lm_path.clone(),
        source,
    })?;
    let landmarks = parse_landmarks(&text, &lm_path)?;
    if let Some((l, &v)) = landmarks.iter().find(|(_, v)| **v >= n) {
        return Err(ImportError::Format {
            path: lm_path,
            message: format!("landmark {l}: vertex {v} out of range ({n} vertices)"),
        });
    }
    Ok(SfmModel {
        mean,
        basis,
        n_modes,
        eigenvalues,
        triangles,
        blendshapes,
        landmarks,
    })
}

/// The SFM in common form: identity modes scaled by sqrt(eigenvalue); the six whole-face
/// blendshapes split into smooth left/right halves (10 mm blend across the midline) so
/// asymmetry can be applied.
pub fn shape_model(dir: &Path) -> Result<ShapeModel, ImportError> {
    let m = read_model(dir)?;
    let mean: Vec<f64> = m.mean.iter().map(|&x| f64::from(x)).collect();
    let rows = mean.len();
    let identity = (0..m.n_modes)
        .map(|k| {
            let sd = f64::from(m.eigenvalues[k].max(0.0)).sqrt();
            m.basis[k * rows..(k + 1) * rows]
                .iter()
                .map(|&b| f64::from(b) * sd)
                .collect()
        })
        .collect();
    let whole: Vec<Shape> = m
        .blendshapes
        .iter()
        .map(|(name, d)| Shape {
            name: name.clone(),
            side: ShapeSide::Centre,
            delta: d.iter().map(|&x| f64::from(x)).collect(),
        })
        .collect();
    let names: Vec<&str> = m.blendshapes.iter().map(|(n, _)| n.as_str()).collect();
    let shapes = split_shapes(whole, &names, &mean, 10.0);
    let features = features_from_landmarks(&mean, &m.landmarks, false);
    let mut model = ShapeModel {
        kind: ModelKind::Sfm,
        mean,
        identity,
        shapes,
        recipes: Vec::new(),
        topology: m.triangles.iter().map(|t| t.to_vec()).collect(),
        features,
    };
    model.add_recipes(recipes::SFM);
    Ok(model)
}
