//! A small STOMP 1.2 client (<https://stomp.github.io/stomp-specification-1.2.html>) on
//! tokio: enough to publish to and subscribe to a topic on an ActiveMQ broker, which serves
//! STOMP on its `stomp://` transport connector (61613 by convention).
//!
//! - [`StompFrame`]: one frame, encoded with the 1.2 header escapes (`\r`, `\n`, `:`, `\`;
//!   none in `CONNECT`/`CONNECTED`, as the spec says).
//! - [`FrameDecoder`]: frames out of a byte stream, fed in any pieces: heart-beat EOLs between
//!   frames skipped, a body read to `content-length` when the header is there, else to the
//!   first NUL. Malformed input is a typed [`StompError`], never a panic.
//! - [`StompConnection`]: `CONNECT` (login/passcode, heart-beats) up to `CONNECTED` or the
//!   broker's `ERROR`, `SEND`, `SUBSCRIBE`, `DISCONNECT` with a receipt, and a cancel-safe
//!   [`StompConnection::recv`] (partial input stays in the connection).
//!
//! A `SEND` written without `content-length` reaches JMS consumers of ActiveMQ as a
//! `TextMessage`; with one it arrives as a `BytesMessage` (the broker's STOMP mapping). The
//! client therefore sends text bodies without it (a text body holds no NUL).

use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// The largest frame the decoder accepts (headers and body), bytes.
pub const MAX_FRAME_LEN: usize = 1 << 20;

/// What can go wrong talking STOMP.
#[derive(Debug, thiserror::Error)]
pub enum StompError {
    /// A socket error.
    #[error("{context}: {source}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The broker closed the connection.
    #[error("the broker closed the connection")]
    Closed,
    /// No answer in time.
    #[error("{0}: no answer from the broker in time")]
    Timeout(&'static str),
    /// The broker answered with an `ERROR` frame.
    #[error("the broker refused: {message}{}", if detail.is_empty() { String::new() } else { format!(" ({detail})") })]
    Refused {
        /// Its `message` header.
        message: String,
        /// Its body.
        detail: String,
    },
    /// Bytes that are not a STOMP frame.
    #[error("malformed STOMP frame: {0}")]
    Malformed(String),
    /// A frame over [`MAX_FRAME_LEN`].
    #[error("STOMP frame over {MAX_FRAME_LEN} bytes")]
    TooLarge,
    /// The broker answered with an unexpected frame.
    #[error("expected {expected} from the broker, got {got}")]
    Unexpected {
        /// What was expected.
        expected: &'static str,
        /// The command that came.
        got: String,
    },
}

/// One STOMP frame: a command, headers in order, a body.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StompFrame {
    /// `SEND`, `MESSAGE`, `CONNECTED`, ...
    pub command: String,
    /// Headers in the order written (a repeated header: the first one counts, §"Repeated
    /// Header Entries").
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: Vec<u8>,
}

fn escapes(command: &str) -> bool {
    command != "CONNECT" && command != "CONNECTED" && command != "STOMP"
}

fn escape(text: &str, out: &mut Vec<u8>) {
    for c in text.bytes() {
        match c {
            b'\\' => out.extend_from_slice(b"\\\\"),
            b'\n' => out.extend_from_slice(b"\\n"),
            b'\r' => out.extend_from_slice(b"\\r"),
            b':' => out.extend_from_slice(b"\\c"),
            c => out.push(c),
        }
    }
}

fn unescape(raw: &[u8], line: usize) -> Result<String, StompError> {
    let mut out = Vec::with_capacity(raw.len());
    let mut it = raw.iter();
    while let Some(&c) = it.next() {
        if c != b'\\' {
            out.push(c);
            continue;
        }
        out.push(match it.next() {
            Some(b'\\') => b'\\',
            Some(b'n') => b'\n',
            Some(b'r') => b'\r',
            Some(b'c') => b':',
            other => {
                return Err(StompError::Malformed(format!(
                    "header line {line}: undefined escape \\{}",
                    other.map_or(String::from("<end>"), |c| char::from(*c).to_string())
                )));
            }
        });
    }
    String::from_utf8(out)
        .map_err(|_| StompError::Malformed(format!("header line {line}: not UTF-8")))
}

impl StompFrame {
    /// A frame with `command` and nothing else.
    pub fn new(command: &str) -> Self {
        StompFrame {
            command: command.to_string(),
            ..StompFrame::default()
        }
    }

    /// Adds a header.
    pub fn header(mut self, key: &str, value: &str) -> Self {
        self.headers.push((key.to_string(), value.to_string()));
        self
    }

    /// Sets the body.
    pub fn body(mut self, body: impl Into<Vec<u8>>) -> Self {
        self.body = body.into();
        self
    }

    /// The first value of header `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Appends the frame's bytes (command, headers, blank line, body, NUL) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(self.command.as_bytes());
        out.push(b'\n');
        let esc = escapes(&self.command);
        for (k, v) in &self.headers {
            if esc {
                escape(k, out);
                out.push(b':');
                escape(v, out);
            } else {
                out.extend_from_slice(k.as_bytes());
                out.push(b':');
                out.extend_from_slice(v.as_bytes());
            }
            out.push(b'\n');
        }
        out.push(b'\n');
        out.extend_from_slice(&self.body);
        out.push(0);
    }
}

/// Frames out of a byte stream fed in pieces.
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
}

fn trim_cr(line: &[u8]) -> &[u8] {
    line.strip_suffix(b"\r").unwrap_or(line)
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        FrameDecoder::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes held that are not yet a whole frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The next whole frame, if the bytes so far hold one. Heart-beat EOLs are skipped.
    pub fn next_frame(&mut self) -> Result<Option<StompFrame>, StompError> {
        let start = self
            .buf
            .iter()
            .position(|&c| c != b'\n' && c != b'\r')
            .unwrap_or(self.buf.len());
        self.buf.drain(..start);
        let Some(head_end) = find(&self.buf, b"\n\n")
            .map(|i| (i, i + 2))
            .into_iter()
            .chain(find(&self.buf, b"\n\r\n").map(|i| (i, i + 3)))
            .min_by_key(|&(i, _)| i)
        else {
            return self.check_len(None);
        };
        let (head, body_start) = (head_end.0, head_end.1);
        let mut lines = self.buf[..head].split(|&c| c == b'\n');
        let command = trim_cr(lines.next().unwrap_or_default());
        let command = std::str::from_utf8(command)
            .ok()
            .filter(|c| !c.is_empty() && c.bytes().all(|b| b.is_ascii_uppercase()))
            .ok_or_else(|| {
                StompError::Malformed(format!(
                    "command line {:?}",
                    String::from_utf8_lossy(command)
                ))
            })?
            .to_string();
        let esc = escapes(&command);
        let mut headers = Vec::new();
        for (i, line) in lines.enumerate() {
            let line = trim_cr(line);
            let colon = line
                .iter()
                .position(|&c| c == b':')
                .ok_or_else(|| StompError::Malformed(format!("header line {}: no ':'", i + 1)))?;
            let (k, v) = (&line[..colon], &line[colon + 1..]);
            let (k, v) = if esc {
                (unescape(k, i + 1)?, unescape(v, i + 1)?)
            } else {
                let s = |b: &[u8]| {
                    String::from_utf8(b.to_vec()).map_err(|_| {
                        StompError::Malformed(format!("header line {}: not UTF-8", i + 1))
                    })
                };
                (s(k)?, s(v)?)
            };
            headers.push((k, v));
        }
        let length = headers
            .iter()
            .find(|(k, _)| k == "content-length")
            .map(|(_, v)| {
                v.trim().parse::<usize>().map_err(|_| {
                    StompError::Malformed(format!("content-length {v:?} is not a number"))
                })
            })
            .transpose()?;
        let end = match length {
            Some(n) if n > MAX_FRAME_LEN => return Err(StompError::TooLarge),
            Some(n) => {
                if self.buf.len() < body_start + n + 1 {
                    return self.check_len(Some(body_start + n + 1));
                }
                if self.buf[body_start + n] != 0 {
                    return Err(StompError::Malformed(format!(
                        "no NUL after the {n} body bytes content-length names"
                    )));
                }
                body_start + n
            }
            None => match self.buf[body_start..].iter().position(|&c| c == 0) {
                Some(i) => body_start + i,
                None => return self.check_len(None),
            },
        };
        let body = self.buf[body_start..end].to_vec();
        self.buf.drain(..=end);
        Ok(Some(StompFrame {
            command,
            headers,
            body,
        }))
    }

    fn check_len(&self, need: Option<usize>) -> Result<Option<StompFrame>, StompError> {
        if need.unwrap_or(self.buf.len()) > MAX_FRAME_LEN + 4096 {
            Err(StompError::TooLarge)
        } else {
            Ok(None)
        }
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

/// How to log in.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Credentials {
    /// `login` header.
    pub login: Option<String>,
    /// `passcode` header.
    pub passcode: Option<String>,
}

/// A connection to a STOMP broker, past `CONNECTED`.
#[derive(Debug)]
pub struct StompConnection {
    stream: TcpStream,
    decoder: FrameDecoder,
    read_buf: Vec<u8>,
    out: Vec<u8>,
    server: Option<String>,
    receipts: u64,
}

fn io(context: &str) -> impl FnOnce(std::io::Error) -> StompError + '_ {
    move |source| StompError::Io {
        context: context.to_string(),
        source,
    }
}

impl StompConnection {
    /// Connects to `addr` (`HOST:PORT`), sends `CONNECT` (STOMP 1.2, virtual host `host`,
    /// the server asked to send heart-beats every `server_heartbeat` when not zero) and waits
    /// up to `timeout` for `CONNECTED`.
    pub async fn connect(
        addr: &str,
        host: &str,
        credentials: &Credentials,
        server_heartbeat: Duration,
        timeout: Duration,
    ) -> Result<Self, StompError> {
        let stream = tokio::time::timeout(timeout, TcpStream::connect(addr))
            .await
            .map_err(|_| StompError::Timeout("connecting"))?
            .map_err(io("connecting"))?;
        let _ = stream.set_nodelay(true);
        let mut c = StompConnection {
            stream,
            decoder: FrameDecoder::new(),
            read_buf: vec![0; 16 * 1024],
            out: Vec::with_capacity(1024),
            server: None,
            receipts: 0,
        };
        let mut connect = StompFrame::new("CONNECT")
            .header("accept-version", "1.2")
            .header("host", host)
            .header("heart-beat", &format!("0,{}", server_heartbeat.as_millis()));
        if let Some(l) = &credentials.login {
            connect = connect.header("login", l);
        }
        if let Some(p) = &credentials.passcode {
            connect = connect.header("passcode", p);
        }
        c.write(&connect).await?;
        let reply = tokio::time::timeout(timeout, c.recv())
            .await
            .map_err(|_| StompError::Timeout("CONNECT"))??;
        match reply.command.as_str() {
            "CONNECTED" => {
                c.server = reply.get("server").map(str::to_string);
                Ok(c)
            }
            _ => Err(refusal(reply, "CONNECTED")),
        }
    }

    /// The broker's `server` header (e.g. `ActiveMQ/5.17.2`).
    pub fn server(&self) -> Option<&str> {
        self.server.as_deref()
    }

    /// Writes one frame.
    pub async fn write(&mut self, frame: &StompFrame) -> Result<(), StompError> {
        self.out.clear();
        frame.encode(&mut self.out);
        self.stream
            .write_all(&self.out)
            .await
            .map_err(io("writing to the broker"))
    }

    /// Subscribes to `destination` (`/topic/NAME`) under subscription `id`, with automatic
    /// acknowledgement, and waits up to `timeout` for the broker's receipt.
    pub async fn subscribe(
        &mut self,
        id: &str,
        destination: &str,
        timeout: Duration,
    ) -> Result<(), StompError> {
        let frame = StompFrame::new("SUBSCRIBE")
            .header("id", id)
            .header("destination", destination)
            .header("ack", "auto");
        self.with_receipt(frame, timeout).await
    }

    /// Sends `frame` with a `receipt` header and waits for the `RECEIPT` (frames of other
    /// kinds meanwhile are dropped: call it before messages flow).
    async fn with_receipt(
        &mut self,
        frame: StompFrame,
        timeout: Duration,
    ) -> Result<(), StompError> {
        self.receipts += 1;
        let id = format!("r{}", self.receipts);
        self.write(&frame.header("receipt", &id)).await?;
        let wait = async {
            loop {
                let f = self.recv().await?;
                match f.command.as_str() {
                    "RECEIPT" if f.get("receipt-id") == Some(id.as_str()) => return Ok(()),
                    "ERROR" => return Err(refusal(f, "RECEIPT")),
                    _ => {}
                }
            }
        };
        tokio::time::timeout(timeout, wait)
            .await
            .map_err(|_| StompError::Timeout("receipt"))?
    }

    /// Sends `DISCONNECT` and waits up to `timeout` for its receipt (so every frame sent
    /// before reached the broker).
    pub async fn disconnect(mut self, timeout: Duration) -> Result<(), StompError> {
        self.with_receipt(StompFrame::new("DISCONNECT"), timeout)
            .await
    }

    /// The next frame from the broker. Cancel-safe: bytes read stay in the connection.
    pub async fn recv(&mut self) -> Result<StompFrame, StompError> {
        loop {
            if let Some(f) = self.decoder.next_frame()? {
                return Ok(f);
            }
            let n = self
                .stream
                .read(&mut self.read_buf)
                .await
                .map_err(io("reading from the broker"))?;
            if n == 0 {
                return Err(StompError::Closed);
            }
            self.decoder.push(&self.read_buf[..n]);
        }
    }
}

fn refusal(f: StompFrame, expected: &'static str) -> StompError {
    if f.command == "ERROR" {
        StompError::Refused {
            message: f.get("message").unwrap_or("").to_string(),
            detail: String::from_utf8_lossy(&f.body).trim().to_string(),
        }
    } else {
        StompError::Unexpected {
            expected,
            got: f.command,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_reads_back_in_any_pieces() {
        let f = StompFrame::new("SEND")
            .header("destination", "/topic/greta.FAP")
            .header("content-id", "a:b\\c\nd")
            .body("\n0 1 \n3 7 \n");
        let mut bytes = b"\n\r\n".to_vec();
        f.encode(&mut bytes);
        f.encode(&mut bytes);
        let mut d = FrameDecoder::new();
        let mut got = Vec::new();
        for b in bytes.chunks(3) {
            d.push(b);
            while let Some(frame) = d.next_frame().unwrap() {
                got.push(frame);
            }
        }
        assert_eq!(got, [f.clone(), f]);
        assert_eq!(d.pending(), 0);
    }

    #[test]
    fn content_length_bodies_may_hold_nul_and_connect_is_not_escaped() {
        let mut d = FrameDecoder::new();
        d.push(
            b"MESSAGE\r\ncontent-length:3\r\nx:a\\cb\r\n\r\na\0b\0CONNECTED\nsession:a\\cb\n\n\0",
        );
        let m = d.next_frame().unwrap().unwrap();
        assert_eq!((m.body.as_slice(), m.get("x")), (&b"a\0b"[..], Some("a:b")));
        let c = d.next_frame().unwrap().unwrap();
        assert_eq!(c.get("session"), Some("a\\cb"));
    }

    #[test]
    fn malformed_input_is_a_typed_error() {
        for bad in [
            &b"send\n\n\0"[..],
            b"SEND\nno colon\n\n\0",
            b"SEND\nk:\\t\n\n\0",
            b"SEND\ncontent-length:x\n\n\0",
            b"SEND\ncontent-length:1\n\nab\0",
        ] {
            let mut d = FrameDecoder::new();
            d.push(bad);
            assert!(
                matches!(d.next_frame(), Err(StompError::Malformed(_))),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
        let mut d = FrameDecoder::new();
        d.push(format!("SEND\ncontent-length:{}\n\n", MAX_FRAME_LEN + 1).as_bytes());
        assert!(matches!(d.next_frame(), Err(StompError::TooLarge)));
    }

    mod fuzz {
        use super::*;
        use proptest::prelude::*;

        fn header() -> impl Strategy<Value = (String, String)> {
            ("[a-z\\-]{1,12}", "[ -~\n\r:\\\\]{0,24}")
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            /// Arbitrary bytes give frames or typed errors, never a panic, in any pieces.
            #[test]
            fn the_decoder_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400),
                                        cut in 1usize..64) {
                let mut d = FrameDecoder::new();
                for piece in bytes.chunks(cut) {
                    d.push(piece);
                    while let Ok(Some(_)) = d.next_frame() {}
                }
            }

            /// Every frame the encoder writes (escaped headers, a NUL-free body) reads back
            /// whole, however the bytes are cut.
            #[test]
            fn encoded_frames_read_back(headers in proptest::collection::vec(header(), 0..6),
                                        body in "[ -~\n]{0,80}", cut in 1usize..40) {
                let mut f = StompFrame::new("SEND").body(body);
                for (k, v) in &headers {
                    f = f.header(k, v);
                }
                let mut bytes = Vec::new();
                f.encode(&mut bytes);
                let mut d = FrameDecoder::new();
                let mut got = Vec::new();
                for piece in bytes.chunks(cut) {
                    d.push(piece);
                    while let Some(g) = d.next_frame().unwrap() {
                        got.push(g);
                    }
                }
                prop_assert_eq!(got, vec![f]);
            }
        }
    }
}
