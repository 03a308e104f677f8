//! A servo controller's own settings inside a head profile: the `[controller]` table of the
//! profile and the `controller = { ... }` table of each `[[channel]]`.
//!
//! The profile parser does not know any controller: it keeps these tables as they are
//! written, with the line they start on, and the driver named by the address scheme
//! (`maestro://`, `dynamixel://`, `pca9685://`, ...) reads its own keys through the typed
//! getters here, each error naming the file, the line and the field, like every other
//! profile error.
//!
//! ```toml
//! [controller]            # read by the driver the address names
//! serial_timeout_ms = 500 # e.g. a Maestro's own failsafe
//!
//! [[channel]]
//! name = "jaw"
//! # ...
//! controller = { channel = 0, speed = 40 }   # this channel on the controller
//! ```

use std::ops::RangeInclusive;

use super::profile_error::ProfileError;

/// One controller table of a profile, as written, for the driver to read.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerTable {
    path: String,
    line: usize,
    prefix: String,
    table: toml::Table,
}

impl ControllerTable {
    /// A table read from `path` starting on `line`; `prefix` names it in errors
    /// (`controller` or `channel[2] (jaw).controller`).
    pub fn new(path: &str, line: usize, prefix: &str, table: toml::Table) -> ControllerTable {
        ControllerTable {
            path: path.to_string(),
            line,
            prefix: prefix.to_string(),
            table,
        }
    }

    /// The 1-based line the table starts on.
    pub fn line(&self) -> usize {
        self.line
    }

    /// The keys given, in file order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.table.keys().map(String::as_str)
    }

    /// A profile error about `key` of this table, on its line.
    pub fn error(&self, key: &str, message: impl std::fmt::Display) -> ProfileError {
        ProfileError {
            path: self.path.clone(),
            line: self.line,
            message: format!("{}.{key}: {message}", self.prefix),
        }
    }

    /// Refuses any key not in `allowed` (a misspelt setting is an error, not a default).
    pub fn check_keys(&self, allowed: &[&str]) -> Result<(), ProfileError> {
        match self.keys().find(|k| !allowed.contains(k)) {
            None => Ok(()),
            Some(k) => Err(self.error(
                k,
                format!("unknown setting (expected one of: {})", allowed.join(", ")),
            )),
        }
    }

    /// An integer setting within `range`, `None` when absent.
    pub fn int(&self, key: &str, range: RangeInclusive<i64>) -> Result<Option<i64>, ProfileError> {
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::Integer(n)) if range.contains(n) => Ok(Some(*n)),
            Some(toml::Value::Integer(n)) => Err(self.error(
                key,
                format!("{n} is outside {}..={}", range.start(), range.end()),
            )),
            Some(v) => Err(self.error(key, format!("{v} is not an integer"))),
        }
    }

    /// A number setting (integer or float) within `range`, `None` when absent.
    pub fn float(
        &self,
        key: &str,
        range: RangeInclusive<f64>,
    ) -> Result<Option<f64>, ProfileError> {
        let x = match self.table.get(key) {
            None => return Ok(None),
            Some(toml::Value::Integer(n)) => *n as f64,
            Some(toml::Value::Float(x)) => *x,
            Some(v) => return Err(self.error(key, format!("{v} is not a number"))),
        };
        if !x.is_finite() || !range.contains(&x) {
            return Err(self.error(
                key,
                format!("{x} is outside {}..={}", range.start(), range.end()),
            ));
        }
        Ok(Some(x))
    }

    /// A string setting, `None` when absent.
    pub fn string(&self, key: &str) -> Result<Option<&str>, ProfileError> {
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s)),
            Some(v) => Err(self.error(key, format!("{v} is not a string"))),
        }
    }

    /// A true/false setting, `None` when absent.
    pub fn bool(&self, key: &str) -> Result<Option<bool>, ProfileError> {
        match self.table.get(key) {
            None => Ok(None),
            Some(toml::Value::Boolean(b)) => Ok(Some(*b)),
            Some(v) => Err(self.error(key, format!("{v} is not true or false"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> ControllerTable {
        ControllerTable::new("h.toml", 7, "controller", text.parse().unwrap())
    }

    #[test]
    fn typed_getters_name_the_field_and_line() {
        let t = table("baud = 115200\nratio = 1.5\nname = \"x\"\ncrc = true\n");
        assert_eq!(t.int("baud", 1200..=4_000_000).unwrap(), Some(115_200));
        assert_eq!(t.float("ratio", 0.0..=2.0).unwrap(), Some(1.5));
        assert_eq!(t.float("baud", 0.0..=1e7).unwrap(), Some(115_200.0));
        assert_eq!(t.string("name").unwrap(), Some("x"));
        assert_eq!(t.bool("crc").unwrap(), Some(true));
        assert_eq!(t.int("absent", 0..=1).unwrap(), None);
        let e = t.int("baud", 0..=9600).unwrap_err();
        assert_eq!(e.line, 7);
        assert!(
            e.message.starts_with("controller.baud: 115200 is outside"),
            "{e}"
        );
        let e = t.int("name", 0..=1).unwrap_err();
        assert!(e.message.contains("not an integer"), "{e}");
        let e = t.check_keys(&["baud", "ratio", "name"]).unwrap_err();
        assert!(
            e.message.starts_with("controller.crc: unknown setting"),
            "{e}"
        );
        assert!(t.check_keys(&["baud", "ratio", "name", "crc"]).is_ok());
    }
}
