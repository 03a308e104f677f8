//! Where the registries of addressable destinations (and, beside them, sources) are
//! assembled: the one module that knows every built-in scheme.
//!
//! It sits above [`crate::link`], [`crate::sim`] and the other layers that provide
//! factories, so none of them imports the others' kinds of destination: a new destination is
//! one file implementing [`crate::sink::SinkIo`] with its [`SinkFactory`], plus one
//! `register` line here.
//!
//! - [`sinks`] / [`sinks_with_loopback`]: a [`SinkRegistry`] with every built-in sink scheme
//!   (`udp`, `serial`, `can`, `file`, `loopback`; the servo controllers `dynamixel`,
//!   `maestro` and `pca9685`; the players' `greta+stomp`, `xface`, `vaps`, `fba+tcp`, `fba+udp`;
//!   `zenoh` with the `zenoh` feature).
//! - [`sources`]: a [`SourceRegistry`] with every built-in source scheme (`udp`, `file`, and
//!   the players' `greta+stomp`, `vaps`, `fba+tcp`, `fba+udp`; `zenoh` with the feature).

use crate::link::loopback::{LoopbackFactory, LoopbackHub};
use crate::link::{can, file, serial, udp};
use crate::sink::{SinkFactory, SinkRegistry};
use crate::source::SourceRegistry;

// ---- Sinks -------------------------------------------------------------------------------

/// A registry with every built-in sink scheme: `udp`, `serial`, `can`, `file`, `loopback`
/// (the loopback links of this registry share a fresh [`LoopbackHub`] with nothing attached:
/// their frames are counted and dropped).
pub fn sinks() -> SinkRegistry {
    sinks_with_loopback(LoopbackHub::new())
}

/// [`sinks`] whose `loopback` addresses connect to `hub`, where a simulator attaches
/// [`crate::link::loopback::LoopbackPeer`]s.
pub fn sinks_with_loopback(hub: LoopbackHub) -> SinkRegistry {
    let mut r = SinkRegistry::empty();
    for factory in sink_factories(hub) {
        r.register(factory);
    }
    r
}

/// The built-in sink factories, one line per scheme.
fn sink_factories(hub: LoopbackHub) -> Vec<Box<dyn SinkFactory>> {
    vec![
        Box::new(udp::UdpFactory),
        Box::new(serial::SerialFactory),
        Box::new(can::CanFactory),
        Box::new(file::FileFactory),
        Box::new(LoopbackFactory::new(hub)),
        Box::new(crate::servo::dynamixel::DynamixelFactory),
        Box::new(crate::servo::maestro::MaestroFactory),
        Box::new(crate::servo::pca9685::Pca9685Factory),
        Box::new(crate::players::greta::GretaSinkFactory),
        Box::new(crate::players::xface::XfaceFactory),
        Box::new(crate::players::vaps::VapsFactory),
        Box::new(crate::players::fba_sink::FbaTcpFactory),
        Box::new(crate::players::fba_sink::FbaUdpFactory),
        #[cfg(feature = "zenoh")]
        Box::new(crate::zenoh::ZenohFactory),
    ]
}

// ---- Sources -----------------------------------------------------------------------------

/// A registry with every built-in source scheme (`--from ADDR`): `udp` (listening for a
/// fapstream stream, answered as a head) and `file` (`.fap`/`.fba` recordings).
pub fn sources() -> SourceRegistry {
    let mut r = SourceRegistry::empty();
    r.register(Box::new(crate::source::udp::UdpSourceFactory));
    r.register(Box::new(crate::source::file::FileSourceFactory));
    r.register(Box::new(crate::players::greta::GretaSourceFactory));
    r.register(Box::new(crate::players::vaps_source::VapsSourceFactory));
    r.register(Box::new(crate::players::fba_source::FbaTcpSourceFactory));
    r.register(Box::new(crate::players::fba_source::FbaUdpSourceFactory));
    #[cfg(feature = "zenoh")]
    r.register(Box::new(crate::zenoh::ZenohSourceFactory));
    r
}

// ---- Simulated heads listening on a real link ---------------------------------------------

/// Why [`listener`] could not open a simulated head's listening end.
#[derive(Debug, thiserror::Error)]
pub enum ListenOpenError {
    /// The address is not one a head can listen on.
    #[error(transparent)]
    Address(#[from] crate::link::listen::ListenAddressError),
    /// The `zenoh://` bus end could not be opened.
    #[cfg(feature = "zenoh")]
    #[error(transparent)]
    Bus(#[from] crate::zenoh::ZenohError),
    /// The head or its link could not start.
    #[error(transparent)]
    Listen(#[from] crate::sim::listen::ListenError),
}

/// A simulated head listening on `address` (`fapstream sim --listen`): a `zenoh://` bus end
/// with the `zenoh` feature, else a link's listening end
/// ([`crate::link::listen::ListenAddress`]: `udp://`, `serial://`, `can://`), with `spec`'s
/// faults between the link and the head.
pub fn listener(
    address: &str,
    profile: crate::head::Profile,
    spec: crate::sim::link::LinkSpec,
    seed: u64,
    options: crate::head::HeadOptions,
) -> Result<crate::sim::listen::Listener, ListenOpenError> {
    use crate::sim::listen::{ListenConfig, Listener};
    let shown = address.to_string();
    #[cfg(feature = "zenoh")]
    if let Some(bus) = crate::zenoh::bus_end(address)? {
        return Ok(Listener::on_bus(bus, shown, profile, spec, seed, options)?);
    }
    let address = crate::link::listen::ListenAddress::parse(address)?;
    Ok(Listener::open(ListenConfig {
        address,
        shown,
        profile,
        spec,
        seed,
        options,
    })?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_sink_scheme_is_registered_once() {
        let mut expected = vec![
            "udp",
            "serial",
            "can",
            "file",
            "loopback",
            "dynamixel",
            "maestro",
            "pca9685",
            "greta+stomp",
            "xface",
            "vaps",
            "fba+tcp",
            "fba+udp",
        ];
        if cfg!(feature = "zenoh") {
            expected.push("zenoh");
        }
        assert_eq!(sinks().schemes(), expected);
        assert_eq!(sinks().usage().len(), expected.len());
    }

    #[test]
    fn every_built_in_source_scheme_is_registered() {
        let mut expected = vec!["udp", "file", "greta+stomp", "vaps", "fba+tcp", "fba+udp"];
        if cfg!(feature = "zenoh") {
            expected.push("zenoh");
        }
        assert_eq!(sources().schemes(), expected);
    }
}
