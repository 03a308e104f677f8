//! One way to say things on the command line: the value parsers every subcommand shares.
//!
//! - durations ([`duration`]): the library's one grammar, [`fapstream::duration`] (`10s`,
//!   `500ms`, `2m`, `1.5s`, `250us`; a bare number is refused, naming the units);
//! - frame rates ([`Fps`]): whole frames per second, [`Fps::MIN`]..=[`Fps::MAX`], for every
//!   `--fps` (negative numbers reach the parser, so `--fps -5` and `--fps=-5` say the same);
//! - socket addresses ([`socket_addr`]): `HOST:PORT` with a host name (`localhost`) resolved
//!   by the system resolver, whose first answer is taken.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::Duration;

use fapstream::duration::DurationError;

/// Parses a duration above zero (`--duration 10s`).
pub fn duration(text: &str) -> Result<Duration, DurationError> {
    fapstream::duration::parse_positive(text)
}

/// A frame rate given on the command line: whole frames per second in
/// [`Fps::MIN`]..=[`Fps::MAX`] (the protocol announces rates in whole Hz; the trial clock
/// steps in whole frames).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fps(u32);

impl Fps {
    /// The lowest rate accepted.
    pub const MIN: u32 = 1;
    /// The highest rate accepted.
    pub const MAX: u32 = 10_000;

    /// The rate in frames per second.
    pub fn get(self) -> u32 {
        self.0
    }

    /// The rate in Hz, for clocks and file headers.
    pub fn hz(self) -> f64 {
        f64::from(self.0)
    }
}

/// Why an `--fps` value was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FpsError {
    /// Not a number at all.
    #[error(
        "expected a whole number of frames per second, {}..={}",
        Fps::MIN,
        Fps::MAX
    )]
    NotANumber,
    /// A number with a fraction.
    #[error(
        "frames per second must be a whole number, {}..={}",
        Fps::MIN,
        Fps::MAX
    )]
    NotWhole,
    /// Outside the range.
    #[error("frames per second must be {}..={}", Fps::MIN, Fps::MAX)]
    OutOfRange,
}

/// Parses `--fps` ([`Fps`]).
pub fn fps(text: &str) -> Result<Fps, FpsError> {
    let t = text.trim();
    if let Ok(n) = t.parse::<i64>() {
        return u32::try_from(n)
            .ok()
            .filter(|n| (Fps::MIN..=Fps::MAX).contains(n))
            .map(Fps)
            .ok_or(FpsError::OutOfRange);
    }
    match t.parse::<f64>() {
        Ok(x) if x.is_finite() && (x < f64::from(Fps::MIN) || x > f64::from(Fps::MAX)) => {
            Err(FpsError::OutOfRange)
        }
        Ok(x) if x.is_finite() => Err(FpsError::NotWhole),
        _ => Err(FpsError::NotANumber),
    }
}

/// Why a `HOST:PORT` was refused.
#[derive(Debug, thiserror::Error)]
pub enum SocketAddrError {
    /// No `:PORT`, or a port that is not 1..=65535.
    #[error("expected HOST:PORT with a port 1..=65535 (e.g. 127.0.0.1:7878 or localhost:7878)")]
    Malformed,
    /// The resolver could not resolve the host (the resolver's reason follows).
    #[error("cannot resolve the host {host:?}: {reason}")]
    Unresolved {
        /// The host part.
        host: String,
        /// What the resolver said.
        reason: String,
    },
    /// The resolver answered with no address.
    #[error("the host {host:?} has no address")]
    NoAddress {
        /// The host part.
        host: String,
    },
}

/// Resolves `HOST:PORT` (an IP address, `[IPv6]`, or a name such as `localhost`) to the
/// first address the system resolver gives.
pub fn socket_addr(text: &str) -> Result<SocketAddr, SocketAddrError> {
    let t = text.trim();
    if let Ok(addr) = t.parse::<SocketAddr>() {
        return if addr.port() == 0 {
            Err(SocketAddrError::Malformed)
        } else {
            Ok(addr)
        };
    }
    let (host, port) = t.rsplit_once(':').ok_or(SocketAddrError::Malformed)?;
    let port: u16 = port
        .parse()
        .ok()
        .filter(|&p| p != 0)
        .ok_or(SocketAddrError::Malformed)?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(SocketAddrError::Malformed);
    }
    (host, port)
        .to_socket_addrs()
        .map_err(|e| SocketAddrError::Unresolved {
            host: host.into(),
            reason: e.to_string(),
        })?
        .next()
        .ok_or_else(|| SocketAddrError::NoAddress { host: host.into() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_whole_and_in_range() {
        assert_eq!(fps("100").unwrap().get(), 100);
        assert_eq!(fps(" 1 ").unwrap().hz(), 1.0);
        assert_eq!(fps("10000").unwrap().get(), 10_000);
        assert_eq!(fps("-5"), Err(FpsError::OutOfRange));
        assert_eq!(fps("0"), Err(FpsError::OutOfRange));
        assert_eq!(fps("10001"), Err(FpsError::OutOfRange));
        assert_eq!(fps("99999999999999999999"), Err(FpsError::OutOfRange));
        assert_eq!(fps("29.97"), Err(FpsError::NotWhole));
        assert_eq!(fps("-0.5"), Err(FpsError::OutOfRange));
        assert_eq!(fps("fast"), Err(FpsError::NotANumber));
        assert_eq!(fps("nan"), Err(FpsError::NotANumber));
    }

    #[test]
    fn socket_addrs_resolve_names() {
        assert_eq!(
            socket_addr("127.0.0.1:7878").unwrap(),
            "127.0.0.1:7878".parse().unwrap()
        );
        assert_eq!(socket_addr("[::1]:9").unwrap(), "[::1]:9".parse().unwrap());
        let local = socket_addr("localhost:7878").unwrap();
        assert!(local.ip().is_loopback() && local.port() == 7878, "{local}");
        assert!(matches!(
            socket_addr("localhost"),
            Err(SocketAddrError::Malformed)
        ));
        assert!(matches!(
            socket_addr("localhost:0"),
            Err(SocketAddrError::Malformed)
        ));
        assert!(matches!(
            socket_addr(":80"),
            Err(SocketAddrError::Malformed)
        ));
        assert!(matches!(
            socket_addr("no-such-host.invalid:80"),
            Err(SocketAddrError::Unresolved { .. })
        ));
    }
}

/// A `--lip-reference` that is neither `jaw` nor `neutral`.
#[derive(Debug, thiserror::Error)]
#[error("{0:?}: expected jaw or neutral")]
pub struct BadLipReference(String);

/// Parses `--lip-reference`.
pub fn lip_reference(s: &str) -> Result<fapstream::fap::LipReference, BadLipReference> {
    fapstream::fap::LipReference::parse(s).ok_or_else(|| BadLipReference(s.into()))
}
