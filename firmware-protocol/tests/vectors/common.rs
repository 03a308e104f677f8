//! What the vector modules share: hex in both spellings the files use, the check (or
//! rewrite) of a vector file, the sample messages by name, the CRC rewrite after a deliberate
//! edit, and `kind [name] key=value ...` lines.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::str::FromStr;

use fapstream_protocol::message::{MAX_MESSAGE_LEN, Message, crc32c};
use fapstream_protocol::samples;

/// Lower-case hex of `bytes` with `sep` between bytes (`" "` in the message files, `""` in
/// the signing and time-sync files).
pub(crate) fn hex(bytes: &[u8], sep: &str) -> String {
    let mut s = String::with_capacity(bytes.len() * (2 + sep.len()));
    for (i, b) in bytes.iter().enumerate() {
        if i > 0 {
            s.push_str(sep);
        }
        write!(s, "{b:02x}").expect("write to String");
    }
    s
}

/// The bytes of `s`, hex in either spelling: bytes separated by white space, or written
/// together. Panics (the vector file is broken) on anything but pairs of hex digits.
pub(crate) fn unhex(s: &str) -> Vec<u8> {
    let digit = |c: u8| {
        char::from(c)
            .to_digit(16)
            .unwrap_or_else(|| panic!("not a hex digit {:?} in {s:?}", char::from(c)))
    };
    let mut out = Vec::with_capacity(s.len() / 2);
    for token in s.split_whitespace() {
        let pairs = token.as_bytes().chunks(2);
        for pair in pairs {
            assert_eq!(pair.len(), 2, "odd number of hex digits in {token:?}");
            out.push((digit(pair[0]) * 16 + digit(pair[1])) as u8);
        }
    }
    out
}

/// Compares `text` (what the encoders give now) with `vectors/<file>` line by line and then
/// as a whole, or writes it when `FAPSTREAM_REGEN_VECTORS=1` is set. A missing file fails
/// (the vectors are committed; a test that wrote them itself could never fail). Returns the
/// file's text.
pub(crate) fn check_or_write(file: &str, text: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("vectors")
        .join(file);
    let regen = std::env::var_os("FAPSTREAM_REGEN_VECTORS").is_some_and(|v| v == "1");
    assert!(
        regen || path.exists(),
        "{} is missing (FAPSTREAM_REGEN_VECTORS=1 writes it from the encoders)",
        path.display()
    );
    if regen {
        std::fs::write(&path, text).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
        eprintln!("wrote {}", path.display());
        return text.to_owned();
    }
    let on_disk =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    for (i, (a, b)) in on_disk.lines().zip(text.lines()).enumerate() {
        assert_eq!(
            a,
            b,
            "{}:{}: differs from the encoders (FAPSTREAM_REGEN_VECTORS=1 rewrites it)",
            path.display(),
            i + 1
        );
    }
    assert_eq!(on_disk, text, "{}: differs (line count)", path.display());
    on_disk
}

/// The sample message called `name` (`samples::messages`).
pub(crate) fn sample(name: &str) -> Message {
    samples::messages()
        .into_iter()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no sample {name}"))
        .1
}

/// The encoded bytes of `m`.
pub(crate) fn encode(m: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = m.encode(&mut buf).expect("sample encodes");
    buf[..n].to_vec()
}

/// Rewrites the CRC of a (possibly signed) message after a deliberate edit of its header or
/// body: over the header and the `body_len` bytes the header names.
pub(crate) fn reseal(message: &mut [u8]) {
    let body_len = usize::from(u16::from_le_bytes([message[10], message[11]]));
    let end = 12 + body_len;
    let crc = crc32c(&message[..end]);
    message[end..end + 4].copy_from_slice(&crc.to_le_bytes());
}

/// One vector line `kind [name] key=value ...`: the kind, an optional name, then fields only.
pub(crate) struct Line<'a> {
    /// The first word.
    pub(crate) kind: &'a str,
    name: Option<&'a str>,
    fields: HashMap<&'a str, &'a str>,
}

impl<'a> Line<'a> {
    /// Splits `line`; panics on a second bare word or a repeated key.
    pub(crate) fn parse(line: &'a str) -> Line<'a> {
        let mut words = line.split_whitespace();
        let kind = words.next().unwrap_or_else(|| panic!("empty line"));
        let mut name = None;
        let mut fields = HashMap::new();
        for w in words {
            match w.split_once('=') {
                Some((k, v)) => {
                    assert!(fields.insert(k, v).is_none(), "{k} twice in {line:?}");
                }
                None => {
                    assert!(
                        name.is_none() && fields.is_empty(),
                        "bare word {w:?} in {line:?}"
                    );
                    name = Some(w);
                }
            }
        }
        Line { kind, name, fields }
    }

    /// The vector's name, or its kind when it has none.
    pub(crate) fn name(&self) -> &'a str {
        self.name.unwrap_or(self.kind)
    }

    /// Field `key` as written.
    pub(crate) fn get(&self, key: &str) -> &'a str {
        self.fields
            .get(key)
            .unwrap_or_else(|| panic!("{}: no field {key}", self.name()))
    }

    /// Field `key`, if present.
    pub(crate) fn opt(&self, key: &str) -> Option<&'a str> {
        self.fields.get(key).copied()
    }

    /// Field `key` parsed as a number.
    pub(crate) fn num<T: FromStr>(&self, key: &str) -> T
    where
        T::Err: std::fmt::Debug,
    {
        self.get(key)
            .parse()
            .unwrap_or_else(|e| panic!("{}: {key}: {e:?}", self.name()))
    }

    /// Field `key` as hex bytes.
    pub(crate) fn bytes(&self, key: &str) -> Vec<u8> {
        unhex(self.get(key))
    }
}
