//! `fapstream demo`: the main job end to end on the built-in default ([`fapstream::demo`]):
//! the built-in face learned, a new expression synthesised and extracted to FAPs, a `.fap`
//! text round trip, the frames streamed through the engine to a UDP device end, a loopback
//! peer and a `.fap` recording (each checked to have received exactly what was sent), the
//! link budgets and a simulated head driven with what arrived. This module parses the
//! arguments and prints the demo's report.

use fapstream::demo::{DemoConfig, StyleChoice};

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Frames in one expression cycle (neutral -> peak -> neutral).
    #[arg(long, default_value_t = 60)]
    pub frames: u16,
    /// People of the built-in face to learn from.
    #[arg(long, default_value_t = 6)]
    pub people: usize,
    /// The expression and style to synthesise.
    #[command(flatten)]
    pub style: super::style_args::StyleArgs,
    /// Nominal frame rate, a whole number of frames per second 1..=10000 (timestamps and
    /// the simulated head's clock); `--rate` is an alias.
    #[arg(long, alias = "rate", default_value = "60", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: super::args::Fps,
    /// Head id the frames are addressed to.
    #[arg(long, default_value_t = 3)]
    pub head_id: u8,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    let style = args.style;
    let config = DemoConfig {
        frames: args.frames,
        people: args.people,
        style: StyleChoice {
            expression: style.expression,
            geometry: style.geometry,
            motion: style.motion,
            gamma: style.gamma,
            tau: style.tau,
        },
        // Fps::MAX fits a u16.
        rate: u16::try_from(args.fps.get()).unwrap_or(u16::MAX),
        head_id: args.head_id,
    };
    fapstream::demo::run(&config, &mut |line| println!("{line}"))?;
    Ok(())
}
