//! [`SourceFactory`] and [`SourceRegistry`]: sources chosen by address scheme, as sinks are
//! ([`crate::sink::SinkRegistry`]).

use super::error::SourceError;
use super::{Opened, Source};
use crate::sink::Address;
use crate::sink::schemes::{Scheme, Schemes};

/// Makes sources of one address scheme. Implement it (and register it) to add a source.
pub trait SourceFactory: Send + Sync {
    /// The scheme this factory serves (`udp`, `file`, ...).
    fn scheme(&self) -> &'static str;

    /// One line for `--help` texts: the address form and its parameters.
    fn usage(&self) -> &'static str;

    /// Validates `address` (target and parameters; no I/O) and returns the source, not yet
    /// opened.
    fn create(&self, address: &Address) -> Result<Box<dyn Source>, SourceError>;
}

/// Source factories by scheme.
#[derive(Default)]
pub struct SourceRegistry {
    factories: Schemes<dyn SourceFactory>,
}

impl Scheme for dyn SourceFactory {
    fn scheme(&self) -> &'static str {
        SourceFactory::scheme(self)
    }

    fn usage(&self) -> &'static str {
        SourceFactory::usage(self)
    }
}

impl std::fmt::Debug for SourceRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SourceRegistry")
            .field("schemes", &self.schemes())
            .finish()
    }
}

impl SourceRegistry {
    /// A registry with no factories ([`crate::registry::sources`] has the built-in ones).
    pub fn empty() -> Self {
        SourceRegistry::default()
    }

    /// Adds `factory`, replacing any factory of the same scheme.
    pub fn register(&mut self, factory: Box<dyn SourceFactory>) {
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

    /// Parses and validates `address` and creates its source (not yet opened).
    pub fn create(&self, address: &str) -> Result<Box<dyn Source>, SourceError> {
        let parsed = Address::parse(address)?;
        let factory =
            self.factories
                .find(parsed.scheme())
                .map_err(|e| SourceError::UnknownScheme {
                    scheme: parsed.scheme().to_string(),
                    address: address.to_string(),
                    known: e.known,
                })?;
        factory.create(&parsed)
    }

    /// Creates the source of `address` and opens it.
    pub fn open(&self, address: &str) -> Result<Opened, SourceError> {
        self.create(address)?.open()
    }
}
