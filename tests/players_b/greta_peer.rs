//! A stand-in for Greta on the broker, written from Greta's sources (reference
//! `fap-players.md` §2; `FAPSender`, `FAPReceiver`, `AnimationParametersFrame` at
//! `isir/greta` 48345c5), not from fapstream's: it publishes frames as `FAPSender` does
//! (a newline, then per frame `AnimationParametersFrame2String`: 69 mask tokens, each with
//! a trailing space, and the value line) with its properties, and reads messages as
//! `FAPReceiver` does (`StringTokenizer` on `\n\r`, line pairs, `Integer.parseInt`).
//! Its STOMP is a few lines over a blocking socket, independent of `players::stomp`.

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// FAP slots after the unused slot 0 in Greta's `FAPFrame` (its writer's mask tokens).
pub const GRETA_MASK_TOKENS: usize = 69;

/// One frame as Greta holds it: its number and the masked FAPs' values.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Greta's frame number (40 ms each).
    pub number: i32,
    /// FAP number → value, masked FAPs only.
    pub values: BTreeMap<usize, i32>,
}

/// What `AnimationParametersFrame2String` writes for `f`.
pub fn frame_text(f: &Frame) -> String {
    let mut mask = String::new();
    let mut values = format!("{} ", f.number);
    for n in 1..=GRETA_MASK_TOKENS {
        match f.values.get(&n) {
            Some(v) => {
                mask.push_str("1 ");
                values.push_str(&format!("{v} "));
            }
            None => mask.push_str("0 "),
        }
    }
    format!("{mask}\n{values}\n")
}

/// What `FAPReceiver` makes of a message text (panics where Greta would throw).
pub fn greta_reads(text: &str) -> Vec<Frame> {
    let lines: Vec<&str> = text.split(['\n', '\r']).filter(|l| !l.is_empty()).collect();
    assert!(
        lines.len().is_multiple_of(2),
        "Greta would throw: odd line count in {text:?}"
    );
    lines
        .chunks(2)
        .map(|pair| {
            let mut values = pair[1].split_whitespace();
            let number: i32 = values.next().expect("a frame number").parse().expect("int");
            let mut out = BTreeMap::new();
            for (i, token) in pair[0].split_whitespace().enumerate() {
                assert!(i < 70, "Greta's FAPFrame has 69 slots after slot 0");
                if token.parse::<i32>().expect("mask token") == 1 {
                    let v: i32 = values.next().expect("a value").parse().expect("int value");
                    out.insert(i + 1, v);
                }
            }
            Frame {
                number,
                values: out,
            }
        })
        .collect()
}

/// One STOMP frame as read off the socket.
#[derive(Debug)]
pub struct Received {
    /// The command.
    pub command: String,
    /// The headers (first occurrence of each).
    pub headers: BTreeMap<String, String>,
    /// The body.
    pub body: String,
}

/// A blocking STOMP session with the broker.
pub struct Peer {
    socket: TcpStream,
    pending: Vec<u8>,
    sent: u64,
}

impl Peer {
    /// Connects and logs in (no credentials: the test broker has none).
    pub fn connect(addr: &str) -> Peer {
        let socket = TcpStream::connect(addr).expect("connect to the broker");
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut p = Peer {
            socket,
            pending: Vec::new(),
            sent: 0,
        };
        p.write("CONNECT\naccept-version:1.2\nhost:127.0.0.1\n\n");
        let reply = p.next(Duration::from_secs(10)).expect("CONNECTED");
        assert_eq!(reply.command, "CONNECTED", "{reply:?}");
        p
    }

    fn write(&mut self, head_and_body: &str) {
        let mut bytes = head_and_body.as_bytes().to_vec();
        bytes.push(0);
        self.socket.write_all(&bytes).expect("write to the broker");
    }

    /// Subscribes to `/topic/TOPIC` and waits for the broker's receipt.
    pub fn subscribe(&mut self, topic: &str) {
        self.write(&format!(
            "SUBSCRIBE\nid:greta\ndestination:/topic/{topic}\nack:auto\nreceipt:sub\n\n"
        ));
        let r = self.next(Duration::from_secs(10)).expect("RECEIPT");
        assert_eq!(r.command, "RECEIPT", "{r:?}");
    }

    /// Publishes `frames` as one message, as `FAPSender.performFAPFrames` does.
    pub fn publish(&mut self, topic: &str, frames: &[Frame]) {
        self.sent += 1;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_millis();
        let text: String = frames.iter().map(frame_text).collect();
        // No content-length: ActiveMQ makes it a TextMessage, which is what Greta sends.
        self.write(&format!(
            "SEND\ndestination:/topic/{topic}\ncontent-type:utterance\ndatatype:FAP\nsource:Greta\n\
             event:single\ncontent-id:greta_{}{now}\nusertime:{now}\ncontent-creation-time:{now}\n\n\n{text}",
            self.sent
        ));
    }

    /// The next frame from the broker within `timeout`.
    pub fn next(&mut self, timeout: Duration) -> Option<Received> {
        let end = std::time::Instant::now() + timeout;
        loop {
            // Heart-beat EOLs between frames.
            while self
                .pending
                .first()
                .is_some_and(|&c| c == b'\n' || c == b'\r')
            {
                self.pending.remove(0);
            }
            if let Some(nul) = self.pending.iter().position(|&c| c == 0) {
                let frame: Vec<u8> = self.pending.drain(..=nul).collect();
                return Some(parse(&frame[..nul]));
            }
            if std::time::Instant::now() > end {
                return None;
            }
            let mut buf = [0u8; 4096];
            match self.socket.read(&mut buf) {
                Ok(0) => return None,
                Ok(n) => self.pending.extend_from_slice(&buf[..n]),
                Err(_) => {}
            }
        }
    }
}

fn parse(frame: &[u8]) -> Received {
    let text = String::from_utf8(frame.to_vec()).expect("UTF-8 frame");
    let (head, body) = text
        .split_once("\n\n")
        .expect("a blank line after the headers");
    let mut lines = head.lines();
    let command = lines.next().unwrap_or_default().to_string();
    let mut headers = BTreeMap::new();
    for l in lines {
        let (k, v) = l.split_once(':').expect("header with ':'");
        headers
            .entry(k.to_string())
            .or_insert_with(|| v.replace("\\c", ":").replace("\\\\", "\\"));
    }
    Received {
        command,
        headers,
        body: body.to_string(),
    }
}
