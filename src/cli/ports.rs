//! `fapstream ports`: the serial ports and CAN interfaces a `--to` address can name; serial
//! ports whose USB ids are a servo controller or bus adapter we drive
//! ([`fapstream::servo::usb_ids`]) are named, with the address that drives them. The
//! discovery is the library's ([`fapstream::ports`]); this prints it.

use std::path::Path;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let ports = fapstream::ports::discover();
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
