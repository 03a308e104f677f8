//! VREng's VAPS messages, as its sources define them (`humanoid.cpp` the client,
//! `vaps.cpp` the server, `bap.cpp` the datagram parser):
//!
//! - **Control (TCP)**: text commands without terminator, each in its own write, though two
//!   may arrive in one read: `setup p=<udp port> r=<rate> ` (VREng writes the rate with two
//!   decimals and a trailing space; `a=<group>` and `t=<ttl>` ask for multicast, `f=<file>`
//!   plays at once), `play f=<file>`, `stop`, `teardown`. Tokens are split on spaces and tabs.
//! - **Frames (UDP)**: first a header datagram `2.1 NAME FPS COUNT ` (the parser resets its
//!   masks on it and keeps COUNT), then one datagram per frame: the 68 mask tokens, the frame
//!   number and the values of the masked FAPs, space-separated on one line with a trailing
//!   space (the client's receive buffer is not cleared between datagrams, so a datagram
//!   must end on a separator). A frame whose number is below COUNT is "end of frames" to the
//!   parser, so a live stream sends COUNT 0. An empty datagram ends the stream.
//! - FAPs 1 and 2 are sent masked off: VREng's parser takes one token per FAP and plays no
//!   viseme or expression. VREng divides 2.0 values by 20; this server sends 2.1.

use fapstream_protocol::FapValues;

/// The VAPS server's TCP port (`DEF_VAPS_PORT`).
pub const VAPS_PORT: u16 = 4150;
/// VREng's default multicast group (`DEF_VRENG_GROUP`).
pub const DEFAULT_GROUP: std::net::Ipv4Addr = std::net::Ipv4Addr::new(224, 255, 0, 25);
/// The client rate VREng's server assumes when none is given (`DEF_VRENG_RATE`).
pub const DEFAULT_CLIENT_RATE: f64 = 10.0;

/// One control command.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// `setup`: where and how fast the client wants frames.
    Setup(Setup),
    /// `play [f=FILE]`.
    Play {
        /// The file asked for (a live server ignores it).
        file: Option<String>,
    },
    /// `stop`.
    Stop,
    /// `teardown`.
    Teardown,
    /// Anything else (the original server ends the session on it).
    Unknown(String),
}

/// The fields of a `setup` command.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Setup {
    /// `p=`: the client's UDP port.
    pub port: Option<u16>,
    /// `r=`: the client's frame rate.
    pub rate: Option<f64>,
    /// `a=`: a multicast group.
    pub group: Option<std::net::Ipv4Addr>,
    /// `t=` was given: the client asks for multicast.
    pub multicast: bool,
    /// `f=`: play this file at once.
    pub file: Option<String>,
    /// Fields that did not parse, as given.
    pub bad: Vec<String>,
}

fn is_command(token: &str) -> bool {
    matches!(token, "setup" | "play" | "stop" | "teardown")
}

/// Splits what the client wrote (one read or several) into commands: a command word starts
/// a command, the `k=v` tokens after it are its fields.
pub fn parse_commands(text: &str) -> Vec<Command> {
    let mut out = Vec::new();
    let mut tokens = text
        .split([' ', '\t', '\r', '\n', '\0'])
        .filter(|t| !t.is_empty())
        .peekable();
    while let Some(word) = tokens.next() {
        let mut fields = Vec::new();
        while let Some(t) = tokens.peek() {
            if is_command(t) {
                break;
            }
            fields.push(tokens.next().unwrap_or_default());
        }
        out.push(match word {
            "setup" => Command::Setup(setup(&fields)),
            "play" => Command::Play {
                file: fields
                    .iter()
                    .find_map(|f| f.strip_prefix("f="))
                    .map(str::to_string),
            },
            "stop" => Command::Stop,
            "teardown" => Command::Teardown,
            other => Command::Unknown(
                std::iter::once(other)
                    .chain(fields)
                    .collect::<Vec<_>>()
                    .join(" "),
            ),
        });
    }
    out
}

fn setup(fields: &[&str]) -> Setup {
    let mut s = Setup::default();
    for f in fields {
        let Some((k, v)) = f.split_once('=') else {
            s.bad.push(f.to_string());
            continue;
        };
        let ok = match k {
            "p" => v.parse().map(|p| s.port = Some(p)).is_ok(),
            "r" => v
                .parse::<f64>()
                .ok()
                .filter(|r| r.is_finite() && *r >= 0.0)
                .map(|r| s.rate = Some(r))
                .is_some(),
            "a" => v.parse().map(|a| s.group = Some(a)).is_ok(),
            "t" => {
                s.multicast = true;
                true
            }
            "f" => {
                s.file = Some(v.to_string());
                true
            }
            _ => false,
        };
        if !ok {
            s.bad.push(f.to_string());
        }
    }
    s
}

/// The header datagram: `2.1 NAME FPS 0 ` (COUNT 0: a live stream has no end frame).
pub fn header_datagram(name: &str, fps: f64) -> String {
    let name: String = name
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    let name = if name.is_empty() { "fapstream" } else { &name };
    let fps = if fps.fract() == 0.0 {
        format!("{fps:.0}")
    } else {
        format!("{fps:.2}")
    };
    format!("2.1 {name} {fps} 0 ")
}

/// One frame's datagram: 68 mask tokens (FAPs 1 and 2 off), the frame number, the values.
pub fn frame_datagram(values: &FapValues, number: u64) -> String {
    let mut s = String::with_capacity(400);
    for fap in 1..=68 {
        s.push(if fap >= 3 && values.mask.contains(fap) {
            '1'
        } else {
            '0'
        });
        s.push(' ');
    }
    s.push_str(&number.to_string());
    s.push(' ');
    for fap in values.mask.iter().filter(|&f| f >= 3) {
        s.push_str(&values.values[fap - 1].to_string());
        s.push(' ');
    }
    s
}

/// A datagram as a VAPS client reads it.
#[derive(Clone, Debug, PartialEq)]
pub enum Datagram {
    /// A header: its version (20 or 21) and COUNT.
    Header {
        /// 20 for `2.0` (values divided by 20 on use), 21 for `2.1`.
        version: u8,
        /// The header's frame count.
        count: i64,
    },
    /// A frame: its number and values (FAPs 3..=68 of its mask).
    Frame {
        /// The frame number.
        number: i64,
        /// The values as sent (boxed: a frame is much larger than the other datagrams).
        values: Box<FapValues>,
    },
    /// The empty datagram: end of stream.
    End,
}

/// Why a datagram could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DatagramError {
    /// A frame came before any header.
    #[error("a frame before the header datagram")]
    NoHeader,
    /// A header other than FAP 2.0 or 2.1 (a BAP stream).
    #[error("header version {0:?} is not a FAP stream (2.0 or 2.1)")]
    NotFap(String),
    /// A token is missing or does not parse.
    #[error("token {index} ({what}): {token:?}")]
    Bad {
        /// 0-based token index.
        index: usize,
        /// What was expected.
        what: &'static str,
        /// The token ("" when missing).
        token: String,
    },
}

/// Reads one datagram the way VREng's parser splits it (on spaces), strictly: every mask
/// token must be 0 or 1 and every masked FAP must have a whole-number value. `have_header`:
/// whether a header came before (a frame without one is refused).
pub fn parse_datagram(text: &str, have_header: bool) -> Result<Datagram, DatagramError> {
    let mut tokens = text
        .split([' ', '\n', '\r', '\t'])
        .filter(|t| !t.is_empty());
    let Some(first) = tokens.next() else {
        return Ok(Datagram::End);
    };
    let bad = |index: usize, what: &'static str, token: Option<&str>| DatagramError::Bad {
        index,
        what,
        token: token.unwrap_or("").to_string(),
    };
    if first.contains('.') {
        let version = match first {
            "2.0" => 20,
            "2.1" => 21,
            v => return Err(DatagramError::NotFap(v.to_string())),
        };
        let _name = tokens.next().ok_or(bad(1, "name", None))?;
        let _fps = tokens.next().ok_or(bad(2, "fps", None))?;
        let c = tokens.next();
        let count = c
            .and_then(|c| c.parse::<f64>().ok())
            .ok_or(bad(3, "count", c))? as i64;
        return Ok(Datagram::Header { version, count });
    }
    if !have_header {
        return Err(DatagramError::NoHeader);
    }
    let mut values = FapValues::default();
    let mut masked = Vec::new();
    let mut read = 0;
    for (k, t) in std::iter::once(first)
        .chain(tokens.by_ref().take(67))
        .enumerate()
    {
        read += 1;
        match t {
            "1" => masked.push(k + 1),
            "0" => {}
            other => return Err(bad(k, "mask 0 or 1", Some(other))),
        }
    }
    if read < 68 {
        return Err(bad(read, "68 mask tokens", None));
    }
    let n = tokens.next();
    let number = n
        .and_then(|n| n.parse::<i64>().ok())
        .ok_or(bad(68, "frame number", n))?;
    for (k, fap) in masked.into_iter().enumerate() {
        let t = tokens.next();
        let v =
            t.and_then(|t| t.parse::<i32>().ok())
                .ok_or(bad(69 + k, "a whole-number value", t))?;
        if fap >= 3 {
            values.set(fap, v);
        }
    }
    Ok(Datagram::Frame {
        number,
        values: Box::new(values),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_commands_in_one_read_and_vrengs_setup_are_read() {
        let c = parse_commands("setup p=5002 r=25.00 play f=hi.fap");
        assert_eq!(
            c,
            [
                Command::Setup(Setup {
                    port: Some(5002),
                    rate: Some(25.0),
                    ..Setup::default()
                }),
                Command::Play {
                    file: Some("hi.fap".into())
                }
            ]
        );
        let m = parse_commands("setup a=224.255.0.25 p=7000 t=127 r=10.00 ");
        let Command::Setup(s) = &m[0] else { panic!() };
        assert!(s.multicast && s.group == Some(DEFAULT_GROUP));
        assert_eq!(parse_commands("stop"), [Command::Stop]);
        assert_eq!(parse_commands("teardown"), [Command::Teardown]);
        assert_eq!(
            parse_commands("hello x"),
            [Command::Unknown("hello x".into())]
        );
        let Command::Setup(s) = &parse_commands("setup p=x r=-1")[0] else {
            panic!()
        };
        assert_eq!(s.bad, ["p=x", "r=-1"]);
    }

    #[test]
    fn a_frame_datagram_reads_back_and_bad_ones_name_the_token() {
        let mut v = FapValues::default();
        v.set(3, 120);
        v.set(48, -340);
        let d = frame_datagram(&v, 7);
        assert!(d.ends_with(' ') && !d.contains('\n'));
        assert_eq!(d.split(' ').filter(|t| !t.is_empty()).count(), 68 + 1 + 2);
        assert_eq!(
            parse_datagram(&d, true),
            Ok(Datagram::Frame {
                number: 7,
                values: Box::new(v)
            })
        );
        assert_eq!(parse_datagram(&d, false), Err(DatagramError::NoHeader));
        assert_eq!(
            parse_datagram(&header_datagram("a b", 12.5), false),
            Ok(Datagram::Header {
                version: 21,
                count: 0
            })
        );
        assert_eq!(parse_datagram("", true), Ok(Datagram::End));
        let broken = d.replacen("120", "x", 1);
        assert!(matches!(
            parse_datagram(&broken, true),
            Err(DatagramError::Bad { index: 69, .. })
        ));
        assert!(matches!(
            parse_datagram("3.1 walk 10 0", false),
            Err(DatagramError::NotFap(_))
        ));
    }

    proptest::proptest! {
        #[test]
        fn any_text_is_read_without_panic(s in ".{0,400}") {
            let _ = parse_datagram(&s, true);
            let _ = parse_commands(&s);
        }
    }
}
