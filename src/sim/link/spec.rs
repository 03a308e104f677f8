//! [`LinkSpec`]: what a simulated link is like, and its parser for strings such as
//! `baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s`.
//!
//! Keys (comma separated `key=value`, each at most once except `drop_at` / `restore_at`):
//!
//! | key | value | meaning |
//! |---|---|---|
//! | `baud` | integer > 0 | serial link, 8N1 (10 bits per byte), COBS framing |
//! | `can` | `classic` or `fd` | CAN link with 29-bit identifiers (`PROTOCOL.md` §7) |
//! | `bitrate` | bit/s, e.g. `1M`, `500k` | CAN nominal bit rate (default 1 Mbit/s); for datagrams the link rate (default unlimited) |
//! | `data_bitrate` | bit/s | CAN FD data-phase rate (default 5 Mbit/s) |
//! | `latency` | duration | one-way delay after the last bit left the sender |
//! | `jitter` | duration | extra delay, uniform in 0..=jitter, per unit (first in, first out is kept) |
//! | `loss` | probability | each unit (serial frame, CAN frame, datagram) lost |
//! | `ber` | probability | each bit on the wire flipped |
//! | `dup` | probability | each message delivered twice |
//! | `reorder` | probability | each message held back by up to `reorder_delay`, so later ones overtake it |
//! | `reorder_delay` | duration | the longest hold-back (default 30 ms) |
//! | `queue` | integer ≥ 0 | messages that may wait for the transmitter (default 1); more are dropped, oldest first |
//! | `drop_at`, `restore_at` | time | the link goes down / comes back; may repeat, paired in order |
//!
//! Durations and times take a unit: `us` (`µs`), `ms`, `s`, `m` or `h` ([`crate::duration`]).
//! Rates take an optional `k` or `M`.
//! Without `baud` or `can` the link carries UDP-style datagrams.

use std::fmt;

use fapstream_protocol::can::CanKind;

/// How messages are delimited and how many bits they cost on the wire.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transport {
    /// One message per datagram; `bitrate` (bit/s) limits the link when given, counting the
    /// Ethernet, IPv4 and UDP overhead of every datagram.
    Datagram {
        /// Link rate, bit/s (`None` = unlimited).
        bitrate: Option<u64>,
    },
    /// COBS frames with a `0x00` delimiter over a UART at `baud`, 8N1.
    Serial {
        /// Baud rate (bits per second, start and stop bits included).
        baud: u64,
    },
    /// CAN transfers of classic or FD frames.
    Can {
        /// Classic (8-byte) or FD (64-byte) frames.
        kind: CanKind,
        /// Nominal (arbitration) bit rate, bit/s.
        bitrate: u64,
        /// Data-phase bit rate for CAN FD, bit/s.
        data_bitrate: u64,
    },
}

/// One scheduled disconnect: the link is down from `drop_at_us` until `restore_at_us`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Outage {
    /// When the link goes down, µs from the start.
    pub drop_at_us: u64,
    /// When it comes back (`None` = never).
    pub restore_at_us: Option<u64>,
}

impl Outage {
    /// Whether the link is down at `t_us`.
    pub fn covers(&self, t_us: u64) -> bool {
        t_us >= self.drop_at_us && self.restore_at_us.is_none_or(|r| t_us < r)
    }

    /// Whether the outage overlaps the interval `from_us..=to_us`.
    pub fn overlaps(&self, from_us: u64, to_us: u64) -> bool {
        to_us >= self.drop_at_us && self.restore_at_us.is_none_or(|r| from_us < r)
    }
}

/// Everything a simulated link does to the messages it carries. [`LinkSpec::default`] is a
/// perfect datagram link: no delay, no loss, unlimited bandwidth.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpec {
    /// Framing and bandwidth.
    pub transport: Transport,
    /// One-way delay, µs.
    pub latency_us: u64,
    /// Largest extra delay, µs (uniform).
    pub jitter_us: u64,
    /// Probability that a unit is lost.
    pub loss: f64,
    /// Bit error rate.
    pub ber: f64,
    /// Probability that a message is delivered twice.
    pub dup: f64,
    /// Probability that a message is held back.
    pub reorder: f64,
    /// Longest hold-back of a reordered message, µs.
    pub reorder_delay_us: u64,
    /// Messages that may wait for the transmitter.
    pub queue: usize,
    /// Scheduled disconnects, in time order.
    pub outages: Vec<Outage>,
}

/// Default nominal CAN bit rate.
pub const DEFAULT_CAN_BITRATE: u64 = 1_000_000;
/// Default CAN FD data-phase bit rate.
pub const DEFAULT_FD_DATA_BITRATE: u64 = 5_000_000;
/// Default hold-back of a reordered message.
pub const DEFAULT_REORDER_DELAY_US: u64 = 30_000;

impl Default for LinkSpec {
    fn default() -> Self {
        LinkSpec {
            transport: Transport::Datagram { bitrate: None },
            latency_us: 0,
            jitter_us: 0,
            loss: 0.0,
            ber: 0.0,
            dup: 0.0,
            reorder: 0.0,
            reorder_delay_us: DEFAULT_REORDER_DELAY_US,
            queue: 1,
            outages: Vec::new(),
        }
    }
}

/// Why a link spec string was refused. The message names the key and the value.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("link spec: {message}")]
pub struct SpecError {
    /// What is wrong, naming the key and value.
    pub message: String,
}

fn err<T>(message: String) -> Result<T, SpecError> {
    Err(SpecError { message })
}

/// Parses a duration or time such as `5s`, `250ms`, `100us`, `1.5s` (the grammar of
/// [`crate::duration`]), in whole µs; `key` names it in the error.
pub(super) fn parse_duration_us(key: &str, value: &str) -> Result<u64, SpecError> {
    crate::duration::parse_us(value).map_err(|e| SpecError {
        message: format!("{key}={value}: {e}"),
    })
}

fn parse_probability(key: &str, value: &str) -> Result<f64, SpecError> {
    let x: f64 = value.trim().parse().map_err(|_| SpecError {
        message: format!("{key}={value}: not a number (a probability 0..1)"),
    })?;
    if !(0.0..=1.0).contains(&x) {
        return err(format!("{key}={value}: must be a probability in 0..=1"));
    }
    Ok(x)
}

fn parse_rate(key: &str, value: &str) -> Result<u64, SpecError> {
    let v = value.trim();
    let (number, scale) = if let Some(n) = v.strip_suffix(['M', 'm']) {
        (n, 1e6)
    } else if let Some(n) = v.strip_suffix(['k', 'K']) {
        (n, 1e3)
    } else {
        (v, 1.0)
    };
    let x: f64 = number.trim().parse().map_err(|_| SpecError {
        message: format!("{key}={value}: not a rate (bit/s, e.g. 115200, 500k, 1M)"),
    })?;
    let r = x * scale;
    if !(1.0..=1e12).contains(&r) {
        return err(format!("{key}={value}: must be between 1 and 1e12 bit/s"));
    }
    Ok(r.round() as u64)
}

fn parse_count(key: &str, value: &str) -> Result<usize, SpecError> {
    let n: usize = value.trim().parse().map_err(|_| SpecError {
        message: format!("{key}={value}: not a whole number"),
    })?;
    if n > 1_000_000 {
        return err(format!("{key}={value}: at most 1000000"));
    }
    Ok(n)
}

/// The transport of a spec from its `baud`, `can`, `bitrate` and `data_bitrate` keys.
fn transport(
    baud: Option<u64>,
    can: Option<CanKind>,
    bitrate: Option<u64>,
    data_bitrate: Option<u64>,
) -> Result<Transport, SpecError> {
    Ok(match (baud, can) {
        (Some(_), Some(_)) => return err("baud and can both given: choose one link".into()),
        (Some(baud), None) => {
            if bitrate.is_some() || data_bitrate.is_some() {
                return err("bitrate/data_bitrate apply to can or datagram links, not baud".into());
            }
            Transport::Serial { baud }
        }
        (None, Some(kind)) => {
            if kind == CanKind::Classic && data_bitrate.is_some() {
                return err("data_bitrate needs can=fd".into());
            }
            Transport::Can {
                kind,
                bitrate: bitrate.unwrap_or(DEFAULT_CAN_BITRATE),
                data_bitrate: data_bitrate.unwrap_or(DEFAULT_FD_DATA_BITRATE),
            }
        }
        (None, None) => {
            if data_bitrate.is_some() {
                return err("data_bitrate needs can=fd".into());
            }
            Transport::Datagram { bitrate }
        }
    })
}

/// The outages of a spec from its `drop_at` and `restore_at` keys (in order, each restore
/// after its drop and before the next drop).
fn outages(drops: &[u64], restores: &[u64]) -> Result<Vec<Outage>, SpecError> {
    let mut out = Vec::with_capacity(drops.len());
    if restores.len() > drops.len() {
        return err(format!(
            "restore_at={}us without a drop_at before it",
            restores[drops.len()]
        ));
    }
    let mut last_end = 0u64;
    for (i, &drop_at_us) in drops.iter().enumerate() {
        let restore_at_us = restores.get(i).copied();
        if i > 0 && drop_at_us < last_end {
            return err(format!(
                "drop_at number {} ({}) is before the previous restore_at",
                i + 1,
                fmt_us(drop_at_us)
            ));
        }
        match restore_at_us {
            Some(r) if r <= drop_at_us => {
                return err(format!(
                    "restore_at={} must come after drop_at={}",
                    fmt_us(r),
                    fmt_us(drop_at_us)
                ));
            }
            Some(r) => last_end = r,
            None => {
                if i + 1 < drops.len() {
                    return err(format!(
                        "drop_at={} has no restore_at, yet another drop_at follows",
                        fmt_us(drop_at_us)
                    ));
                }
            }
        }
        out.push(Outage {
            drop_at_us,
            restore_at_us,
        });
    }
    Ok(out)
}

impl LinkSpec {
    /// Parses a spec string (see the module docs). An empty string is the perfect link.
    pub fn parse(s: &str) -> Result<LinkSpec, SpecError> {
        let mut spec = LinkSpec::default();
        let mut seen: Vec<&str> = Vec::new();
        let mut baud = None;
        let mut can = None;
        let mut bitrate = None;
        let mut data_bitrate = None;
        let mut drops = Vec::new();
        let mut restores = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((key, value)) = part.split_once('=') else {
                return err(format!("{part:?}: expected key=value"));
            };
            let (key, value) = (key.trim(), value.trim());
            let repeatable = matches!(key, "drop_at" | "restore_at");
            if !repeatable && seen.contains(&key) {
                return err(format!("{key} given twice"));
            }
            seen.push(key);
            match key {
                "baud" => baud = Some(parse_rate(key, value)?),
                "can" => {
                    can = Some(match value {
                        "classic" => CanKind::Classic,
                        "fd" => CanKind::Fd,
                        _ => return err(format!("can={value}: use can=classic or can=fd")),
                    })
                }
                "bitrate" => bitrate = Some(parse_rate(key, value)?),
                "data_bitrate" => data_bitrate = Some(parse_rate(key, value)?),
                "latency" => spec.latency_us = parse_duration_us(key, value)?,
                "jitter" => spec.jitter_us = parse_duration_us(key, value)?,
                "loss" => spec.loss = parse_probability(key, value)?,
                "ber" => spec.ber = parse_probability(key, value)?,
                "dup" => spec.dup = parse_probability(key, value)?,
                "reorder" => spec.reorder = parse_probability(key, value)?,
                "reorder_delay" => spec.reorder_delay_us = parse_duration_us(key, value)?,
                "queue" => spec.queue = parse_count(key, value)?,
                "drop_at" => drops.push(parse_duration_us(key, value)?),
                "restore_at" => restores.push(parse_duration_us(key, value)?),
                _ => {
                    return err(format!(
                        "unknown key {key:?} (keys: baud, can, bitrate, data_bitrate, latency, \
                         jitter, loss, ber, dup, reorder, reorder_delay, queue, drop_at, restore_at)"
                    ));
                }
            }
        }
        spec.transport = transport(baud, can, bitrate, data_bitrate)?;
        spec.outages = outages(&drops, &restores)?;
        Ok(spec)
    }

    /// Whether the link is down at `t_us`.
    pub fn is_down(&self, t_us: u64) -> bool {
        self.outages.iter().any(|o| o.covers(t_us))
    }

    /// Whether any outage overlaps `from_us..=to_us`.
    pub fn down_during(&self, from_us: u64, to_us: u64) -> bool {
        self.outages.iter().any(|o| o.overlaps(from_us, to_us))
    }
}

/// Formats µs the way the spec writes times.
pub(super) fn fmt_us(us: u64) -> String {
    if us.is_multiple_of(1_000_000) {
        format!("{}s", us / 1_000_000)
    } else if us.is_multiple_of(1000) {
        format!("{}ms", us / 1000)
    } else {
        format!("{us}us")
    }
}

impl fmt::Display for LinkSpec {
    /// The canonical spec string: parses back to the same spec.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        match self.transport {
            Transport::Datagram { bitrate } => {
                if let Some(b) = bitrate {
                    parts.push(format!("bitrate={b}"));
                }
            }
            Transport::Serial { baud } => parts.push(format!("baud={baud}")),
            Transport::Can {
                kind,
                bitrate,
                data_bitrate,
            } => {
                parts.push(format!(
                    "can={}",
                    if kind == CanKind::Classic {
                        "classic"
                    } else {
                        "fd"
                    }
                ));
                parts.push(format!("bitrate={bitrate}"));
                if kind == CanKind::Fd {
                    parts.push(format!("data_bitrate={data_bitrate}"));
                }
            }
        }
        let durations = [
            ("latency", self.latency_us, 0),
            ("jitter", self.jitter_us, 0),
            (
                "reorder_delay",
                self.reorder_delay_us,
                DEFAULT_REORDER_DELAY_US,
            ),
        ];
        for (key, v, default) in durations {
            if v != default {
                parts.push(format!("{key}={}", fmt_us(v)));
            }
        }
        for (key, p) in [
            ("loss", self.loss),
            ("ber", self.ber),
            ("dup", self.dup),
            ("reorder", self.reorder),
        ] {
            if p != 0.0 {
                parts.push(format!("{key}={p:?}"));
            }
        }
        if self.queue != 1 {
            parts.push(format!("queue={}", self.queue));
        }
        for o in &self.outages {
            parts.push(format!("drop_at={}", fmt_us(o.drop_at_us)));
            if let Some(r) = o.restore_at_us {
                parts.push(format!("restore_at={}", fmt_us(r)));
            }
        }
        f.write_str(&parts.join(","))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_issue_example() {
        let s =
            LinkSpec::parse("baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s")
                .unwrap();
        assert_eq!(s.transport, Transport::Serial { baud: 115_200 });
        assert_eq!(s.loss, 0.2);
        assert_eq!(s.ber, 1e-4);
        assert_eq!(s.reorder, 0.05);
        assert_eq!(
            s.outages,
            vec![Outage {
                drop_at_us: 5_000_000,
                restore_at_us: Some(7_000_000)
            }]
        );
        assert_eq!(LinkSpec::parse(&s.to_string()).unwrap(), s);
    }

    #[test]
    fn errors_name_key_and_value() {
        let e = |s: &str| LinkSpec::parse(s).unwrap_err().message;
        assert!(e("loss=1.5").contains("loss=1.5"));
        assert!(e("latency=5").contains("latency=5: give a unit"));
        assert!(e("colour=red").contains("\"colour\""));
        assert!(e("can=ethernet").contains("can=ethernet"));
        assert!(e("baud=fast").contains("baud=fast"));
        assert!(e("drop_at=7s,restore_at=5s").contains("restore_at=5s"));
        assert!(e("restore_at=5s").contains("without a drop_at"));
        assert!(e("loss=0.1,loss=0.2").contains("loss given twice"));
        assert!(e("baud=9600,can=fd").contains("choose one"));
    }

    #[test]
    fn can_and_durations() {
        let s = LinkSpec::parse("can=fd,bitrate=500k,data_bitrate=2M,latency=1.5ms,jitter=250us")
            .unwrap();
        assert_eq!(
            s.transport,
            Transport::Can {
                kind: CanKind::Fd,
                bitrate: 500_000,
                data_bitrate: 2_000_000
            }
        );
        assert_eq!(s.latency_us, 1500);
        assert_eq!(s.jitter_us, 250);
        assert_eq!(LinkSpec::parse(&s.to_string()).unwrap(), s);
    }
}
