//! Which scheme's parser reads a link address: [`parse_address`] and
//! [`LinkAddress::from_address`] hand an [`Address`] to the parser in the scheme's own file
//! (`udp`, `serial`, `can`, `file`, `loopback`), which use the helpers of [`super::address`].

use super::address::LinkAddress;
use crate::sink::{Address, AddressError};

/// Parses a link address (`udp`, `serial`, `can`, `file`, `loopback`). Never panics.
pub fn parse_address(text: &str) -> Result<LinkAddress, AddressError> {
    LinkAddress::from_address(&Address::parse(text)?)
}

impl LinkAddress {
    /// Validates a parsed [`Address`] of one of the link schemes (each scheme's own parser,
    /// in the scheme's file, checks its target and parameters).
    pub fn from_address(a: &Address) -> Result<LinkAddress, AddressError> {
        match a.scheme() {
            "udp" => super::udp::parse(a),
            "serial" => super::serial::parse(a),
            "can" => super::can::parse(a),
            "file" => super::file::parse(a),
            "loopback" => super::loopback::parse(a),
            other => Err(AddressError::Malformed {
                address: a.as_str().to_string(),
                reason: format!(
                    "unknown link scheme `{other}` (link schemes: udp, serial, can, file, loopback)"
                ),
            }),
        }
    }
}
