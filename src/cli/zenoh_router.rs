//! `fapstream zenoh-router --listen tcp/HOST:7447`: a Zenoh router for a site without `zenohd`
//! (and for the tests), until Ctrl-C or `--duration`.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use fapstream::zenoh::BusConfig;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// An endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447.
    #[arg(long, required_unless_present = "config")]
    pub listen: Vec<String>,
    /// An endpoint of another router to connect to (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5: TLS, user/password, ...), read first.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Multicast scouting on (off by default).
    #[arg(long)]
    pub scouting: bool,
    /// Stop after this long (default: until Ctrl-C).
    #[arg(long, value_parser = super::args::duration)]
    pub duration: Option<Duration>,
}

/// Runs the router until `--duration` ends or `stop` is set.
pub fn run(args: Args, stop: &AtomicBool) -> anyhow::Result<()> {
    let config = BusConfig {
        listen: args.listen,
        connect: args.connect,
        config_file: args.config,
        scouting: args.scouting,
        ..BusConfig::default()
    };
    fapstream::zenoh::run_router(&config, stop, args.duration, |zid| {
        eprintln!(
            "zenoh-router: {zid} routing on {}",
            config.listen.join(", ")
        );
    })?;
    Ok(())
}

/// Writes Zenoh's warnings and errors to stderr as `zenoh: ...` lines for every subcommand
/// (a refused TLS handshake, a password refused): the process's `tracing` subscriber, set once
/// by `main` (the library sets none).
pub fn report_zenoh_warnings() {
    use tracing_subscriber::layer::SubscriberExt;
    let subscriber = tracing_subscriber::registry().with(fapstream::zenoh::WarningLayer::default());
    // Another subscriber already set (none is, in this binary) keeps its place.
    let _ = tracing::subscriber::set_global_default(subscriber);
}
