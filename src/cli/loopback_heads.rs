//! `stream --to loopback?profile=PATH[&link=SPEC&seed=N]`: a simulated head (the device core
//! with that calibration profile, `sim::loopback::attach`) behind the in-process loopback link,
//! so a profile can be tried with no hardware.
//!
//! The simulator's keys (`profile`, `link`, `seed`) are taken out of the address before the
//! link registry sees it; the rest (`head`, `hb`, `key`, `tm`) is the loopback link's own.
//! Without `head=`, the host addresses the profile's `head_id`. The head publishes its figures
//! through the link to the loopback sink (`sim::loopback::attach_reporting`), so they appear
//! in the sink's status, the status line and the stream summary (JSON: the sink's `sim_head`).

use anyhow::{Context, bail};
use fapstream::head::Profile;
use fapstream::link::loopback::LoopbackHub;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::loopback::{LoopbackSim, SimHeadAddress, attach_reporting};

/// A head to attach: its address parts, profile and simulated link, checked.
struct Planned {
    address: SimHeadAddress,
    profile: Profile,
    spec: LinkSpec,
}

/// The `--to` addresses checked, with the heads still to attach.
pub struct Plan {
    /// The `--to` addresses as the link registry takes them.
    pub addresses: Vec<String>,
    heads: Vec<Planned>,
}

/// Checks every `--to` address: each `loopback?profile=` one has its profile loaded and its
/// link spec parsed (errors name the address); other addresses pass through.
pub fn plan(to: &[String]) -> anyhow::Result<Plan> {
    let mut addresses = Vec::with_capacity(to.len());
    let mut heads: Vec<Planned> = Vec::new();
    for address in to {
        let Some(mut a) = SimHeadAddress::parse(address)? else {
            addresses.push(address.clone());
            continue;
        };
        if heads.iter().any(|h| h.address.endpoint == a.endpoint) {
            bail!(
                "--to {address}: loopback endpoint {:?} has a simulated head already",
                a.endpoint
            );
        }
        let profile = Profile::load(&a.profile, &fapstream::fap::number_by_name)
            .with_context(|| format!("--to {address}"))?;
        let spec = LinkSpec::parse(&a.link).with_context(|| format!("--to {address}: link="))?;
        if !a.head_given {
            let sep = if a.link_address.contains('?') {
                '&'
            } else {
                '?'
            };
            a.link_address = format!("{}{sep}head={}", a.link_address, profile.head_id);
        }
        addresses.push(a.link_address.clone());
        heads.push(Planned {
            address: a,
            profile,
            spec,
        });
    }
    Ok(Plan { addresses, heads })
}

/// The simulated heads of one run, attached; each reports to its loopback sink (JSON:
/// the sink's `sim_head`) through the link, so they only need stopping at the end.
pub struct SimHeads {
    heads: Vec<LoopbackSim>,
}

impl Plan {
    /// Attaches every planned head to `hub` (its clock starts now), before the stream opens
    /// the loopback links.
    pub fn attach(self, hub: &LoopbackHub) -> anyhow::Result<SimHeads> {
        let mut heads = Vec::with_capacity(self.heads.len());
        for Planned {
            address,
            profile,
            spec,
        } in self.heads
        {
            let path = address.profile.display().to_string();
            let sim = attach_reporting(hub, &address.endpoint, profile, path, spec, address.seed)
                .with_context(|| {
                format!("{}: attaching the simulated head", address.link_address)
            })?;
            heads.push(sim);
        }
        Ok(SimHeads { heads })
    }
}

impl SimHeads {
    /// Stops the heads (after the stream: their final reports reached their sinks).
    pub fn finish(self) {
        for h in self.heads {
            h.stop();
        }
    }
}
