//! The error type of the `.fap` reader.

use std::path::{Path, PathBuf};

use super::deviation::Located;

/// Why a `.fap` file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum FapReadError {
    /// The file could not be read.
    #[error("{}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The input is not a FAP file at all.
    #[error("{}line {line}, column {column}: not a FAP file: {reason}", prefix(.path))]
    NotFap {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What was found.
        reason: String,
    },
    /// Strict mode: the file departs from the safe subset.
    #[error("{}{} deviation(s) from the safe .fap subset:\n{}", prefix(.path), .deviations.len() + .more, list(.deviations, *.more))]
    Strict {
        /// The file, when read from one.
        path: Option<PathBuf>,
        /// Every deviation (up to a cap), in file order.
        deviations: Vec<Located>,
        /// Deviations beyond the cap, counted only.
        more: usize,
    },
}

fn prefix(path: &Option<PathBuf>) -> String {
    path.as_ref()
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default()
}

fn list(d: &[Located], more: usize) -> String {
    let mut s: Vec<String> = d.iter().map(|l| format!("  {l}")).collect();
    if more > 0 {
        s.push(format!("  ... and {more} more"));
    }
    s.join("\n")
}

impl FapReadError {
    /// The same error naming the file it came from.
    pub(crate) fn with_path(self, p: &Path) -> Self {
        match self {
            FapReadError::NotFap {
                line,
                column,
                reason,
                ..
            } => FapReadError::NotFap {
                path: Some(p.to_path_buf()),
                line,
                column,
                reason,
            },
            FapReadError::Strict {
                deviations, more, ..
            } => FapReadError::Strict {
                path: Some(p.to_path_buf()),
                deviations,
                more,
            },
            e => e,
        }
    }
}
