//! [`Address`]: the generic shape of a sink address,
//! `scheme://[user[:password]@]target?key=value&key=value` (or a bare `scheme`, such as
//! `loopback`). Each factory validates its own target and keys on top of it
//! ([`Address::expect_keys`], [`Address::param`], [`Address::user`]).
//!
//! Parsed once, here: the target, the keys and the values are percent-decoded (`%20` a
//! space, `%26` an `&` inside a value, `%40` an `@` in a path); `user:password@` is taken
//! off the front of the target when the part before the target's first `/` holds an `@`.
//! The password never appears in [`Address`]'s `Display` or in an [`AddressError`].

use std::fmt;
use std::str::FromStr;

/// Why an address was rejected. Every variant names the address and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// The address is empty or its scheme is not `[a-z][a-z0-9+.-]*`.
    #[error("bad address `{address}`: {reason}")]
    Malformed {
        /// The address as given.
        address: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A query parameter this kind of address does not know.
    #[error("address `{address}`: unknown parameter `{key}` (allowed: {allowed})")]
    UnknownKey {
        /// The address as given.
        address: String,
        /// The unknown key.
        key: String,
        /// The keys this scheme accepts, comma-separated.
        allowed: String,
    },
    /// A parameter (or the target) whose value does not parse or is out of range.
    #[error("address `{address}`: bad value `{value}` for `{key}`: {reason}")]
    BadValue {
        /// The address as given.
        address: String,
        /// The parameter (or `target`).
        key: String,
        /// The value as given.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// A parsed sink address: scheme, credentials, target and query parameters, in the order
/// given, percent-decoded.
#[derive(Clone, PartialEq, Eq)]
pub struct Address {
    text: String,
    scheme: String,
    user: Option<String>,
    password: Option<String>,
    target: String,
    params: Vec<(String, String)>,
}

impl fmt::Debug for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Address")
            .field("address", &redact(&self.text))
            .field("scheme", &self.scheme)
            .field("user", &self.user)
            .field("target", &self.target)
            .field("params", &self.params)
            .finish()
    }
}

/// `bytes` as an address's target or a parameter's value: every byte but ASCII letters,
/// digits and `/._-~` written `%XX`, which the parser decodes back, so that a path with `&`,
/// `?`, `#`, `%` or spaces in it survives (e.g. `file://` + a path's
/// `as_os_str().as_encoded_bytes()`).
pub fn percent_encode(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    for &b in bytes {
        if b.is_ascii_alphanumeric() || b"/._-~".contains(&b) {
            s.push(char::from(b));
        } else {
            s.push_str(&format!("%{b:02X}"));
        }
    }
    s
}

/// Decodes `%XX` escapes in `part` (of the address `text`, for the error).
fn percent_decode(text: &str, part: &str, what: &str) -> Result<String, AddressError> {
    let bad = |reason: &str| AddressError::Malformed {
        address: redact(text),
        reason: format!("{what}: {reason}"),
    };
    if !part.contains('%') {
        return Ok(part.to_string());
    }
    let bytes = part.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| bad("`%` must be followed by two hex digits (write %25 for a %)"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| bad("percent-encoding decodes to invalid UTF-8"))
}

/// The part of `rest` (after `scheme://`) holding `user[:password]@`, if any: the part
/// before the first `/` or `?`, up to its last `@`.
fn split_userinfo(rest: &str) -> (Option<&str>, &str) {
    let authority_end = rest.find(['/', '?']).unwrap_or(rest.len());
    match rest[..authority_end].rfind('@') {
        Some(at) => (Some(&rest[..at]), &rest[at + 1..]),
        None => (None, rest),
    }
}

/// `text` with the password of any `user:password@` replaced by `***`.
fn redact(text: &str) -> String {
    let Some((scheme, rest)) = text.split_once("://") else {
        return text.to_string();
    };
    match split_userinfo(rest) {
        (Some(info), target) => match info.split_once(':') {
            Some((user, _)) => format!("{scheme}://{user}:***@{target}"),
            None => text.to_string(),
        },
        (None, _) => text.to_string(),
    }
}

impl Address {
    /// Parses `scheme://[user[:password]@]target?k=v&k=v` or a bare `scheme`, decoding
    /// percent-escapes. Never panics; empty keys, keys without `=`, repeated keys, a `?`
    /// without parameters, an empty user name and a bad `%` escape are errors.
    pub fn parse(text: &str) -> Result<Address, AddressError> {
        let malformed = |reason: &str| AddressError::Malformed {
            address: redact(text),
            reason: reason.to_string(),
        };
        let trimmed = text.trim();
        if trimmed.is_empty() {
            return Err(malformed("empty address"));
        }
        if trimmed.len() != text.len() {
            return Err(malformed("leading or trailing white space"));
        }
        // `scheme://[userinfo@]target?query`, or a bare `scheme?query`.
        let (scheme, userinfo, rest) = match text.split_once("://") {
            Some((s, r)) => {
                let (info, r) = split_userinfo(r);
                (s, info, r)
            }
            None => {
                let end = text.find('?').unwrap_or(text.len());
                (&text[..end], None, &text[end..])
            }
        };
        let valid_scheme = scheme
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_lowercase())
            && scheme
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "+-.".contains(c));
        if !valid_scheme {
            return Err(malformed(
                "expected scheme://target (scheme: lower-case letters, digits, + - .) or a bare scheme such as `loopback`",
            ));
        }
        let (user, password) = match userinfo {
            None => (None, None),
            Some(info) => {
                let (u, p) = match info.split_once(':') {
                    Some((u, p)) => (u, Some(p)),
                    None => (info, None),
                };
                if u.is_empty() {
                    return Err(malformed("empty user name before `@`"));
                }
                let user = percent_decode(text, u, "the user name")?;
                let password = p
                    .map(|p| percent_decode(text, p, "the password"))
                    .transpose()?;
                (Some(user), password)
            }
        };
        let (target, query) = match rest.split_once('?') {
            Some((t, q)) => (t, Some(q)),
            None => (rest, None),
        };
        let target = percent_decode(text, target, "the target")?;
        let params = match query {
            None => Vec::new(),
            Some(query) => parse_query(text, query)?,
        };
        Ok(Address {
            text: text.to_string(),
            scheme: scheme.to_string(),
            user,
            password,
            target,
            params,
        })
    }

    /// The address as given (with its password, if it has one: show [`Address`]'s
    /// `Display`, which hides it).
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The user name of `user[:password]@`, decoded.
    pub fn user(&self) -> Option<&str> {
        self.user.as_deref()
    }

    /// The password of `user:password@`, decoded.
    pub fn password(&self) -> Option<&str> {
        self.password.as_deref()
    }

    /// Fails unless the address is free of `user[:password]@` (for schemes without
    /// credentials, where an `@` in a path is written `%40`).
    pub fn expect_no_credentials(&self) -> Result<(), AddressError> {
        match &self.user {
            None => Ok(()),
            Some(user) => Err(self.bad_value(
                "user",
                user,
                "this kind of address takes no user:password@ (write %40 for an @ in a path)",
            )),
        }
    }

    /// The scheme (`udp`, `serial`, `loopback`, ...).
    pub fn scheme(&self) -> &str {
        &self.scheme
    }

    /// Everything between `://` (or `user:password@`) and `?`, decoded (empty for a bare
    /// scheme).
    pub fn target(&self) -> &str {
        &self.target
    }

    /// The query parameters in the order given.
    pub fn params(&self) -> &[(String, String)] {
        &self.params
    }

    /// Fails with [`AddressError::UnknownKey`] if a parameter is not in `allowed`.
    pub fn expect_keys(&self, allowed: &[&str]) -> Result<(), AddressError> {
        match self
            .params
            .iter()
            .find(|(k, _)| !allowed.contains(&k.as_str()))
        {
            None => Ok(()),
            Some((k, _)) => Err(AddressError::UnknownKey {
                address: redact(&self.text),
                key: k.clone(),
                allowed: if allowed.is_empty() {
                    "none".to_string()
                } else {
                    allowed.join(", ")
                },
            }),
        }
    }

    /// The raw value of parameter `key`, if given.
    pub fn raw_param(&self, key: &str) -> Option<&str> {
        self.params
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Parameter `key` parsed as `T`, if given; a value that does not parse is
    /// [`AddressError::BadValue`].
    pub fn param<T: FromStr>(&self, key: &str) -> Result<Option<T>, AddressError>
    where
        T::Err: fmt::Display,
    {
        match self.raw_param(key) {
            None => Ok(None),
            Some(v) => v
                .parse::<T>()
                .map(Some)
                .map_err(|e| self.bad_value(key, v, &e.to_string())),
        }
    }

    /// An [`AddressError::BadValue`] for this address.
    pub fn bad_value(&self, key: &str, value: &str, reason: &str) -> AddressError {
        AddressError::BadValue {
            address: redact(&self.text),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
}

/// Splits and decodes `k=v&k=v` (of the address `text`, for errors).
fn parse_query(text: &str, query: &str) -> Result<Vec<(String, String)>, AddressError> {
    let malformed = |reason: String| AddressError::Malformed {
        address: redact(text),
        reason,
    };
    if query.is_empty() {
        return Err(malformed("`?` without parameters".to_string()));
    }
    let mut params: Vec<(String, String)> = Vec::new();
    for pair in query.split('&') {
        let Some((k, v)) = pair.split_once('=') else {
            return Err(malformed(format!("parameter `{pair}` has no `=value`")));
        };
        if k.is_empty() {
            return Err(malformed(format!("parameter `{pair}` has no name")));
        }
        let k = percent_decode(text, k, "a parameter name")?;
        let v = percent_decode(text, v, &format!("the value of `{k}`"))?;
        if params.iter().any(|(have, _)| *have == k) {
            return Err(malformed(format!("parameter `{k}` given twice")));
        }
        params.push((k, v));
    }
    Ok(params)
}

impl fmt::Display for Address {
    /// The address as given, its password (if any) shown as `***`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&redact(&self.text))
    }
}

impl FromStr for Address {
    type Err = AddressError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Address::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_scheme_target_and_params() {
        let a = Address::parse("udp://127.0.0.1:9000?head=3&hb=0").unwrap();
        assert_eq!(a.scheme(), "udp");
        assert_eq!(a.target(), "127.0.0.1:9000");
        assert_eq!(a.raw_param("head"), Some("3"));
        assert_eq!(a.param::<u8>("hb").unwrap(), Some(0));
        let l = Address::parse("loopback").unwrap();
        assert_eq!((l.scheme(), l.target()), ("loopback", ""));
        let l = Address::parse("loopback?hb=0").unwrap();
        assert_eq!(
            (l.scheme(), l.target(), l.raw_param("hb")),
            ("loopback", "", Some("0"))
        );
    }

    #[test]
    fn percent_encoded_paths_come_back_whole() {
        let path = "/tmp/a&b c#%?x=1/demo.fap";
        let a = Address::parse(&format!(
            "file://{}?profile={}",
            percent_encode(path.as_bytes()),
            percent_encode(path.as_bytes())
        ))
        .unwrap();
        assert_eq!(a.target(), path);
        assert_eq!(a.raw_param("profile"), Some(path));
        assert_eq!(percent_encode(b"/a-b_c.d~9"), "/a-b_c.d~9");
    }

    #[test]
    fn rejects_malformed() {
        for bad in [
            "",
            " udp://x",
            "UDP://x",
            "://x",
            "udp://x?",
            "udp://x?a",
            "udp://x?=1",
            "udp://x?a=1&a=2",
            "1x://y",
        ] {
            assert!(Address::parse(bad).is_err(), "{bad:?} parsed");
        }
        let a = Address::parse("udp://h:1?head=x").unwrap();
        assert!(
            a.param::<u8>("head")
                .unwrap_err()
                .to_string()
                .contains("`head`")
        );
        assert!(
            a.expect_keys(&["baud"])
                .unwrap_err()
                .to_string()
                .contains("unknown parameter `head`")
        );
    }
}
