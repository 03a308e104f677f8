//! [`SinkFactory`] and [`SinkRegistry`]: sinks chosen by address scheme.

use crossbeam_channel::Receiver;

use super::address::Address;
use super::error::SinkError;
use super::frame::{OutFrame, StreamInfo};
use super::schemes::{Scheme, Schemes};
use super::worker::{Sink, SinkHandle, spawn};

/// Makes sinks of one address scheme. Implement it (and register it) to add a destination.
pub trait SinkFactory: Send + Sync {
    /// The scheme this factory serves (`udp`, `serial`, ...).
    fn scheme(&self) -> &'static str;

    /// One line for `--help` texts: the address form and its parameters.
    fn usage(&self) -> &'static str;

    /// Validates `address` (target and parameters; no I/O) and returns the sink, not yet
    /// opened.
    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError>;
}

/// Sink factories by scheme.
#[derive(Default)]
pub struct SinkRegistry {
    factories: Schemes<dyn SinkFactory>,
}

impl Scheme for dyn SinkFactory {
    fn scheme(&self) -> &'static str {
        SinkFactory::scheme(self)
    }

    fn usage(&self) -> &'static str {
        SinkFactory::usage(self)
    }
}

impl std::fmt::Debug for SinkRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SinkRegistry")
            .field("schemes", &self.schemes())
            .finish()
    }
}

impl SinkRegistry {
    /// A registry with no factories ([`crate::registry::sinks`] has the built-in ones).
    pub fn empty() -> Self {
        SinkRegistry::default()
    }

    /// Adds `factory`, replacing any factory of the same scheme.
    pub fn register(&mut self, factory: Box<dyn SinkFactory>) {
        self.factories.register(factory);
    }

    /// The registered schemes, in registration order.
    pub fn schemes(&self) -> Vec<&'static str> {
        self.factories.schemes()
    }

    /// One usage line per registered scheme.
    pub fn usage(&self) -> Vec<&'static str> {
        self.factories.usage()
    }

    /// Parses and validates `address` and creates its sink (not yet opened).
    pub fn create(&self, address: &str) -> Result<Box<dyn Sink>, SinkError> {
        let parsed = Address::parse(address)?;
        let factory =
            self.factories
                .find(parsed.scheme())
                .map_err(|e| SinkError::UnknownScheme {
                    scheme: parsed.scheme().to_string(),
                    address: address.to_string(),
                    known: e.known,
                })?;
        factory.create(&parsed)
    }

    /// Creates the sink of `address`, opens it on a new worker thread fed by `frames`, and
    /// returns its handle ([`spawn`]).
    pub fn spawn(
        &self,
        address: &str,
        frames: Receiver<OutFrame>,
        stream: StreamInfo,
    ) -> Result<SinkHandle, SinkError> {
        spawn(self.create(address)?, frames, stream)
    }
}
