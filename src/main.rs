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
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cli::demo::run(a),
        Command::Dataset(c) => cli::dataset::run(c),
        Command::Render(a) => cli::render::run(a),
        Command::Train(a) => cli::train::run(a),
        Command::Synth(a) => cli::synth::run(a),
        Command::Eval(a) => cli::eval::run(a),
        Command::Fap(c) => cli::fap::run(c),
        Command::Ports(a) => cli::ports::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
