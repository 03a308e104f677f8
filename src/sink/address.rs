//! [`Address`]: the generic shape of a sink address, `scheme://target?key=value&key=value`
//! (or a bare `scheme`, such as `loopback`). Each factory validates its own target and keys
//! on top of it ([`Address::expect_keys`], [`Address::param`]).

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

/// A parsed sink address: scheme, target and query parameters, in the order given.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Address {
    text: String,
    scheme: String,
    target: String,
    params: Vec<(String, String)>,
}

impl Address {
    /// Parses `scheme://target?k=v&k=v` or a bare `scheme`. Never panics; empty keys, keys
    /// without `=`, repeated keys and a `?` without parameters are errors.
    pub fn parse(text: &str) -> Result<Address, AddressError> {
        let malformed = |reason: &str| AddressError::Malformed {
            address: text.to_string(),
            reason: reason.to_string(),
        };
        let trimmed = text.trim();
        if trimmed.is_empty() {
            return Err(malformed("empty address"));
        }
        if trimmed.len() != text.len() {
            return Err(malformed("leading or trailing white space"));
        }
        // `scheme://target?query`, or a bare `scheme?query`.
        let (scheme, rest) = match text.split_once("://") {
            Some((s, r)) => (s, r),
            None => {
                let end = text.find('?').unwrap_or(text.len());
                (&text[..end], &text[end..])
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
        let (target, query) = match rest.split_once('?') {
            Some((t, q)) => (t, Some(q)),
            None => (rest, None),
        };
        let mut params: Vec<(String, String)> = Vec::new();
        if let Some(query) = query {
            if query.is_empty() {
                return Err(malformed("`?` without parameters"));
            }
            for pair in query.split('&') {
                let Some((k, v)) = pair.split_once('=') else {
                    return Err(malformed(&format!("parameter `{pair}` has no `=value`")));
                };
                if k.is_empty() {
                    return Err(malformed(&format!("parameter `{pair}` has no name")));
                }
                if params.iter().any(|(have, _)| have == k) {
                    return Err(malformed(&format!("parameter `{k}` given twice")));
                }
                params.push((k.to_string(), v.to_string()));
            }
        }
        Ok(Address {
            text: text.to_string(),
            scheme: scheme.to_string(),
            target: target.to_string(),
            params,
        })
    }

    /// The address as given.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// The scheme (`udp`, `serial`, `loopback`, ...).
    pub fn scheme(&self) -> &str {
        &self.scheme
    }

    /// Everything between `://` and `?` (empty for a bare scheme).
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
                address: self.text.clone(),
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
            address: self.text.clone(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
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
