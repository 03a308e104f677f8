//! Errors of the model layer: bad configuration or data, numerical failure, model files.

use std::path::PathBuf;

/// Why fitting, synthesis or a model file failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A fit option is out of range.
    #[error("invalid model configuration: {0}")]
    Config(String),
    /// The dataset cannot be fitted (missing sequences, mismatched sizes, non-finite values).
    #[error("dataset: {0}")]
    Data(String),
    /// Observed frames or a style do not match the model.
    #[error("invalid input: {0}")]
    Input(String),
    /// A linear-algebra routine failed.
    #[error("numerical failure: {0}")]
    Numeric(String),
    /// No expression of that name in the model.
    #[error("unknown expression {name:?} (the model has: {known})")]
    UnknownExpression {
        /// The requested name.
        name: String,
        /// The model's expressions, comma separated.
        known: String,
    },
    /// No person of that name in the model.
    #[error("unknown person {name:?} (the model has: {known})")]
    UnknownPerson {
        /// The requested name.
        name: String,
        /// The model's people, comma separated.
        known: String,
    },
    /// Reading or writing a model file failed.
    #[error("{}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file does not start with the model magic.
    #[error("{}: not a fapstream model file (bad magic bytes)", path.display())]
    BadMagic {
        /// The file.
        path: PathBuf,
    },
    /// The file was written by a newer fapstream.
    #[error(
        "{}: model file format version {found} is newer than this fapstream reads (up to {supported}); upgrade fapstream",
        path.display()
    )]
    NewerVersion {
        /// The file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// Newest version this build reads.
        supported: u32,
    },
    /// The file is shorter than its header says.
    #[error("{}: truncated model file: {found} bytes, expected {expected}", path.display())]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Bytes the header promises.
        expected: u64,
        /// Bytes present.
        found: u64,
    },
    /// The payload checksum does not match.
    #[error(
        "{}: model file is corrupted (CRC32 stored {stored:08x}, computed {computed:08x})",
        path.display()
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// Checksum in the header.
        stored: u32,
        /// Checksum of the payload read.
        computed: u32,
    },
    /// The payload is internally inconsistent.
    #[error("{}: corrupt model file at payload byte {offset}: {what}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Payload offset where decoding failed.
        offset: usize,
        /// What was wrong.
        what: String,
    },
}
