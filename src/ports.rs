//! What an address can name on this machine: its serial ports (with the USB ids of the
//! servo controllers and bus adapters we drive recognised, [`crate::servo::usb_ids`], and an
//! FTDI adapter's latency timer) and its CAN interfaces (from `/sys/class/net`). Used by
//! `fapstream ports`.

use std::fs;
use std::path::Path;

use serde::Serialize;

use crate::servo::usb_ids;

/// One serial port.
#[derive(Clone, Debug, Serialize)]
pub struct SerialPort {
    /// The device path (`/dev/ttyACM0`).
    pub path: String,
    /// `usb`, `pci`, `bluetooth` or `unknown`.
    pub kind: &'static str,
    /// USB vendor id, four hex digits.
    pub vendor_id: Option<String>,
    /// USB product id, four hex digits.
    pub product_id: Option<String>,
    /// USB serial number.
    pub serial_number: Option<String>,
    /// USB manufacturer string.
    pub manufacturer: Option<String>,
    /// USB product string.
    pub product: Option<String>,
    /// The servo controller or bus adapter its USB ids name.
    pub recognised: Option<&'static str>,
    /// The address to start from (`serial://...` unless recognised).
    pub address: String,
    /// An FTDI adapter's USB latency timer, ms (16 by default; 1 for a Dynamixel bus).
    pub latency_timer_ms: Option<u32>,
}

/// One CAN interface.
#[derive(Clone, Debug, Serialize)]
pub struct CanInterface {
    /// The interface name (`can0`, `vcan0`).
    pub name: String,
    /// `up`, `down`, `unknown` (vcan reports `unknown` when up).
    pub state: String,
    /// 16 classic CAN, 72 CAN FD.
    pub mtu: Option<u32>,
    /// Whether it carries CAN FD frames (MTU 72).
    pub fd: bool,
}

/// What [`discover`] found.
#[derive(Clone, Debug, Serialize)]
pub struct Ports {
    /// The serial ports, as the system lists them.
    pub serial: Vec<SerialPort>,
    /// Why the serial ports could not be listed, when they could not.
    pub serial_error: Option<String>,
    /// The CAN interfaces, by name.
    pub can: Vec<CanInterface>,
}

/// The serial ports and CAN interfaces of this machine, each serial port with the address
/// to start from (a recognised controller's scheme, else `serial://PATH?baud=115200`).
pub fn discover() -> Ports {
    let (serial, serial_error) = match serial_ports() {
        Ok(s) => (s, None),
        Err(e) => (Vec::new(), Some(e.to_string())),
    };
    Ports {
        serial,
        serial_error,
        can: can_interfaces(),
    }
}

fn serial_ports() -> Result<Vec<SerialPort>, serialport::Error> {
    let ports = serialport::available_ports()?;
    Ok(ports
        .into_iter()
        .map(|p| {
            let mut out = SerialPort {
                path: p.port_name,
                kind: "unknown",
                vendor_id: None,
                product_id: None,
                serial_number: None,
                manufacturer: None,
                product: None,
                recognised: None,
                address: String::new(),
                latency_timer_ms: None,
            };
            match p.port_type {
                serialport::SerialPortType::UsbPort(u) => {
                    out.kind = "usb";
                    out.vendor_id = Some(format!("{:04x}", u.vid));
                    out.product_id = Some(format!("{:04x}", u.pid));
                    out.serial_number = u.serial_number;
                    out.manufacturer = u.manufacturer;
                    out.product = u.product;
                    if let Some(d) = usb_ids::recognise(u.vid, u.pid) {
                        out.recognised = Some(d.name);
                        out.address = usb_ids::suggested_address(d, &out.path);
                    }
                    out.latency_timer_ms = latency_timer(&out.path);
                }
                serialport::SerialPortType::PciPort => out.kind = "pci",
                serialport::SerialPortType::BluetoothPort => out.kind = "bluetooth",
                serialport::SerialPortType::Unknown => {}
            }
            if out.address.is_empty() {
                out.address = format!("serial://{}?baud=115200", out.path);
            }
            out
        })
        .collect())
}

/// The latency timer of a USB serial adapter (`/sys/bus/usb-serial/devices/ttyUSB0/
/// latency_timer`), where the kernel has one.
fn latency_timer(path: &str) -> Option<u32> {
    let name = Path::new(path).file_name()?;
    read_trim(
        &Path::new("/sys/bus/usb-serial/devices")
            .join(name)
            .join("latency_timer"),
    )?
    .parse()
    .ok()
}

/// `ARPHRD_CAN`, the link type of CAN interfaces in `/sys/class/net/*/type`.
const ARPHRD_CAN: &str = "280";

fn read_trim(p: &Path) -> Option<String> {
    fs::read_to_string(p).ok().map(|s| s.trim().to_string())
}

fn can_interfaces() -> Vec<CanInterface> {
    let Ok(dir) = fs::read_dir("/sys/class/net") else {
        return Vec::new();
    };
    let mut out: Vec<CanInterface> = dir
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (read_trim(&p.join("type")).as_deref() == Some(ARPHRD_CAN)).then(|| {
                let mtu = read_trim(&p.join("mtu")).and_then(|m| m.parse().ok());
                CanInterface {
                    name: e.file_name().to_string_lossy().into_owned(),
                    state: read_trim(&p.join("operstate")).unwrap_or_else(|| "unknown".into()),
                    mtu,
                    fd: mtu == Some(72),
                }
            })
        })
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}
