//! [`ViewError`]: why the view could not start.

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The address could not be bound.
    #[error("binding the view on {addr}")]
    Bind {
        /// The address asked for.
        addr: std::net::SocketAddr,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The server's thread or runtime could not be started.
    #[error("starting the view's server")]
    Start(#[source] std::io::Error),
    /// A `--mesh` file could not be used.
    #[error("--mesh {path}: {reason}")]
    Mesh {
        /// The file.
        path: String,
        /// Why.
        reason: String,
    },
    /// The face's deformation could not be set up.
    #[error("setting up the face's deformation: {0}")]
    Deformation(String),
}
