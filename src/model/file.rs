//! The model file: a versioned, checksummed little-endian binary, written atomically.
//!
//! | bytes | field |
//! |---|---|
//! | 0..8 | magic `FAPSMODL` |
//! | 8..12 | format version (u32, currently 2; version 1 files are read too) |
//! | 12..16 | flags (u32, 0) |
//! | 16..24 | payload length in bytes (u64) |
//! | 24..28 | CRC32 (IEEE) of the payload (u32) |
//! | 28.. | payload: config, names, fps, features, topology, angles, geometry, motion bases, FAPU |
//!
//! Version 2 stores the FAPU as a tag (0 none, 1 present) and the five distances IRISD0,
//! ES0, ENS0, MNS0, MW0 (f64 each, mm); version 1 stored a tag and a list of (name,
//! distance) pairs. Everything else is the same in both.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::column_major::ColumnMajor;

use super::codec::{DecodeError, Reader, Writer};
use super::{
    Embedding, FaceModel, FitConfig, GeometryBasis, Grbf, Kernel, ModelError, MotionBasis,
    SideConditions,
};
use crate::face::{FeatureMap, FeaturePoint, Polygons};
use crate::fap::FapuDistances;

/// First eight bytes of every model file.
pub const MAGIC: &[u8; 8] = b"FAPSMODL";
/// The newest format version this build writes and reads.
pub const VERSION: u32 = 2;
/// Header length in bytes.
pub const HEADER_LEN: usize = 28;

impl FaceModel {
    /// Writes the model to `path` atomically (a temporary file in the same directory, then a
    /// rename), versioned and checksummed.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let payload = self.encode();
        let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&VERSION.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        let io = |source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        };
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        let tmp = dir.join(format!(".{name}.tmp.{}", std::process::id()));
        let result = (|| {
            let mut f = fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
            drop(f);
            fs::rename(&tmp, path)
        })();
        if result.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        result.map_err(io)
    }

    /// Reads a model written by [`FaceModel::save`]; a corrupted, truncated or newer-version
    /// file is an error naming the problem.
    pub fn load(path: &Path) -> Result<FaceModel, ModelError> {
        let bytes = fs::read(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// Decodes a model file's bytes; `path` is only used in error messages.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<FaceModel, ModelError> {
        let path_buf = path.to_path_buf();
        let truncated = |expected: u64| ModelError::Truncated {
            path: path_buf.clone(),
            expected,
            found: bytes.len() as u64,
        };
        let magic_len = bytes.len().min(MAGIC.len());
        if bytes[..magic_len] != MAGIC[..magic_len] {
            return Err(ModelError::BadMagic { path: path_buf });
        }
        if bytes.len() < HEADER_LEN {
            return Err(truncated(HEADER_LEN as u64));
        }
        let u32_at =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let version = u32_at(8);
        if version > VERSION {
            return Err(ModelError::NewerVersion {
                path: path_buf,
                found: version,
                supported: VERSION,
            });
        }
        let corrupt = |offset: usize, what: String| ModelError::Corrupt {
            path: path.to_path_buf(),
            offset,
            what,
        };
        if version == 0 {
            return Err(corrupt(0, "format version 0 does not exist".into()));
        }
        let flags = u32_at(12);
        if flags != 0 {
            return Err(corrupt(
                0,
                format!("header flags {flags:#x} are not defined in format version {version}"),
            ));
        }
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&bytes[16..24]);
        let payload_len = u64::from_le_bytes(len8);
        let expected = (HEADER_LEN as u64).saturating_add(payload_len);
        if (bytes.len() as u64) < expected {
            return Err(truncated(expected));
        }
        if (bytes.len() as u64) > expected {
            return Err(corrupt(
                payload_len as usize,
                format!(
                    "{} bytes after the payload the header announces",
                    bytes.len() as u64 - expected
                ),
            ));
        }
        let payload = &bytes[HEADER_LEN..];
        let stored = u32_at(24);
        let computed = crc32fast::hash(payload);
        if stored != computed {
            return Err(ModelError::Checksum {
                path: path_buf,
                stored,
                computed,
            });
        }
        decode(payload, version).map_err(|(offset, what)| corrupt(offset, what))
    }

    fn encode(&self) -> Vec<u8> {
        let mut w = Writer::new();
        let c = &self.config;
        w.len(c.centres);
        w.u8(match c.kernel {
            Kernel::ThinPlate => 0,
            Kernel::Gaussian => 1,
        });
        w.f64(c.lambda);
        w.u8(match c.side {
            SideConditions::Soft => 0,
            SideConditions::Exact => 1,
        });
        w.u8(match c.embedding {
            Embedding::Uniform => 0,
            Embedding::ArcLength => 1,
            Embedding::Peak => 2,
        });
        w.opt_len(c.motion_dims);
        w.opt_len(c.geometry_dims);
        w.len(self.n_vertices);
        w.f64(self.fps);
        w.len(self.people.len());
        self.people.iter().for_each(|p| w.str(p));
        w.len(self.expressions.len());
        self.expressions.iter().for_each(|e| w.str(e));
        w.len(self.features.len());
        for (fp, fv) in self.features.iter() {
            w.u8(fp.group);
            w.u8(fp.index);
            w.len(fv.vertex);
            w.u8(fv.estimated as u8);
        }
        w.len(self.topology.len());
        for poly in &self.topology {
            w.len(poly.len());
            poly.iter().for_each(|&i| w.u32(i));
        }
        for row in &self.thetas {
            for th in row {
                w.f64s(th);
            }
        }
        write_basis(
            &mut w,
            &self.geometry.d,
            &self.geometry.styles,
            &self.geometry.mean,
        );
        for mb in &self.motion {
            write_basis(&mut w, &mb.e, &mb.styles, &mb.mean);
        }
        match &self.fapu {
            Some(d) => {
                w.u8(1);
                for x in [d.irisd0, d.es0, d.ens0, d.mns0, d.mw0] {
                    w.f64(x);
                }
            }
            None => w.u8(0),
        }
        w.buf
    }
}

fn write_basis(w: &mut Writer, m: &ColumnMajor, styles: &[Vec<f64>], mean: &[f64]) {
    w.len(m.nrows());
    w.len(m.ncols());
    m.as_slice().iter().for_each(|&x| w.f64(x));
    w.len(styles.len());
    styles.iter().for_each(|s| w.f64s(s));
    w.f64s(mean);
}

/// A decoded basis: (matrix, styles, mean).
type Basis = (ColumnMajor, Vec<Vec<f64>>, Vec<f64>);

/// (basis, styles, mean) with `rows` x J, J <= people, styles people x J.
fn read_basis(
    r: &mut Reader<'_>,
    rows: usize,
    people: usize,
    what: &str,
) -> Result<Basis, DecodeError> {
    let at = r.pos;
    let nr = r.u64(what)? as usize;
    if nr != rows {
        return Err((at, format!("{what}: {nr} rows, expected {rows}")));
    }
    let at = r.pos;
    let nc = r.u64(what)? as usize;
    if nc == 0 || nc > people {
        return Err((at, format!("{what}: {nc} columns for {people} people")));
    }
    if rows
        .checked_mul(nc)
        .and_then(|n| n.checked_mul(8))
        .is_none_or(|b| b > r.remaining())
    {
        return r.fail(format!("{what}: {rows} x {nc} values exceed the payload"));
    }
    let mut data = Vec::with_capacity(rows * nc);
    for _ in 0..rows * nc {
        data.push(r.f64(what)?);
    }
    let Some(m) = ColumnMajor::new(data, rows, nc) else {
        return r.fail(format!("{what}: {rows} x {nc} values"));
    };
    let at = r.pos;
    let ns = r.count(8, what)?;
    if ns != people {
        return Err((at, format!("{what}: {ns} styles for {people} people")));
    }
    let mut styles = Vec::with_capacity(ns);
    for _ in 0..ns {
        let at = r.pos;
        let s = r.f64s(what)?;
        if s.len() != nc {
            return Err((
                at,
                format!("{what}: style of length {}, expected {nc}", s.len()),
            ));
        }
        styles.push(s);
    }
    let at = r.pos;
    let mean = r.f64s(what)?;
    if mean.len() != nc {
        return Err((
            at,
            format!("{what}: mean of length {}, expected {nc}", mean.len()),
        ));
    }
    Ok((m, styles, mean))
}

fn decode(payload: &[u8], version: u32) -> Result<FaceModel, DecodeError> {
    let mut r = Reader::new(payload);
    let config = read_config(&mut r)?;
    let at = r.pos;
    let n_vertices = r.u64("vertex count")? as usize;
    if n_vertices == 0 || n_vertices > (1 << 28) {
        return Err((at, format!("vertex count {n_vertices} out of range")));
    }
    let fps = r.f64("fps")?;
    let (people, expressions) = read_names(&mut r)?;
    let (np, ne) = (people.len(), expressions.len());
    let features = read_features(&mut r, n_vertices)?;
    let topology = read_topology(&mut r, n_vertices)?;
    let thetas = (0..np)
        .map(|_| (0..ne).map(|_| r.f64s("angles")).collect())
        .collect::<Result<Vec<Vec<_>>, _>>()?;
    let d = 3 * n_vertices;
    let grbf = Grbf::new(config.centres, config.kernel);
    let k = grbf.dim();
    let (gd, gs, gm) = read_basis(&mut r, d, np, "geometry basis")?;
    let geometry = GeometryBasis {
        d: gd,
        styles: gs,
        mean: gm,
    };
    let mut motion = Vec::with_capacity(ne);
    for _ in 0..ne {
        let (e, styles, mean) = read_basis(&mut r, k * d, np, "motion basis")?;
        motion.push(MotionBasis {
            e,
            styles,
            mean,
            dim: k,
        });
    }
    let fapu = if version == 1 {
        read_fapu_v1(&mut r)?
    } else {
        read_fapu(&mut r)?
    };
    if r.remaining() != 0 {
        return r.fail(format!("{} unread bytes at the end", r.remaining()));
    }
    Ok(FaceModel {
        config,
        grbf,
        people,
        expressions,
        n_vertices,
        fps,
        features,
        topology,
        thetas,
        geometry,
        motion,
        fapu,
        basis_gram: (0..ne).map(|_| OnceLock::new()).collect(),
    })
}

/// The fit options, validated.
fn read_config(r: &mut Reader<'_>) -> Result<FitConfig, DecodeError> {
    let at = r.pos;
    let centres = r.u64("centres")? as usize;
    let kernel = match r.u8("kernel")? {
        0 => Kernel::ThinPlate,
        1 => Kernel::Gaussian,
        k => return r.fail(format!("unknown kernel code {k}")),
    };
    let lambda = r.f64("lambda")?;
    let side = match r.u8("side conditions")? {
        0 => SideConditions::Soft,
        1 => SideConditions::Exact,
        k => return r.fail(format!("unknown side-condition code {k}")),
    };
    let embedding = match r.u8("embedding")? {
        0 => Embedding::Uniform,
        1 => Embedding::ArcLength,
        2 => Embedding::Peak,
        k => return r.fail(format!("unknown embedding code {k}")),
    };
    let config = FitConfig {
        centres,
        kernel,
        lambda,
        side,
        embedding,
        motion_dims: r.opt_len("motion dims")?,
        geometry_dims: r.opt_len("geometry dims")?,
        threads: None,
    };
    config.validate().map_err(|e| (at, e.to_string()))?;
    Ok(config)
}

/// The people's and expressions' names (at least one of each).
fn read_names(r: &mut Reader<'_>) -> Result<(Vec<String>, Vec<String>), DecodeError> {
    let np = r.count(8, "people")?;
    let people = (0..np)
        .map(|_| r.str("person name"))
        .collect::<Result<Vec<_>, _>>()?;
    let ne = r.count(8, "expressions")?;
    let expressions = (0..ne)
        .map(|_| r.str("expression name"))
        .collect::<Result<Vec<_>, _>>()?;
    if np == 0 || ne == 0 {
        return r.fail("a model needs at least one person and one expression");
    }
    Ok((people, expressions))
}

/// The feature-point map, every vertex below `n_vertices`.
fn read_features(r: &mut Reader<'_>, n_vertices: usize) -> Result<FeatureMap, DecodeError> {
    let nf = r.count(11, "feature points")?;
    let mut features = FeatureMap::new();
    for _ in 0..nf {
        let at = r.pos;
        let group = r.u8("feature group")?;
        let index = r.u8("feature index")?;
        let vertex = r.u64("feature vertex")? as usize;
        let estimated = r.u8("feature flag")? != 0;
        if !(2..=11).contains(&group) || index == 0 || vertex >= n_vertices {
            return Err((
                at,
                format!("bad feature point {group}.{index} -> vertex {vertex}"),
            ));
        }
        features.insert(FeaturePoint::new(group, index), vertex, estimated);
    }
    Ok(features)
}

/// The polygons, every vertex below `n_vertices`.
fn read_topology(r: &mut Reader<'_>, n_vertices: usize) -> Result<Polygons, DecodeError> {
    let npoly = r.count(8, "polygons")?;
    let mut topology = Vec::with_capacity(npoly);
    for _ in 0..npoly {
        let n = r.count(4, "polygon")?;
        let mut poly = Vec::with_capacity(n);
        for _ in 0..n {
            let at = r.pos;
            let i = r.u32("polygon vertex")?;
            if i as usize >= n_vertices {
                return Err((at, format!("polygon vertex {i} out of range")));
            }
            poly.push(i);
        }
        topology.push(poly);
    }
    Ok(topology)
}

/// The FAPU distances of format version 2: a tag, then IRISD0, ES0, ENS0, MNS0, MW0.
fn read_fapu(r: &mut Reader<'_>) -> Result<Option<FapuDistances>, DecodeError> {
    match r.u8("FAPU tag")? {
        0 => Ok(None),
        1 => Ok(Some(FapuDistances {
            irisd0: r.f64("IRISD0")?,
            es0: r.f64("ES0")?,
            ens0: r.f64("ENS0")?,
            mns0: r.f64("MNS0")?,
            mw0: r.f64("MW0")?,
        })),
        t => r.fail(format!("bad FAPU tag {t}")),
    }
}

/// The FAPU of format version 1: a tag, then (name, distance) pairs. Kept when the pairs
/// name all five distances (as "IRISD0" or "IRISD", ...); an incomplete list, which no
/// FAPU can be made of, reads as none.
fn read_fapu_v1(r: &mut Reader<'_>) -> Result<Option<FapuDistances>, DecodeError> {
    match r.u8("FAPU tag")? {
        0 => Ok(None),
        1 => {
            let n = r.count(16, "FAPU distances")?;
            let mut found: [Option<f64>; 5] = [None; 5];
            for _ in 0..n {
                let name = r.str("FAPU name")?;
                let value = r.f64("FAPU distance")?;
                let slot = ["IRISD", "ES", "ENS", "MNS", "MW"]
                    .iter()
                    .position(|k| name == *k || name.strip_suffix('0') == Some(*k));
                if let Some(i) = slot {
                    found[i] = Some(value);
                }
            }
            Ok(match found {
                [Some(irisd0), Some(es0), Some(ens0), Some(mns0), Some(mw0)] => {
                    Some(FapuDistances {
                        irisd0,
                        es0,
                        ens0,
                        mns0,
                        mw0,
                    })
                }
                _ => None,
            })
        }
        t => r.fail(format!("bad FAPU tag {t}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::fitter::tests::small_dataset;

    /// The header and payload of a file with `version` and `payload`.
    fn file_bytes(version: u32, payload: &[u8]) -> Vec<u8> {
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&version.to_le_bytes());
        bytes.extend_from_slice(&0u32.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
        bytes.extend_from_slice(payload);
        bytes
    }

    /// Version 1 files (FAPU as a list of named distances) still load: a complete list
    /// becomes the FAPU, an incomplete one none, and the rest of the model is unchanged.
    #[test]
    fn version_1_files_still_load() {
        let mut m = FaceModel::fit(&small_dataset(3), &FitConfig::default()).unwrap();
        m.set_fapu_distances(None);
        let payload = m.encode();
        // Without FAPU the two versions' payloads are the same.
        let v1 = FaceModel::from_bytes(&file_bytes(1, &payload), Path::new("v1")).unwrap();
        assert_eq!(v1.fapu_distances(), None);
        assert_eq!(v1.motion_basis(1).e, m.motion_basis(1).e);
        // Version 1's FAPU: tag 1, a count, then (name, distance) pairs.
        let v1_fapu = |pairs: &[(&str, f64)]| {
            let mut w = Writer::new();
            w.buf.extend_from_slice(&payload[..payload.len() - 1]);
            w.u8(1);
            w.len(pairs.len());
            for (name, v) in pairs {
                w.str(name);
                w.f64(*v);
            }
            file_bytes(1, &w.buf)
        };
        let full = [
            ("MW0", 50.0),
            ("IRISD0", 10.0),
            ("ES0", 64.0),
            ("ENS0", 40.0),
            ("MNS0", 31.5),
        ];
        let back = FaceModel::from_bytes(&v1_fapu(&full), Path::new("v1")).unwrap();
        let want = FapuDistances {
            irisd0: 10.0,
            es0: 64.0,
            ens0: 40.0,
            mns0: 31.5,
            mw0: 50.0,
        };
        assert_eq!(back.fapu_distances(), Some(want));
        let partial = [("MNS", 31.5), ("ES", 64.0)];
        let back = FaceModel::from_bytes(&v1_fapu(&partial), Path::new("v1")).unwrap();
        assert_eq!(back.fapu_distances(), None);
        // Version 2 stores the five distances and reads them back.
        m.set_fapu_distances(Some(want));
        let v2 = FaceModel::from_bytes(&file_bytes(VERSION, &m.encode()), Path::new("v2"));
        assert_eq!(v2.unwrap().fapu_distances(), Some(want));
    }
}
