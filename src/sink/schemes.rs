//! [`Schemes`]: factories by address scheme, the part the sink and source registries share
//! (registration, the lists of schemes and usage lines, the lookup).

/// A factory named by its address scheme.
pub(crate) trait Scheme {
    /// The scheme it serves.
    fn scheme(&self) -> &'static str;
    /// Its usage line.
    fn usage(&self) -> &'static str;
}

/// Factories by scheme, in registration order; a later factory of a scheme replaces the
/// earlier one.
pub(crate) struct Schemes<F: ?Sized> {
    factories: Vec<Box<F>>,
}

impl<F: ?Sized> Default for Schemes<F> {
    fn default() -> Self {
        Schemes {
            factories: Vec::new(),
        }
    }
}

impl<F: ?Sized + Scheme> Schemes<F> {
    /// Adds `factory`, replacing any factory of the same scheme.
    pub(crate) fn register(&mut self, factory: Box<F>) {
        self.factories.retain(|f| f.scheme() != factory.scheme());
        self.factories.push(factory);
    }

    /// The registered schemes, in registration order.
    pub(crate) fn schemes(&self) -> Vec<&'static str> {
        self.factories.iter().map(|f| f.scheme()).collect()
    }

    /// One usage line per registered scheme.
    pub(crate) fn usage(&self) -> Vec<&'static str> {
        self.factories.iter().map(|f| f.usage()).collect()
    }

    /// The factory of `scheme`, or (none registered) the schemes that are.
    pub(crate) fn find(&self, scheme: &str) -> Result<&F, NotRegistered> {
        self.factories
            .iter()
            .find(|f| f.scheme() == scheme)
            .map(|f| &**f)
            .ok_or_else(|| NotRegistered {
                known: self.schemes().join(", "),
            })
    }
}

/// A scheme no factory serves: the registries turn it into their `UnknownScheme` errors.
#[derive(Debug)]
pub(crate) struct NotRegistered {
    /// The registered schemes, comma-separated, for the error message.
    pub(crate) known: String,
}
