//! The `--to` side of `stream`, `play`, `relay` and `say`, written once: every address
//! checked before anything slow starts ([`check`]), then the sink registry, the simulated
//! heads of `loopback?profile=` addresses and the live view opened together
//! ([`Destinations`]); and the `--from` side of `relay` and `view` ([`open_source`]).

use std::path::Path;

use anyhow::Context;
use fapstream::link::LinkAddress;
use fapstream::link::loopback::LoopbackHub;
use fapstream::model::FaceModel;
use fapstream::sink::SinkRegistry;

use super::loopback_heads::{Plan, SimHeads};
use super::view_args::{Attached, ViewArgs};

/// Opens the `--from` source of `relay` and `view`, and the rate to run it at: `fps` when
/// given, else the source's own (a recording's, Greta's 25), else 100 Hz.
pub fn open_source(
    from: &str,
    fps: Option<super::args::Fps>,
) -> anyhow::Result<(fapstream::source::Opened, f64)> {
    let opened = fapstream::registry::sources()
        .open(from)
        .with_context(|| format!("--from {from}"))?;
    let hz = fps
        .map(super::args::Fps::hz)
        .or(opened.rate_hz)
        .unwrap_or(100.0);
    Ok((opened, hz))
}

/// Checks every `--to` address: simulated heads' profiles loaded and link specs parsed
/// ([`super::loopback_heads::plan`]), then every address as the registry will open it
/// ([`check_sinks`]). Errors name the address.
pub fn check(to: &[String]) -> anyhow::Result<Plan> {
    let plan = super::loopback_heads::plan(to)?;
    check_sinks("--to", &plan.addresses)?;
    Ok(plan)
}

/// Validates every sink address (its scheme, target and parameters, as the registry will
/// open it), resolves the host of each `udp://` one and checks that each `file://`
/// recording's directory exists, so that a wrong address fails at once, before a model is
/// fitted or a recording read. `option` names the flag (`--to`). Serial ports and CAN
/// interfaces are not required at start: their links reopen with backoff.
pub fn check_sinks(option: &str, addresses: &[String]) -> anyhow::Result<()> {
    let registry = fapstream::registry::sinks();
    for address in addresses {
        registry
            .create(address)
            .with_context(|| format!("{option} {address}"))?;
        match fapstream::link::parse_address(address) {
            Ok(LinkAddress::Udp { target, .. }) => {
                super::args::socket_addr(&target).with_context(|| format!("{option} {address}"))?;
            }
            Ok(LinkAddress::File { path, .. }) => {
                let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
                if let Some(dir) = dir.filter(|d| !d.is_dir()) {
                    anyhow::bail!(
                        "{option} {address}: the recording's directory {} does not exist",
                        dir.display()
                    );
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// The sinks of one run: the registry (with the loopback hub the simulated heads share),
/// the addresses as the registry takes them (the view's own added), and the view.
pub struct Destinations {
    /// Every sink scheme, the loopback link's bound to this run's hub.
    pub registry: SinkRegistry,
    /// The addresses to open, in `--to` order, then the view's.
    pub addresses: Vec<String>,
    /// The live view, when `--view` was given.
    pub view: Attached,
    hub: LoopbackHub,
    heads: Option<Plan>,
}

impl Destinations {
    /// Opens the registry and the view for a checked `plan`; without `--mesh`, the view
    /// draws `model`'s mean face when one is given (the model file and the model).
    pub fn open(
        plan: Plan,
        view: &ViewArgs,
        model: Option<(&Path, &FaceModel)>,
    ) -> anyhow::Result<Destinations> {
        let hub = LoopbackHub::new();
        let mut registry = fapstream::registry::sinks_with_loopback(hub.clone());
        let mut addresses = plan.addresses.clone();
        let view = view.open_with_model(&mut registry, &mut addresses, model)?;
        Ok(Destinations {
            registry,
            addresses,
            view,
            hub,
            heads: Some(plan),
        })
    }

    /// The loopback hub this run's `loopback` addresses connect to (`demo` attaches its own
    /// simulated head there).
    pub fn hub(&self) -> LoopbackHub {
        self.hub.clone()
    }

    /// Attaches the planned simulated heads (their clocks start now): call it just before
    /// the pipeline opens the links, once.
    pub fn attach_heads(&mut self) -> anyhow::Result<SimHeads> {
        let plan = self
            .heads
            .take()
            .context("the simulated heads were attached already")?;
        plan.attach(&self.hub)
    }
}
