//! `fapstream sim --listen ADDR`: a simulated head on a real link, for a real host (another
//! fapstream process, or firmware test tools) to talk to. The bridge is
//! [`fapstream::sim::listen::Listener`]; this file parses the arguments, draws a status line
//! on stderr when it is a terminal and prints the JSON (or text) summary at the end
//! (`--duration`, or Ctrl-C: the binary turns SIGINT/SIGTERM into a stop flag).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::Context;
use fapstream::head::{FileFloor, HeadOptions, Profile};
use fapstream::link::keyfile;
use fapstream::sim::link::LinkSpec;
use fapstream::sim::listen::{ListenSummary, status_line};

/// The profile used without `--profile`: the minimal 3-servo head.
const DEFAULT_PROFILE: &str = include_str!("../../examples/heads/head3.toml");

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Where to listen: udp://HOST:PORT (HOST may be a name, e.g. localhost),
    /// serial:///dev/pts/N[?baud=115200], can://IFACE, or
    /// zenoh://fapstream/HEAD/frames?listen=tcp/HOST:PORT|connect=tcp/HOST:PORT.
    #[arg(long)]
    pub listen: String,
    /// The head's calibration profile (default: examples/heads/head3.toml, built in).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Faults between the real link and the head, as for `trial --link` (default: none).
    #[arg(long, default_value = "")]
    pub link: String,
    /// Stop after this long, e.g. 10s (default: run until Ctrl-C).
    #[arg(long, value_parser = super::args::duration, allow_hyphen_values = true)]
    pub duration: Option<Duration>,
    /// Seed of the simulated link's random choices.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the summary at the end as JSON.
    #[arg(long)]
    pub json: bool,
    /// A signing key file (as for `keyfile=` of a link address; mode 0600): the head then
    /// requires every Hello, frame and command signed with it, rejects and counts the rest
    /// (`auth_rejected`), and signs what it sends.
    #[arg(long)]
    pub keyfile: Option<PathBuf>,
    /// Where the keyed head keeps its replay floor (`PROTOCOL.md` §10.4 P4), so a restarted
    /// head rejects replays of what it took before; default: the key file's path with
    /// `.floor` appended. Only with `--keyfile`.
    #[arg(long, requires = "keyfile")]
    pub floor_file: Option<PathBuf>,
    /// Run the time-sync exchange with the host (`PROTOCOL.md` §11.1): the summary then
    /// shows the head's clock offset and round trip.
    #[arg(long)]
    pub time_sync: bool,
    /// The head's unique id (16 hex digits), in place of the profile's: e.g. several heads
    /// of one key group, whose signatures must not verify on each other (PROTOCOL.md §10.1).
    #[arg(long, value_parser = parse_unique_id)]
    pub unique_id: Option<u64>,
    /// The live view in the browser (`--view ADDR`): the FAPs the head holds as the face,
    /// its channels and counters.
    #[command(flatten)]
    pub view: super::view_args::ViewArgs,
}

/// How often the listener's loop shows the head on the page with `--view`.
const VIEW_EVERY: Duration = Duration::from_millis(10);
/// How often the status line is redrawn.
const LINE_EVERY: Duration = Duration::from_millis(250);

/// Runs the subcommand until `--duration` ends or `stop` is set (Ctrl-C).
pub fn run(args: Args, stop: &AtomicBool) -> anyhow::Result<()> {
    let spec = LinkSpec::parse(&args.link)?;
    let resolve = fapstream::fap::number_by_name;
    let profile = match &args.profile {
        Some(p) => Profile::load(p, &resolve)?,
        None => Profile::parse(
            DEFAULT_PROFILE,
            "examples/heads/head3.toml (built in)",
            &resolve,
        )?,
    };
    let key = match &args.keyfile {
        // The error names the file; its cause follows once in the chain.
        Some(p) => Some(keyfile::load(p, None).context("--keyfile")?),
        None => None,
    };
    let options = HeadOptions {
        unique_id: args.unique_id,
        key: key.as_ref().map(keyfile::LinkKey::signing_key),
        time_sync: args.time_sync,
        floor_file: args
            .keyfile
            .as_ref()
            .map(|k| (args.floor_file.clone()).unwrap_or_else(|| FileFloor::beside_key(k))),
    };
    let (name, head_id, channels) = (
        profile.name.clone(),
        profile.head_id,
        profile.channels.len(),
    );
    let mut listener =
        fapstream::registry::listener(&args.listen, profile, spec, args.seed, options)
            .context("--listen")?;
    let signing = key.map_or(String::new(), |k| {
        format!(", signing required, key id {}", k.key_id)
    });
    eprintln!(
        "sim: head {name:?} (id {head_id}, {channels} channels{signing}) listening on {}",
        args.listen
    );
    let status = std::io::stderr().is_terminal();
    let mut view = args.view.open_alone()?;
    let every = if view.is_on() { VIEW_EVERY } else { LINE_EVERY };
    let mut line_at = std::time::Instant::now();
    let summary = listener.run_watched(stop, args.duration, every, |link, sim| {
        view.watch_head(link, sim);
        if status && line_at.elapsed() >= LINE_EVERY {
            line_at = std::time::Instant::now();
            eprint!("\r\x1b[2K{}", status_line(link, sim));
            let _ = std::io::stderr().flush();
        }
    })?;
    if status {
        eprintln!();
    }
    print_summary(&summary, args.json)
}

/// Prints the bridge's summary as JSON or as one line of text.
fn print_summary(summary: &ListenSummary, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(summary)?);
        return Ok(());
    }
    println!("{}", summary.text_line());
    Ok(())
}

/// `--unique-id`: 16 hex digits, as `keygen --device` takes them.
fn parse_unique_id(text: &str) -> Result<u64, keyfile::HexError> {
    keyfile::parse_device_id(text)
}
