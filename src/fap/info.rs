//! What a FAP file holds: either kind read by its extension (`.fba` decoded, anything else
//! read as `.fap` text) into one [`FapFile`], and the FAPs it uses with their value ranges.

use std::path::Path;

use super::fba::{FbaError, decode_fba};
use super::text::{FapFile, FapReadError, Warning, read_fap};

/// Per-FAP statistics over a file.
#[derive(Debug, Clone, PartialEq)]
pub struct FapRange {
    /// FAP number.
    pub fap: usize,
    /// Frames that set it.
    pub frames: usize,
    /// Smallest value (FAP 1/2: of select1).
    pub min: i64,
    /// Largest value.
    pub max: i64,
}

/// Which FAPs `file` uses and their value ranges, in FAP order.
pub fn ranges(file: &FapFile) -> Vec<FapRange> {
    let mut out: Vec<FapRange> = Vec::new();
    for n in 1..=68 {
        let vals: Vec<i64> = file
            .values()
            .filter(|v| v.mask.contains(n))
            .map(|v| match n {
                1 => i64::from(v.viseme.select1),
                2 => i64::from(v.expression.select1),
                _ => i64::from(v.values[n - 1]),
            })
            .collect();
        if let (Some(min), Some(max)) = (vals.iter().min(), vals.iter().max()) {
            out.push(FapRange {
                fap: n,
                frames: vals.len(),
                min: *min,
                max: *max,
            });
        }
    }
    out
}

/// A FAP file as read.
#[derive(Debug, Clone)]
pub struct LoadedFile {
    /// Its frames (from `.fba`: numbered as in the bitstream, version `fba`).
    pub file: FapFile,
    /// What the `.fap` reader tolerated (none for `.fba`).
    pub warnings: Vec<Warning>,
    /// `fap` or `fba`.
    pub format: &'static str,
    /// Why an `.fba` bitstream's decoding stopped early (its frames before that are kept).
    pub stopped_early: Option<FbaError>,
}

/// Why a FAP file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("reading {path}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not `.fba` as the visage bitstream.
    #[error("{path}: {source}")]
    Fba {
        /// The file.
        path: String,
        /// The decoder's error.
        source: FbaError,
    },
    /// Not `.fap` text.
    #[error("{path}: {source}")]
    Fap {
        /// The file.
        path: String,
        /// The reader's error.
        source: FapReadError,
    },
}

/// Whether `path` names an `.fba` file.
pub fn is_fba(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("fba"))
}

/// Reads `path` by extension: `.fba` is decoded, anything else read as `.fap` text.
pub fn load(path: &Path) -> Result<LoadedFile, LoadError> {
    let shown = || path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| LoadError::Read {
        path: shown(),
        source,
    })?;
    if !is_fba(path) {
        let r = read_fap(&bytes).map_err(|source| LoadError::Fap {
            path: shown(),
            source,
        })?;
        return Ok(LoadedFile {
            file: r.file,
            warnings: r.warnings,
            format: "fap",
            stopped_early: None,
        });
    }
    let s = decode_fba(&bytes).map_err(|source| LoadError::Fba {
        path: shown(),
        source,
    })?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut file = FapFile::from_values(&stem, s.fps, s.frames.iter().map(|f| f.values));
    file.header.version = "fba".to_string();
    for (f, d) in file.frames.iter_mut().zip(&s.frames) {
        f.number = i64::try_from(d.number).unwrap_or(i64::MAX);
    }
    Ok(LoadedFile {
        file,
        warnings: Vec::new(),
        format: "fba",
        stopped_early: s.error,
    })
}
