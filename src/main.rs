//! The `fapstream` command line: thin wrappers over the library, one module per subcommand.

mod cli;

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
    /// Lists the serial ports and CAN interfaces a link address can name.
    Ports(cli::ports::Args),
    /// Runs a hardware-in-the-loop trial: a simulated head over a simulated faulty link.
    Trial(cli::trial::Args),
    /// Serves a simulated head on a real link (udp://, serial://, can://) for a real host.
    Sim(cli::sim::Args),
}

/// Set by SIGINT (Ctrl-C) and SIGTERM once [`stop_flag`] installed the handler.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[cfg(target_os = "linux")]
extern "C" fn on_stop_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

/// Turns Ctrl-C and SIGTERM into a flag that long-running commands (`sim --listen`) poll, so
/// they stop cleanly and print their summary. The binary's only signal handler; installed
/// only for the commands that use it (the library installs none).
fn stop_flag() -> &'static std::sync::atomic::AtomicBool {
    #[cfg(target_os = "linux")]
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        let handler = on_stop_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
    &STOP
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Repeated fits (eval) and long-running streams reuse freed memory instead of
    // faulting fresh pages in (see `fapstream::heap`).
    fapstream::heap::retain_freed_memory();
    let result = match cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Dataset(c) => cli::dataset::run(c),
        Command::Render(a) => cli::render::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Synth(a) => cli::synth::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Fap(c) => cli::fap::run(c),
        Command::Ports(a) => cli::ports::run(a),
        Command::Trial(a) => cli::trial::run(a),
        Command::Sim(a) => cli::sim::run(a, stop_flag()),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
