//! [`SourceError`]: why a source could not be created or opened.

use crate::link::keyfile::KeyFileError;
use crate::sink::AddressError;

/// Why a source could not be created or opened. Every variant names the address.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The address does not parse, or a parameter is unknown or out of range.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// No source is registered for the address's scheme.
    #[error("source `{address}`: unknown scheme `{scheme}` (known: {known})")]
    UnknownScheme {
        /// The scheme as given.
        scheme: String,
        /// The address as given.
        address: String,
        /// The registered schemes, comma-separated.
        known: String,
    },
    /// The socket could not be bound or set up.
    #[error("source `{address}`: {source}")]
    Io {
        /// The address as given.
        address: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The signing key file (`keyfile=`) was refused.
    #[error("source `{address}`: {source}")]
    Key {
        /// The address as given.
        address: String,
        /// Why the key file was refused.
        source: KeyFileError,
    },
    /// A recording could not be read or decoded, or holds no frame.
    #[error("source `{address}`: {reason}")]
    Recording {
        /// The address as given.
        address: String,
        /// What is wrong with the file.
        reason: String,
    },
    /// The source's I/O thread could not be started.
    #[error("source `{address}`: starting its thread: {source}")]
    Thread {
        /// The address as given.
        address: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}
