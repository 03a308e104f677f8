//! Signing key files (`PROTOCOL.md` §10.4, P2): the host's copy of a device's key.
//!
//! A key file is text, readable only by its owner (mode 0600, as ssh requires of a private
//! key), with one `name = value` per line; `#` starts a comment, blank lines are ignored:
//!
//! ```text
//! # fapstream signing key for the lab head
//! key_id = 1
//! key = 000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f
//! device = 5a17000000000001
//! ```
//!
//! - `key` (required): the 32-byte key, 64 hex digits;
//! - `key_id` (required unless the address gives `key_id=`): 0..=255, the id the device
//!   holds the key under;
//! - `device` (optional): the unique id of the device the key belongs to (16 hex digits, as
//!   its Hello announces it); the link then reports a device that announces another id.
//!
//! [`load`] reads and checks one; [`generate`] writes a new one from the operating system's
//! random generator (P1), created with mode 0600.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

use fapstream_protocol::signing::{KEY_LEN, SigningKey};

/// A host's signing key for one link: the key, its id and, if known, the device it is for.
/// `Debug` never shows the key.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct LinkKey {
    /// The key id sent in every signature.
    pub key_id: u8,
    /// The 32-byte key.
    pub secret: [u8; KEY_LEN],
    /// The unique id of the device it belongs to (its Hello's `unique_id`), if the file says.
    pub device: Option<u64>,
}

impl fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LinkKey")
            .field("key_id", &self.key_id)
            .field("device", &self.device.map(|d| format!("{d:016x}")))
            .finish_non_exhaustive()
    }
}

impl LinkKey {
    /// The protocol crate's key (its HMAC state) under this key id, its tags covering the
    /// file's device identity (`PROTOCOL.md` §10.1 S3; identity 0 when the file names none:
    /// the host then learns it from the device's Hello, §10.4 P5).
    pub fn signing_key(&self) -> SigningKey {
        SigningKey::new(self.key_id, &self.secret).bound(self.device.unwrap_or(0))
    }
}

/// Why a key file was refused. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum KeyFileError {
    /// The file could not be read (missing, a directory, no permission).
    #[error("key file {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// Group or others may read or write it.
    #[error(
        "key file {path}: permissions {mode:04o} are too open (readable or writable by group or others); run `chmod 600 {path}`"
    )]
    Permissions {
        /// The file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// A line that does not parse, or a value out of range.
    #[error("key file {path}, line {line}: {message}")]
    Syntax {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0: the file as a whole, e.g. a missing `key`).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

fn syntax(path: &Path, line: usize, message: impl Into<String>) -> KeyFileError {
    KeyFileError::Syntax {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn hex_nibble(c: u8) -> Option<u8> {
    match c {
        b'0'..=b'9' => Some(c - b'0'),
        b'a'..=b'f' => Some(c - b'a' + 10),
        b'A'..=b'F' => Some(c - b'A' + 10),
        _ => None,
    }
}

/// Why a run of hex digits (a key file's `key` or `device`, `keygen --device`) was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum HexError {
    /// A character that is not a hex digit.
    #[error("`{found}` is not a hex digit (at character {at})")]
    NotHex {
        /// The character.
        found: char,
        /// Its 1-based position.
        at: usize,
    },
    /// Too few or too many digits.
    #[error("expected {expected} hex digits ({} bytes), found {found}", expected / 2)]
    Length {
        /// The digits needed.
        expected: usize,
        /// The digits given.
        found: usize,
    },
}

/// Decodes exactly `N` bytes of hex (upper or lower case).
fn hex_exact<const N: usize>(text: &str) -> Result<[u8; N], HexError> {
    let bytes = text.as_bytes();
    if let Some(pos) = bytes.iter().position(|&c| hex_nibble(c).is_none()) {
        return Err(HexError::NotHex {
            found: text[pos..].chars().next().unwrap_or('?'),
            at: pos + 1,
        });
    }
    if bytes.len() != 2 * N {
        return Err(HexError::Length {
            expected: 2 * N,
            found: bytes.len(),
        });
    }
    let mut out = [0u8; N];
    for (o, pair) in out.iter_mut().zip(bytes.chunks_exact(2)) {
        *o = (hex_nibble(pair[0]).unwrap_or(0) << 4) | hex_nibble(pair[1]).unwrap_or(0);
    }
    Ok(out)
}

/// A device's unique id as key files and `fapstream keygen --device` write it: exactly 16
/// hex digits (its Hello's `unique_id`, most significant first).
pub fn parse_device_id(text: &str) -> Result<u64, HexError> {
    hex_exact::<8>(text).map(u64::from_be_bytes)
}

/// Parses the text of a key file (`path` names it in errors). `key_id` overrides (or
/// supplies) the file's `key_id`.
pub fn parse(path: &Path, text: &str, key_id: Option<u8>) -> Result<LinkKey, KeyFileError> {
    let mut secret = None;
    let mut file_id = None;
    let mut device = None;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let Some((name, value)) = content.split_once('=') else {
            return Err(syntax(
                path,
                line,
                format!("expected `name = value`, found `{content}`"),
            ));
        };
        let (name, value) = (name.trim(), value.trim());
        let first = |seen: bool| {
            if seen {
                Err(syntax(path, line, format!("`{name}` given twice")))
            } else {
                Ok(())
            }
        };
        match name {
            "key" => {
                first(secret.is_some())?;
                let k = hex_exact::<KEY_LEN>(value)
                    .map_err(|m| syntax(path, line, format!("key: {m}")))?;
                secret = Some(k);
            }
            "key_id" => {
                first(file_id.is_some())?;
                let id = value
                    .parse::<u8>()
                    .map_err(|_| syntax(path, line, format!("key_id: `{value}` is not 0..=255")))?;
                file_id = Some(id);
            }
            "device" => {
                first(device.is_some())?;
                let d = parse_device_id(value)
                    .map_err(|m| syntax(path, line, format!("device: {m}")))?;
                device = Some(d);
            }
            other => {
                return Err(syntax(
                    path,
                    line,
                    format!("unknown name `{other}` (expected key, key_id or device)"),
                ));
            }
        }
    }
    let secret = secret.ok_or_else(|| syntax(path, 0, "no `key = <64 hex digits>` line"))?;
    let key_id = key_id.or(file_id).ok_or_else(|| {
        syntax(
            path,
            0,
            "no `key_id = N` line (or give the address `key_id=N`)",
        )
    })?;
    Ok(LinkKey {
        key_id,
        secret,
        device,
    })
}

/// Reads and checks the key file at `path`: it must be readable only by its owner (no
/// permission bit for group or others, as ssh requires), then [`parse`].
pub fn load(path: &Path, key_id: Option<u8>) -> Result<LinkKey, KeyFileError> {
    let io = |source| KeyFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::other("not a regular file")));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(KeyFileError::Permissions {
                path: path.to_path_buf(),
                mode,
            });
        }
    }
    let text = std::fs::read_to_string(path).map_err(io)?;
    parse(path, &text, key_id)
}

/// The text of a key file for `key`.
pub fn format(key: &LinkKey) -> String {
    let mut s = String::from("# fapstream signing key (PROTOCOL.md §10.4); keep it mode 0600\n");
    s.push_str(&format!("key_id = {}\n", key.key_id));
    s.push_str("key = ");
    for b in key.secret {
        s.push_str(&format!("{b:02x}"));
    }
    s.push('\n');
    if let Some(d) = key.device {
        s.push_str(&format!("device = {d:016x}\n"));
    }
    s
}

/// Creates a new key file at `path` (which must not exist) with a fresh key from the
/// operating system's random generator, mode 0600, and returns the key.
pub fn generate(path: &Path, key_id: u8, device: Option<u64>) -> Result<LinkKey, KeyFileError> {
    let io = |source| KeyFileError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut secret = [0u8; KEY_LEN];
    {
        use rand::TryRngCore;
        rand::rngs::OsRng
            .try_fill_bytes(&mut secret)
            .map_err(|e| io(std::io::Error::other(e.to_string())))?;
    }
    let key = LinkKey {
        key_id,
        secret,
        device,
    };
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path).map_err(io)?;
    file.write_all(format(&key).as_bytes()).map_err(io)?;
    file.sync_all().map_err(io)?;
    Ok(key)
}
