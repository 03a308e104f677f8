//! Greta (ISIR / Télécom Paris) over ActiveMQ, both ways: `greta+stomp://HOST:61613`.
//!
//! Greta's `FAPSender` publishes frames, and its `FAPReceiver` takes them, as JMS text
//! messages on the topic `greta.FAP` (`auxiliary/ActiveMQ/.../semaine/FAPReceiver.java`,
//! `FAPSender.java`, `core/Util/.../AnimationParametersFrame.java`, read at `isir/greta`
//! 48345c5). fapstream speaks STOMP to the same broker (ActiveMQ serves STOMP on its
//! `stomp://` connector; a `SEND` without `content-length` arrives as the `TextMessage`
//! Greta's `TextReceiver` needs).
//!
//! **The message shape** ([`encode_message`], [`decode_message`]): the text is a newline,
//! then per frame a mask line (one token `0`/`1` per FAP from 1 on, each followed by a space)
//! and a value line (the frame number, then the value of each masked FAP in FAP order, each
//! followed by a space), each ended by `\n`. No header. Greta's reader splits the text on
//! `\n`/`\r` (empty lines vanish), takes lines in pairs, reads as many mask tokens as there
//! are (Greta writes 69; 68 are taken with the same values; more than 69 throw) and one
//! integer (`Integer.parseInt`) per masked FAP, FAP 1 and 2 included: so fapstream never
//! sends FAP 1/2 (their 4 and 6 fields would shift every later value) and sends 68 tokens.
//!
//! **Properties** (headers of the `SEND`, JMS properties on Greta's side), as `FAPSender`
//! sets them: `content-type=utterance`, `datatype=FAP`, `source` (here `fapstream`),
//! `event=single`, `content-id` (the stream's name and the time, ms; Greta's receiver uses it
//! as the request id), `usertime` and `content-creation-time` (Unix time, ms).
//!
//! **Frame numbers** are Greta's clock at 25 fps (`Timer.getTime() × 25`, seconds since the
//! Greta process started). Greta's frame list (`APFrameList.addFrame`) drops a frame whose
//! number is behind its current frame and holds one ahead until its time, so the sink numbers
//! frames `frame0 + round(t × 25)` (`t`: the frame's time in the stream) and takes `frame0=`
//! from the address (set it to Greta's current frame number; default 0, which a Greta that
//! has run longer than the stream plays at once, frame by frame, as they come). Frames are
//! sent at Greta's 25 fps whatever the stream's rate: a faster stream's frames within one
//! 40-ms Greta frame go as one (the newest, counted as merged).
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `user:password@` | the broker's STOMP login and passcode | none |
//! | `topic` | the topic | `greta.FAP` |
//! | `frame0` | sink: Greta's frame number for the stream's start | 0 |
//! | `masked` | sink: the masked-FAP policy ([`crate::fap::masked`]) | `none` (Greta holds) |
//! | `delay_ms` | source: extra playout delay beyond the measured jitter | 0 |
//! | `heartbeat_ms` | source: the broker's heart-beat period asked for (0: none); 3 missed ones count as a lost broker | 5000 |
//!
//! A lost broker is reconnected with a growing back-off (counted: the sink's
//! [`GretaFigures::reconnects`], the source's `io_errors`); the sink drops and counts the
//! frames meanwhile, the source holds the face where it was.

mod sink;
mod source;

use std::fmt::Write as _;
use std::net::ToSocketAddrs;
use std::time::Duration;

use fapstream_protocol::{FAP_COUNT, FapValues};

pub use sink::{GretaFigures, GretaSink, GretaSinkFactory};
pub use source::{GretaSource, GretaSourceFactory};

use super::stomp::{Credentials, StompFrame};
use crate::fap::masked::MaskedPolicy;
use crate::sink::{Address, AddressError};

/// The address scheme.
pub const SCHEME: &str = "greta+stomp";
/// Greta's FAP topic.
pub const DEFAULT_TOPIC: &str = "greta.FAP";
/// Greta's frame rate (`Constants.FRAME_PER_SECOND`).
pub const GRETA_FPS: f64 = 25.0;
/// Mask tokens fapstream writes per frame (FAP 1..=68).
pub const MASK_TOKENS: usize = 68;
/// Most mask tokens Greta's reader takes (its `FAPFrame` has 69 FAP slots after the null one).
pub const MAX_MASK_TOKENS: usize = 69;
/// How long connecting and the broker's answers may take.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// One frame as it travels on the topic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GretaFrame {
    /// Greta's frame number (its clock at 25 fps).
    pub number: i64,
    /// The values (FAP 1/2 never set).
    pub values: FapValues,
}

/// A message text that Greta's reader would not read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("Greta FAP message, line {line}: {reason}")]
pub struct GretaMessageError {
    /// The line (1-based, of the non-empty lines, as Greta's reader counts them).
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

/// Appends the message text for `frames` to `out` (see the module doc); returns how many
/// frames had FAP 1/2, which are not written.
pub fn encode_message(frames: &[GretaFrame], out: &mut String) -> usize {
    let mut high_level = 0;
    out.push('\n');
    for f in frames {
        let mask = f.values.mask;
        if mask.contains(1) || mask.contains(2) {
            high_level += 1;
        }
        for n in 1..=MASK_TOKENS {
            out.push_str(if n >= 3 && mask.contains(n) {
                "1 "
            } else {
                "0 "
            });
        }
        out.push('\n');
        let _ = write!(out, "{} ", f.number);
        for n in (3..=FAP_COUNT).filter(|&n| mask.contains(n)) {
            let _ = write!(out, "{} ", f.values.values[n - 1]);
        }
        out.push('\n');
    }
    high_level
}

/// The frames of a message text, read as Greta's `AnimationParametersFrameParser` reads them
/// (see the module doc). FAP 1/2 tokens (one each, as Greta reads them) and a 69th FAP are
/// read and dropped.
pub fn decode_message(text: &str) -> Result<Vec<GretaFrame>, GretaMessageError> {
    let lines: Vec<&str> = text.split(['\n', '\r']).filter(|l| !l.is_empty()).collect();
    let mut frames = Vec::with_capacity(lines.len() / 2);
    for (pair, chunk) in lines.chunks(2).enumerate() {
        let line = pair * 2 + 1;
        let err = |line: usize, reason: String| GretaMessageError { line, reason };
        let [masks, values] = chunk else {
            return Err(err(line, "a mask line without its value line".to_string()));
        };
        let mut values = values.split_whitespace();
        let number = values
            .next()
            .ok_or_else(|| err(line + 1, "empty value line".to_string()))?;
        let number: i32 = number.parse().map_err(|_| {
            err(
                line + 1,
                format!("frame number {number:?} is not an integer"),
            )
        })?;
        let mut v = FapValues::default();
        for (i, token) in masks.split_whitespace().enumerate() {
            let n = i + 1;
            if n > MAX_MASK_TOKENS {
                return Err(err(
                    line,
                    format!("more than {MAX_MASK_TOKENS} mask tokens"),
                ));
            }
            let bit: i32 = token
                .parse()
                .map_err(|_| err(line, format!("mask token {n} {token:?} is not an integer")))?;
            if bit != 1 {
                continue;
            }
            let value = values
                .next()
                .ok_or_else(|| err(line + 1, format!("no value for masked FAP {n}")))?;
            let value: i32 = value.parse().map_err(|_| {
                err(
                    line + 1,
                    format!("FAP {n} value {value:?} is not an integer"),
                )
            })?;
            if (3..=FAP_COUNT).contains(&n) {
                v.set(n, value);
            }
        }
        frames.push(GretaFrame {
            number: i64::from(number),
            values: v,
        });
    }
    Ok(frames)
}

/// The `SEND` frame carrying `text` to `topic`, with `FAPSender`'s properties; `content_id`
/// names the request, `now_ms` is the Unix time in ms.
pub fn send_frame(topic: &str, text: String, content_id: &str, now_ms: u64) -> StompFrame {
    let now = now_ms.to_string();
    StompFrame::new("SEND")
        .header("destination", &format!("/topic/{topic}"))
        .header("content-type", "utterance")
        .header("datatype", "FAP")
        .header("source", "fapstream")
        .header("event", "single")
        .header("content-id", content_id)
        .header("usertime", &now)
        .header("content-creation-time", &now)
        .body(text)
}

/// The Unix time, ms.
pub(crate) fn unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// A parsed `greta+stomp://` address.
#[derive(Clone, Debug, PartialEq)]
pub struct GretaAddress {
    /// The address as given.
    pub text: String,
    /// `HOST:PORT` of the broker's STOMP connector.
    pub broker: String,
    /// The host name (STOMP's virtual `host` header).
    pub host: String,
    /// Login and passcode.
    pub credentials: Credentials,
    /// The topic.
    pub topic: String,
    /// Sink: Greta's frame number at the stream's start.
    pub frame0: i64,
    /// Sink: the masked-FAP policy.
    pub masked: MaskedPolicy,
    /// Source: extra playout delay, µs.
    pub delay_us: u64,
    /// Source: the heart-beat period asked of the broker.
    pub heartbeat: Duration,
}

impl GretaAddress {
    /// Parses `address`, allowing the parameters in `keys`.
    pub fn parse(address: &Address, keys: &[&str]) -> Result<Self, AddressError> {
        address.expect_keys(keys)?;
        let target = address.target();
        let valid = target
            .to_socket_addrs()
            .is_ok_and(|mut a| a.next().is_some());
        let host = target.rsplit_once(':').map(|(h, _)| h).unwrap_or("");
        if !valid || host.is_empty() {
            return Err(address.bad_value(
                "target",
                target,
                "expected the broker's STOMP connector as HOST:PORT, e.g. 127.0.0.1:61613",
            ));
        }
        let topic = address.raw_param("topic").unwrap_or(DEFAULT_TOPIC);
        if topic.is_empty() || topic.contains(['/', ' ']) {
            return Err(address.bad_value(
                "topic",
                topic,
                "expected a topic name such as greta.FAP",
            ));
        }
        let masked = match address.raw_param("masked") {
            None => MaskedPolicy::default(),
            Some(p) => p
                .parse()
                .map_err(|e: crate::fap::masked::MaskedPolicyError| {
                    address.bad_value("masked", p, &e.to_string())
                })?,
        };
        let delay_ms = address.param::<u64>("delay_ms")?.unwrap_or(0);
        if delay_ms > 5000 {
            return Err(address.bad_value("delay_ms", &delay_ms.to_string(), "expected 0..=5000"));
        }
        let heartbeat_ms = address.param::<u64>("heartbeat_ms")?.unwrap_or(5000);
        if heartbeat_ms != 0 && !(100..=60_000).contains(&heartbeat_ms) {
            return Err(address.bad_value(
                "heartbeat_ms",
                &heartbeat_ms.to_string(),
                "expected 0 (none) or 100..=60000",
            ));
        }
        Ok(GretaAddress {
            text: address.as_str().to_string(),
            broker: target.to_string(),
            host: host.trim_matches(['[', ']']).to_string(),
            credentials: Credentials {
                login: address.user().map(str::to_string),
                passcode: address.password().map(str::to_string),
            },
            topic: topic.to_string(),
            frame0: address.param::<i64>("frame0")?.unwrap_or(0),
            masked,
            delay_us: delay_ms * 1000,
            heartbeat: Duration::from_millis(heartbeat_ms),
        })
    }

    /// The STOMP destination.
    pub fn destination(&self) -> String {
        format!("/topic/{}", self.topic)
    }

    /// The address with its password hidden.
    pub fn shown(&self) -> String {
        Address::parse(&self.text).map_or_else(|_| self.broker.clone(), |a| a.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(number: i64, pairs: &[(usize, i32)]) -> GretaFrame {
        let mut values = FapValues::default();
        for &(n, v) in pairs {
            values.set(n, v);
        }
        GretaFrame { number, values }
    }

    /// The text is what Greta's `AnimationParametersFrame2String` writes for the same frames
    /// (a leading newline from `FAPSender.send`, "0 "/"1 " per FAP, a value line with the
    /// frame number and a space after every value), but with 68 mask tokens.
    #[test]
    fn the_message_text_has_greta_s_shape() {
        let mut text = String::new();
        let mut f = frame(1200, &[(3, 150), (19, -80), (68, 7)]);
        f.values.mask.set(1, true);
        assert_eq!(encode_message(&[f, frame(1201, &[])], &mut text), 1);
        let lines: Vec<&str> = text.split('\n').collect();
        assert_eq!(lines.len(), 6, "{text:?}");
        assert_eq!(lines[0], "");
        let mask: Vec<&str> = lines[1].split(' ').collect();
        assert_eq!(
            mask.len(),
            MASK_TOKENS + 1,
            "68 tokens, each followed by a space"
        );
        assert_eq!(mask[MASK_TOKENS], "");
        let on: Vec<usize> = (0..MASK_TOKENS)
            .filter(|&i| mask[i] == "1")
            .map(|i| i + 1)
            .collect();
        assert_eq!(on, [3, 19, 68], "FAP 1 is never sent");
        assert_eq!(lines[2], "1200 150 -80 7 ");
        assert_eq!(lines[3], "0 ".repeat(MASK_TOKENS));
        assert_eq!((lines[4], lines[5]), ("1201 ", ""));
        assert_eq!(
            decode_message(&text).unwrap(),
            [
                frame(1200, &[(3, 150), (19, -80), (68, 7)]),
                frame(1201, &[])
            ]
        );
    }

    /// What Greta's own sender writes: 69 mask tokens, CR LF tolerated, FAP 1/2 one token.
    #[test]
    fn greta_s_own_messages_are_read_as_greta_reads_them() {
        let mut mask = vec!["0"; MAX_MASK_TOKENS];
        for n in [2, 19, 20, 69] {
            mask[n - 1] = "1";
        }
        let text = format!("\n{} \r\n7 5 300 301 9 \n", mask.join(" "));
        assert_eq!(
            decode_message(&text).unwrap(),
            [frame(7, &[(19, 300), (20, 301)])]
        );
        for (bad, line) in [
            ("\n1 0\n", 1),
            ("\n0 0 1\n3\n", 2),
            ("\n0 0 1\n3 1.5\n", 2),
            ("\nx\n3\n", 1),
            (&*format!("\n{}\n3\n", vec!["0"; 70].join(" ")), 1),
        ] {
            assert_eq!(decode_message(bad).unwrap_err().line, line, "{bad:?}");
        }
    }

    #[test]
    fn the_send_frame_carries_fap_sender_s_properties() {
        let f = send_frame("greta.FAP", "\nx".to_string(), "demo-1", 42);
        assert_eq!(f.get("destination"), Some("/topic/greta.FAP"));
        for (k, v) in [
            ("content-type", "utterance"),
            ("datatype", "FAP"),
            ("event", "single"),
            ("content-id", "demo-1"),
            ("usertime", "42"),
            ("content-creation-time", "42"),
        ] {
            assert_eq!(f.get(k), Some(v), "{k}");
        }
        assert_eq!(
            f.get("content-length"),
            None,
            "a TextMessage needs no content-length"
        );
    }

    #[test]
    fn addresses_parse_with_credentials_and_reject_bad_values() {
        let a = Address::parse(
            "greta+stomp://u:p%40ss@127.0.0.1:61613?topic=t.FAP&frame0=9&masked=hold",
        )
        .unwrap();
        let g = GretaAddress::parse(&a, &["topic", "frame0", "masked"]).unwrap();
        assert_eq!(
            (g.broker.as_str(), g.topic.as_str(), g.frame0),
            ("127.0.0.1:61613", "t.FAP", 9)
        );
        assert_eq!(g.credentials.passcode.as_deref(), Some("p@ss"));
        assert!(!g.shown().contains("p@ss"));
        for bad in [
            "greta+stomp://127.0.0.1",
            "greta+stomp://127.0.0.1:61613?masked=left",
            "greta+stomp://127.0.0.1:61613?topic=a/b",
            "greta+stomp://127.0.0.1:61613?nope=1",
        ] {
            let a = Address::parse(bad).unwrap();
            assert!(
                GretaAddress::parse(&a, &["topic", "masked"]).is_err(),
                "{bad}"
            );
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// Any text gives frames or an error naming a line, never a panic.
        #[test]
        fn the_message_reader_never_panics(text in "[0-9 \n\r\\-x.]{0,300}") {
            if let Err(e) = decode_message(&text) {
                proptest::prop_assert!(e.line >= 1);
            }
        }

        /// Frames encoded read back as they were (FAP 3..=68).
        #[test]
        fn messages_read_back(values in proptest::collection::vec((3usize..=68, -5000i32..5000), 0..20),
                              number in 0i64..1_000_000) {
            let f = frame(number, &values);
            let mut text = String::new();
            encode_message(&[f, f], &mut text);
            proptest::prop_assert_eq!(decode_message(&text).unwrap(), vec![f, f]);
        }
    }
}
