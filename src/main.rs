//! The `fapstream` command line: thin wrappers over the library, one module per subcommand.
//!
//! **Signals.** The binary (never the library) installs handlers for SIGINT (Ctrl-C) and
//! SIGTERM with `libc::sigaction`: the handler only sets an atomic flag ([`stop_requested`]),
//! which `stream`, `play` and `sim --listen` poll to stop cleanly (faces faded and sent to
//! neutral, files closed complete). `SA_RESETHAND` restores the default action after the
//! first signal, so a second Ctrl-C ends a stuck process at once.
//!
//! **Allocator.** The system allocator with glibc's defaults: no global allocator and no
//! `mallopt` policy. `eval`'s repeated fits go through one `model::Fitter`, which reuses
//! every large buffer of the fit, and the model bench measures them no slower than under
//! the glibc policy this binary set until 2026-12-17 (`cargo bench --bench model`).

mod cli;

use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Parser, Subcommand};

/// Learns facial expression models and streams MPEG-4 FAPs to faces.
#[derive(Parser)]
#[command(name = "fapstream", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the main job end to end on the built-in default.
    Demo(cli::demo::Args),
    /// Builds, inspects and converts face datasets.
    #[command(subcommand)]
    Dataset(cli::dataset::Command),
    /// Draws a mesh, a sequence or a grid of meshes to PNG.
    Render(cli::render::Args),
    /// Learns a generative model from a dataset (the built-in face without --data).
    Train(cli::train::Args),
    /// Synthesises an expression with a chosen style and writes it as a dataset.
    Synth(cli::synth::Args),
    /// Runs the evaluation protocols on a dataset.
    Eval(cli::eval::Args),
    /// MPEG-4 FAP files: inspect, convert, extract from faces, apply to faces.
    #[command(subcommand)]
    Fap(cli::fap::Command),
    /// Performs expressions live at a fixed rate to sinks (udp, serial, can, file, loopback).
    Stream(cli::stream::Args),
    /// Relays a recorded .fap or .fba file to sinks at its frame rate.
    Play(cli::play::Args),
    /// Talks: text (espeak-ng), a .pho file or mouth cues as visemes over an expression.
    Say(cli::say::Args),
    /// Tells a running `stream --control ADDR` to stop (estop, neutral), resume, report
    /// its status or end.
    Control(cli::control::Args),
    /// Relays frames from a source (udp://, file://) to sinks, paced by the clock.
    Relay(cli::relay::Args),
    /// Lists the serial ports and CAN interfaces a link address can name.
    Ports(cli::ports::Args),
    /// Creates a signing key file for `?keyfile=` links and `sim --listen --keyfile`.
    Keygen(cli::keygen::Args),
    /// Runs a hardware-in-the-loop trial: a simulated head over a simulated faulty link.
    Trial(cli::trial::Args),
    /// Serves a simulated head on a real link (udp://, serial://, can://) for a real host.
    Sim(cli::sim::Args),
    /// Shows a source's stream (udp://, file://) in the browser: the face, heads and links.
    View(cli::view::Args),
    /// Runs a Zenoh router (feature `zenoh`) for hosts and heads on `zenoh://` links.
    #[cfg(feature = "zenoh")]
    ZenohRouter(cli::zenoh_router::Args),
}

static STOP: AtomicBool = AtomicBool::new(false);

/// Whether SIGINT or SIGTERM arrived.
pub(crate) fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

#[cfg(target_os = "linux")]
extern "C" fn on_signal(_: libc::c_int) {
    // Async-signal-safe: one atomic store.
    STOP.store(true, Ordering::Relaxed);
}

/// Installs the SIGINT/SIGTERM handlers described in the module doc.
fn install_signal_handlers() {
    #[cfg(target_os = "linux")]
    // SAFETY: the action struct is zero-initialised and then filled; the handler only stores
    // to an atomic, which is async-signal-safe.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        action.sa_flags = libc::SA_RESETHAND | libc::SA_RESTART;
        libc::sigemptyset(&mut action.sa_mask);
        for sig in [libc::SIGINT, libc::SIGTERM] {
            libc::sigaction(sig, &action, std::ptr::null_mut());
        }
    }
}

/// Installs the handlers and returns the flag they set, for the long-running commands that
/// poll it (`sim --listen`).
fn stop_flag() -> &'static AtomicBool {
    install_signal_handlers();
    &STOP
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    #[cfg(feature = "zenoh")]
    cli::zenoh_router::report_zenoh_warnings();
    if matches!(
        cli.command,
        Command::Stream(_)
            | Command::Play(_)
            | Command::Relay(_)
            | Command::Say(_)
            | Command::View(_)
    ) {
        install_signal_handlers();
    }
    let result = match cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Dataset(c) => cli::dataset::run(c),
        Command::Render(a) => cli::render::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Synth(a) => cli::synth::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Fap(c) => cli::fap::run(c),
        Command::Stream(a) => cli::stream::run(a),
        Command::Play(a) => cli::play::run(a),
        Command::Say(a) => cli::say::run(a),
        Command::Control(a) => cli::control::run(a),
        Command::Relay(a) => cli::relay::run(a),
        Command::Ports(a) => cli::ports::run(a),
        Command::Keygen(a) => cli::keygen::run(a),
        Command::Trial(a) => cli::trial::run(a),
        Command::Sim(a) => cli::sim::run(a, stop_flag()),
        Command::View(a) => cli::view::run(a),
        #[cfg(feature = "zenoh")]
        Command::ZenohRouter(a) => cli::zenoh_router::run(a, stop_flag()),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
