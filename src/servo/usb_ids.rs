//! The servo controllers and bus adapters `fapstream ports` recognises by USB vendor and
//! product id, with the address scheme that drives them.
//!
//! Pololu's vendor id is 0x1FFB (Maestro User's Guide; Pololu's udev rules); each Maestro
//! shows two serial ports, the first the Command Port. ROBOTIS' U2D2 is an FTDI FT232H
//! (0x0403:0x6014); the older USB2Dynamixel an FT232R (0x0403:0x6001), an id that plenty
//! of other FTDI cables share, so that one is named as a possible adapter only.

/// One recognised USB product.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KnownDevice {
    /// USB vendor id.
    pub vendor_id: u16,
    /// USB product id.
    pub product_id: u16,
    /// What it is.
    pub name: &'static str,
    /// The address scheme that drives it (`maestro`, `dynamixel`).
    pub scheme: &'static str,
    /// Whether the id is the product's own (false: a generic chip other devices share too).
    pub certain: bool,
}

/// Pololu's USB vendor id.
pub const POLOLU_VENDOR_ID: u16 = 0x1FFB;
/// FTDI's USB vendor id.
pub const FTDI_VENDOR_ID: u16 = 0x0403;

/// Every recognised product.
pub const KNOWN_DEVICES: [KnownDevice; 6] = [
    maestro(0x0089, "Pololu Micro Maestro 6"),
    maestro(0x008A, "Pololu Mini Maestro 12"),
    maestro(0x008B, "Pololu Mini Maestro 18"),
    maestro(0x008C, "Pololu Mini Maestro 24"),
    KnownDevice {
        vendor_id: FTDI_VENDOR_ID,
        product_id: 0x6014,
        name: "ROBOTIS U2D2 (FTDI FT232H) Dynamixel adapter",
        scheme: "dynamixel",
        certain: true,
    },
    KnownDevice {
        vendor_id: FTDI_VENDOR_ID,
        product_id: 0x6001,
        name: "FTDI FT232R: a USB2Dynamixel, or another FTDI serial cable",
        scheme: "dynamixel",
        certain: false,
    },
];

const fn maestro(product_id: u16, name: &'static str) -> KnownDevice {
    KnownDevice {
        vendor_id: POLOLU_VENDOR_ID,
        product_id,
        name,
        scheme: "maestro",
        certain: true,
    }
}

/// The product with these ids, if recognised.
pub fn recognise(vendor_id: u16, product_id: u16) -> Option<&'static KnownDevice> {
    KNOWN_DEVICES
        .iter()
        .find(|d| d.vendor_id == vendor_id && d.product_id == product_id)
}

/// A starting address for a recognised device on `path` (the profile still to be filled
/// in).
pub fn suggested_address(device: &KnownDevice, path: &str) -> String {
    match device.scheme {
        "dynamixel" => format!("dynamixel://{path}?baud=1000000&profile=HEAD.toml"),
        scheme => format!("{scheme}://{path}?profile=HEAD.toml"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maestros_and_dynamixel_adapters_are_recognised_by_their_ids() {
        let mini12 = recognise(0x1FFB, 0x008A).unwrap();
        assert_eq!(mini12.name, "Pololu Mini Maestro 12");
        assert_eq!(mini12.scheme, "maestro");
        assert_eq!(
            recognise(0x1FFB, 0x0089).unwrap().name,
            "Pololu Micro Maestro 6"
        );
        assert_eq!(
            recognise(0x1FFB, 0x008C).unwrap().name,
            "Pololu Mini Maestro 24"
        );
        let u2d2 = recognise(0x0403, 0x6014).unwrap();
        assert!(u2d2.name.contains("U2D2") && u2d2.certain);
        assert_eq!(u2d2.scheme, "dynamixel");
        assert!(!recognise(0x0403, 0x6001).unwrap().certain);
        // Another Pololu product (a Jrk G2) and an Arduino are not servo controllers.
        assert_eq!(recognise(0x1FFB, 0x00B7), None);
        assert_eq!(recognise(0x2341, 0x0043), None);
        assert_eq!(
            suggested_address(u2d2, "/dev/ttyUSB0"),
            "dynamixel:///dev/ttyUSB0?baud=1000000&profile=HEAD.toml"
        );
        assert_eq!(
            suggested_address(mini12, "/dev/ttyACM0"),
            "maestro:///dev/ttyACM0?profile=HEAD.toml"
        );
        // No product twice.
        for (i, a) in KNOWN_DEVICES.iter().enumerate() {
            for b in &KNOWN_DEVICES[i + 1..] {
                assert!((a.vendor_id, a.product_id) != (b.vendor_id, b.product_id));
            }
        }
    }
}
