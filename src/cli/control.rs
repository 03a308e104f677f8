//! `fapstream control estop|neutral|resume|status|stop --control ADDR`: one request to the
//! control port of a running `stream --control ADDR`, its reply printed (each sink's answer
//! for the operator's commands). Exits non-zero when the port refused the request or a
//! device did not carry the command out (refused it, or the command could not be sent).

use std::time::Duration;

use anyhow::bail;
use serde_json::{Value, json};

/// What to ask the running stream.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Request {
    /// Emergency stop: every device freezes at once, the performer freezes; plays are
    /// refused until `resume`.
    Estop,
    /// Every device ramps to neutral and parks, the performer fades to neutral; plays are
    /// refused until `resume`.
    Neutral,
    /// Ends an emergency or neutral stop: devices resume, the performer takes plays again.
    Resume,
    /// The stream's figures.
    Status,
    /// Ends the stream cleanly.
    Stop,
}

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The request.
    #[arg(value_enum)]
    pub request: Request,
    /// The stream's control address (its `--control`), HOST:PORT; with the `zenoh` feature
    /// also its `--control-zenoh` address, zenoh://fapstream/HEAD/frames?connect=...
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub control: String,
    /// Fade of the performer for `neutral` and `resume`, ms (default 300).
    #[arg(long)]
    pub ms: Option<u64>,
    /// How long to wait for the devices' answers, ms (default 250); a device that has not
    /// answered by then is reported in flight (its link keeps retrying).
    #[arg(long)]
    pub wait_ms: Option<u64>,
    /// Print the reply as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Extra time beyond `wait_ms` allowed for the reply.
const REPLY_MARGIN: Duration = Duration::from_secs(3);

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (name, operator) = match args.request {
        Request::Estop => ("estop", true),
        Request::Neutral => ("neutral", true),
        Request::Resume => ("resume", true),
        Request::Status => ("status", false),
        Request::Stop => ("stop", false),
    };
    let mut request = json!({ "cmd": name });
    if let Some(ms) = args.ms {
        if !matches!(args.request, Request::Neutral | Request::Resume) {
            bail!("--ms applies to neutral and resume only");
        }
        request["ms"] = json!(ms);
    }
    if let Some(ms) = args.wait_ms {
        if !operator {
            bail!("--wait-ms applies to estop, neutral and resume only");
        }
        request["wait_ms"] = json!(ms);
    }
    let wait = Duration::from_millis(args.wait_ms.unwrap_or(250)) + REPLY_MARGIN;
    let reply = ask(&args.control, &request, wait)?;
    if args.json {
        println!("{reply}");
    } else {
        print_reply(name, &reply);
    }
    if reply["ok"] != true {
        bail!(
            "{name}: {}",
            reply["error"]
                .as_str()
                .unwrap_or("refused by the control port")
        );
    }
    let failed: Vec<&str> = reply["sinks"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|s| s["device"] == "not_sent" || (s["device"] == "answered" && s["done"] != true))
        .filter_map(|s| s["address"].as_str())
        .collect();
    if !failed.is_empty() {
        bail!("{name} not carried out by {}", failed.join(", "));
    }
    Ok(())
}

/// Sends one request to `control`: a `HOST:PORT` control port, or (feature `zenoh`) a
/// `zenoh://` address whose control key is queried.
fn ask(control: &str, request: &Value, wait: Duration) -> anyhow::Result<Value> {
    #[cfg(feature = "zenoh")]
    if control.starts_with("zenoh://") {
        return Ok(fapstream::zenoh::ask_control(control, request, wait)?);
    }
    Ok(fapstream::engine::control_client::ask(
        control, request, wait,
    )?)
}

fn mode_name(mode: u64) -> &'static str {
    match mode {
        0 => "idle",
        1 => "following",
        2 => "watchdog",
        3 => "parked",
        4 => "emergency stop",
        _ => "unknown",
    }
}

fn print_reply(name: &str, reply: &Value) {
    if reply["ok"] != true {
        return; // the error is the command's error
    }
    if let Some(status) = reply.get("status") {
        println!("{status:#}");
        return;
    }
    match reply["performer"].as_str() {
        Some(p) => println!("{name}: performer {p}"),
        None => println!("{name}: ok"),
    }
    for s in reply["sinks"].as_array().into_iter().flatten() {
        let address = s["address"].as_str().unwrap_or("?");
        let what = match s["device"].as_str() {
            Some("answered") => format!(
                "{} (mode {}: {}) after {:.1} ms",
                s["result"].as_str().unwrap_or("?"),
                s["mode"],
                mode_name(s["mode"].as_u64().unwrap_or(u64::MAX)),
                s["after_ms"].as_f64().unwrap_or(f64::NAN)
            ),
            Some("in_flight") => "sent, no answer yet (the link keeps retrying)".to_string(),
            Some("no_device_commands") => "takes no device commands (frames only)".to_string(),
            Some("not_sent") => format!("NOT sent: {}", s["error"].as_str().unwrap_or("?")),
            _ => s.to_string(),
        };
        println!("  {address}: {what}");
    }
}
