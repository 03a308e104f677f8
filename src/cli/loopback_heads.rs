//! `stream --to loopback?profile=PATH[&link=SPEC&seed=N]`: a simulated head (the device core
//! with that calibration profile, `sim::loopback::attach`) behind the in-process loopback link,
//! so a profile can be tried with no hardware.
//!
//! The simulator's keys (`profile`, `link`, `seed`) are taken out of the address before the
//! link registry sees it; the rest (`head`, `hb`, `key`, `tm`) is the loopback link's own.
//! Without `head=`, the host addresses the profile's `head_id`. At the end the head's figures
//! are reported beside the link's in the stream summary (JSON: the sink's `sim_head`).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use fapstream::engine::EngineStatus;
use fapstream::head::Profile;
use fapstream::link::loopback::LoopbackHub;
use fapstream::sim::LinkSpec;
use fapstream::sim::loopback::{LoopbackHeadReport, LoopbackSim, attach};
use fapstream::sink::Address;

/// Time left after the stream ends for its last frames (the neutral ones) to cross the
/// simulated link and reach the head before its figures are read.
const SETTLE: Duration = Duration::from_millis(200);

/// A `loopback` address asking for a simulated head, split into its parts.
#[derive(Clone, Debug, PartialEq)]
pub struct SimHeadAddress {
    /// The address the link registry opens (the simulator's keys removed, `head=` added).
    pub link_address: String,
    /// The loopback endpoint (`default` for a bare `loopback`).
    pub endpoint: String,
    /// The calibration profile.
    pub profile: PathBuf,
    /// The simulated link between the loopback link and the head (`trial --link` syntax).
    pub link: String,
    /// Seed of the simulated link.
    pub seed: u64,
    /// Whether the address gave `head=` itself.
    pub head_given: bool,
}

/// Splits `address` when it is a `loopback` address with `profile=`; `None` for any other
/// address (left to the registry as it is, malformed ones included, so the registry names
/// what is wrong). `link=` or `seed=` without `profile=` is an error.
pub fn parse(address: &str) -> anyhow::Result<Option<SimHeadAddress>> {
    let Ok(a) = Address::parse(address) else {
        return Ok(None);
    };
    if a.scheme() != "loopback" {
        return Ok(None);
    }
    let profile = match a.raw_param("profile") {
        Some("") => {
            bail!("{address}: profile= needs a path (e.g. profile=examples/heads/head3.toml)")
        }
        Some(p) => PathBuf::from(p),
        None if a.raw_param("link").is_some() || a.raw_param("seed").is_some() => {
            bail!("{address}: link= and seed= describe a simulated head; add profile=PATH")
        }
        None => return Ok(None),
    };
    let seed = a
        .raw_param("seed")
        .map(|v| {
            v.parse::<u64>()
                .with_context(|| format!("{address}: seed={v} is not a whole number"))
        })
        .transpose()?;
    let kept: Vec<String> = a
        .params()
        .iter()
        .filter(|(k, _)| !SIM_KEYS.contains(&k.as_str()))
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let base = address.split_once('?').map_or(address, |(base, _)| base);
    Ok(Some(SimHeadAddress {
        link_address: if kept.is_empty() {
            base.to_string()
        } else {
            format!("{base}?{}", kept.join("&"))
        },
        endpoint: match a.target() {
            "" => "default".to_string(),
            name => name.to_string(),
        },
        profile,
        link: a.raw_param("link").unwrap_or_default().to_string(),
        seed: seed.unwrap_or(1),
        head_given: a.raw_param("head").is_some(),
    }))
}

/// The address keys the simulator takes (the rest belong to the loopback link).
const SIM_KEYS: [&str; 3] = ["profile", "link", "seed"];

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
        let Some(mut a) = parse(address)? else {
            addresses.push(address.clone());
            continue;
        };
        if heads.iter().any(|h| h.address.endpoint == a.endpoint) {
            bail!(
                "--to {address}: loopback endpoint {:?} has a simulated head already",
                a.endpoint
            );
        }
        let profile = Profile::load(&a.profile, &super::trial::fap_by_name)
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

/// One simulated head serving a loopback endpoint of the stream.
struct SimHead {
    link_address: String,
    profile_path: PathBuf,
    channels: Vec<String>,
    sim: LoopbackSim,
}

/// The simulated heads of one `stream` run, attached.
pub struct SimHeads {
    heads: Vec<SimHead>,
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
            let channels = profile.channels.iter().map(|c| c.name.clone()).collect();
            let sim =
                attach(hub, &address.endpoint, profile, spec, address.seed).with_context(|| {
                    format!("{}: attaching the simulated head", address.link_address)
                })?;
            heads.push(SimHead {
                link_address: address.link_address,
                profile_path: address.profile,
                channels,
                sim,
            });
        }
        Ok(SimHeads { heads })
    }
}

impl SimHeads {
    /// Lets the last frames reach the heads, stops them and returns their figures with the
    /// address of their sink.
    pub fn finish(self) -> Vec<(String, LoopbackHeadReport)> {
        if !self.heads.is_empty() {
            std::thread::sleep(SETTLE);
        }
        self.heads
            .into_iter()
            .map(|h| {
                let report = LoopbackHeadReport::new(
                    h.profile_path.display().to_string(),
                    &h.channels,
                    h.sim.stop(),
                );
                (h.link_address, report)
            })
            .collect()
    }
}

/// Prints the stream summary with each simulated head's figures under its sink: in the
/// JSON as the sink's `sim_head` object, in the text after the sink lines.
pub fn print_summary(
    status: &EngineStatus,
    heads: &[(String, LoopbackHeadReport)],
    json: bool,
) -> anyhow::Result<()> {
    if heads.is_empty() {
        return super::stream::print_summary(status, json);
    }
    if json {
        let v = summary_json(status, heads)?;
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    super::stream::print_summary(status, false)?;
    print_heads(heads);
    Ok(())
}

/// The engine's figures as JSON, each simulated head's report in its sink's `sim_head`.
pub fn summary_json(
    status: &EngineStatus,
    heads: &[(String, LoopbackHeadReport)],
) -> anyhow::Result<serde_json::Value> {
    let mut v = serde_json::to_value(status)?;
    if let Some(sinks) = v.get_mut("sinks").and_then(|s| s.as_array_mut()) {
        for sink in sinks {
            let address = sink
                .get("address")
                .and_then(|a| a.as_str())
                .map(String::from);
            if let Some((_, report)) = heads.iter().find(|(a, _)| Some(a) == address.as_ref()) {
                sink["sim_head"] = serde_json::to_value(report)?;
            }
        }
    }
    Ok(v)
}

/// Each simulated head's figures and final positions, as text on stdout.
pub fn print_heads(heads: &[(String, LoopbackHeadReport)]) {
    for (address, r) in heads {
        let s = &r.summary;
        println!(
            "  {address}: simulated head {} ({}): {} frames in, {} applied, {} rejected, {} corrupted and {} stale applied, {} watchdog trips, {} Hellos answered, {} telemetry sent, latency p50 {:.2} ms",
            s.profile,
            r.profile_path,
            s.frames_in,
            s.frames_applied,
            s.frames_corrupted_detected,
            s.frames_corrupted_applied,
            s.frames_stale_applied,
            s.watchdog_trips,
            s.hellos_answered,
            s.telemetry_sent,
            s.latency_ms.p50
        );
        let positions: Vec<String> = r
            .positions
            .iter()
            .map(|p| format!("{} {:.0}", p.name, p.commanded))
            .collect();
        println!("    positions at the end: {}", positions.join(", "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_the_simulator_keys_from_the_link_keys() {
        let a = parse("loopback?profile=h.toml&hb=0&link=loss=0.1,latency=5ms&seed=7")
            .unwrap()
            .unwrap();
        assert_eq!(a.link_address, "loopback?hb=0");
        assert_eq!(a.endpoint, "default");
        assert_eq!(a.profile, PathBuf::from("h.toml"));
        assert_eq!(
            (a.link.as_str(), a.seed, a.head_given),
            ("loss=0.1,latency=5ms", 7, false)
        );
        let b = parse("loopback://bench?head=4&profile=x.toml")
            .unwrap()
            .unwrap();
        assert_eq!(
            (b.link_address.as_str(), b.endpoint.as_str()),
            ("loopback://bench?head=4", "bench")
        );
        assert!(b.head_given);
        assert_eq!(parse("loopback?hb=0").unwrap(), None);
        assert_eq!(parse("udp://127.0.0.1:9000?profile=x").unwrap(), None);
        assert!(parse("loopback?link=loss=0.1").is_err());
        assert!(parse("loopback?profile=").is_err());
        assert!(parse("loopback?profile=x&seed=-1").is_err());
    }
}
