//! `fapstream ports`: the serial ports and CAN interfaces a `--to` address can name; serial
//! ports whose USB ids are a servo controller or bus adapter we drive
//! ([`fapstream::servo::usb_ids`]) are named, with the address that drives them.

use std::fs;
use std::path::Path;

use fapstream::servo::usb_ids;
use serde::Serialize;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// One serial port.
#[derive(Debug, Serialize)]
struct SerialPort {
    path: String,
    kind: &'static str,
    vendor_id: Option<String>,
    product_id: Option<String>,
    serial_number: Option<String>,
    manufacturer: Option<String>,
    product: Option<String>,
    /// The servo controller or bus adapter its USB ids name.
    recognised: Option<&'static str>,
    /// The address to start from (`serial://...` unless recognised).
    address: String,
    /// An FTDI adapter's USB latency timer, ms (16 by default; 1 for a Dynamixel bus).
    latency_timer_ms: Option<u32>,
}

/// One CAN interface.
#[derive(Debug, Serialize)]
struct CanInterface {
    name: String,
    /// `up`, `down`, `unknown` (vcan reports `unknown` when up).
    state: String,
    /// 16 classic CAN, 72 CAN FD.
    mtu: Option<u32>,
    fd: bool,
}

#[derive(Debug, Serialize)]
struct Ports {
    serial: Vec<SerialPort>,
    serial_error: Option<String>,
    can: Vec<CanInterface>,
}

fn serial_ports() -> Result<Vec<SerialPort>, String> {
    let ports = serialport::available_ports().map_err(|e| e.to_string())?;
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

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (serial, serial_error) = match serial_ports() {
        Ok(s) => (s, None),
        Err(e) => (Vec::new(), Some(e)),
    };
    let ports = Ports {
        serial,
        serial_error,
        can: can_interfaces(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&ports)?);
        return Ok(());
    }
    println!("serial ports:");
    if let Some(e) = &ports.serial_error {
        println!("  (could not list serial ports: {e})");
    } else if ports.serial.is_empty() {
        println!("  none found");
    }
    for p in &ports.serial {
        let mut line = format!("  {}   {}", p.address, p.kind);
        if let (Some(v), Some(pid)) = (&p.vendor_id, &p.product_id) {
            line.push_str(&format!(" {v}:{pid}"));
        }
        for s in [&p.manufacturer, &p.product].into_iter().flatten() {
            line.push_str(&format!(" {s}"));
        }
        if let Some(s) = &p.serial_number {
            line.push_str(&format!(" serial {s}"));
        }
        if let Some(r) = p.recognised {
            line.push_str(&format!("\n      {r}"));
        }
        if let Some(ms) = p.latency_timer_ms.filter(|&ms| ms > 1) {
            line.push_str(&format!(
                "\n      USB latency timer {ms} ms: every bus read waits that long; for a servo bus \
                 set it to 1 (echo 1 > /sys/bus/usb-serial/devices/{}/latency_timer)",
                Path::new(&p.path).file_name().map(|n| n.to_string_lossy()).unwrap_or_default()
            ));
        }
        println!("{line}");
    }
    println!("CAN interfaces:");
    if ports.can.is_empty() {
        println!("  none found (no interface of type CAN in /sys/class/net)");
    }
    for c in &ports.can {
        let fd = if c.fd { "?fd=1" } else { "" };
        let mtu = c.mtu.map(|m| format!(" mtu {m}")).unwrap_or_default();
        println!("  can://{}{fd}   {}{mtu}", c.name, c.state);
    }
    Ok(())
}
