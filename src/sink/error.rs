//! [`SinkError`]: why a sink could not be created, opened or commanded.

use super::address::AddressError;

/// Why a sink could not be created, opened or commanded.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// The address does not parse, or a parameter is unknown or out of range.
    #[error(transparent)]
    Address(#[from] AddressError),
    /// No factory is registered for the address's scheme.
    #[error("unknown address scheme `{scheme}` in `{address}` (known: {known})")]
    UnknownScheme {
        /// The scheme asked for.
        scheme: String,
        /// The whole address.
        address: String,
        /// The registered schemes, comma-separated.
        known: String,
    },
    /// The destination does not exist (a serial port, a CAN interface, a directory).
    #[error("{0}")]
    NotFound(String),
    /// Opening or using the destination failed.
    #[error("{context}")]
    Io {
        /// What was being done, naming the destination.
        context: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The sink does not support this operation (for example a command to a file).
    #[error("{0}")]
    Unsupported(String),
    /// The sink's worker has stopped (it failed or was shut down).
    #[error("sink {0} is not running")]
    Stopped(String),
}
