//! A `loopback` address asking for a simulated head (`loopback?profile=PATH[&link=SPEC&seed=N]`):
//! the simulator's keys (`profile`, `link`, `seed`) split from the loopback link's own
//! (`head`, `hb`, `key`, `tm`, ...), which the link registry parses.

use std::path::PathBuf;

use crate::sink::Address;

/// Why a `loopback` address's simulator keys are wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SimHeadAddressError {
    /// `profile=` with no path.
    #[error("{0}: profile= needs a path (e.g. profile=examples/heads/head3.toml)")]
    EmptyProfile(String),
    /// `link=` or `seed=` without `profile=`.
    #[error("{0}: link= and seed= describe a simulated head; add profile=PATH")]
    NoProfile(String),
    /// `seed=` that is not a whole number.
    #[error("{address}: seed={value} is not a whole number")]
    BadSeed {
        /// The address.
        address: String,
        /// The value given.
        value: String,
    },
}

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

impl SimHeadAddress {
    /// Splits `address` when it is a `loopback` address with `profile=`; `None` for any other
    /// address (left to the registry as it is, malformed ones included, so the registry names
    /// what is wrong). `link=` or `seed=` without `profile=` is an error.
    pub fn parse(address: &str) -> Result<Option<SimHeadAddress>, SimHeadAddressError> {
        let Ok(a) = Address::parse(address) else {
            return Ok(None);
        };
        if a.scheme() != "loopback" {
            return Ok(None);
        }
        let profile = match a.raw_param("profile") {
            Some("") => return Err(SimHeadAddressError::EmptyProfile(address.to_string())),
            Some(p) => PathBuf::from(p),
            None if a.raw_param("link").is_some() || a.raw_param("seed").is_some() => {
                return Err(SimHeadAddressError::NoProfile(address.to_string()));
            }
            None => return Ok(None),
        };
        let seed = a
            .raw_param("seed")
            .map(|v| {
                v.parse::<u64>().map_err(|_| SimHeadAddressError::BadSeed {
                    address: address.to_string(),
                    value: v.to_string(),
                })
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
}

/// The address keys the simulator takes (the rest belong to the loopback link).
const SIM_KEYS: [&str; 3] = ["profile", "link", "seed"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_the_simulator_keys_from_the_link_keys() {
        let a =
            SimHeadAddress::parse("loopback?profile=h.toml&hb=0&link=loss=0.1,latency=5ms&seed=7")
                .unwrap()
                .unwrap();
        assert_eq!(a.link_address, "loopback?hb=0");
        assert_eq!(a.endpoint, "default");
        assert_eq!(a.profile, PathBuf::from("h.toml"));
        assert_eq!(
            (a.link.as_str(), a.seed, a.head_given),
            ("loss=0.1,latency=5ms", 7, false)
        );
        let b = SimHeadAddress::parse("loopback://bench?head=4&profile=x.toml")
            .unwrap()
            .unwrap();
        assert_eq!(
            (b.link_address.as_str(), b.endpoint.as_str()),
            ("loopback://bench?head=4", "bench")
        );
        assert!(b.head_given);
        assert_eq!(SimHeadAddress::parse("loopback?hb=0").unwrap(), None);
        assert_eq!(
            SimHeadAddress::parse("udp://127.0.0.1:9000?profile=x").unwrap(),
            None
        );
        assert!(SimHeadAddress::parse("loopback?link=loss=0.1").is_err());
        assert!(SimHeadAddress::parse("loopback?profile=").is_err());
        assert!(SimHeadAddress::parse("loopback?profile=x&seed=-1").is_err());
    }
}
