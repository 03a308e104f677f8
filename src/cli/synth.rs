//! `fapstream synth`: synthesises one expression with a chosen style from a model file and
//! writes it as a one-sequence dataset.

use std::f64::consts::TAU;
use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::face::MIN_FRAMES;
use fapstream::face::{Dataset, MeshSequence, Sequence, Units};
use fapstream::model::FaceModel;

use super::style_args::StyleArgs;

/// Arguments of this subcommand.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model file written by `fapstream train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Expression and style.
    #[command(flatten)]
    pub style: StyleArgs,
    /// Number of frames to synthesise.
    #[arg(long, default_value_t = 40)]
    pub frames: usize,
    /// Phase of the first frame, radians (0 = neutral, pi = peak).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub phase_start: f64,
    /// Number of neutral -> peak -> neutral cycles over the frames.
    #[arg(long, default_value_t = 1.0)]
    pub cycles: f64,
    /// Person id written to the output dataset.
    #[arg(long, default_value = "synth")]
    pub person: String,
    /// Output dataset directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.frames < MIN_FRAMES {
        bail!(
            "--frames must be at least {MIN_FRAMES}, got {}",
            args.frames
        );
    }
    if !args.phase_start.is_finite() || !args.cycles.is_finite() {
        bail!("--phase-start and --cycles must be finite");
    }
    let model = FaceModel::load(&args.model)?;
    let st = &args.style;
    let e = model.require_expression(&st.expression)?;
    let style = st.mix.style(&model)?;
    let frames: Vec<Vec<f64>> = (0..args.frames)
        .map(|f| {
            let theta = args.phase_start + TAU * args.cycles * f as f64 / args.frames as f64;
            model.synthesize(e, &style, theta)
        })
        .collect();
    let seq = MeshSequence::new(model.n_vertices(), frames)?;
    let data = Dataset {
        units: Units::Millimetres,
        fps: if model.fps() > 0.0 { model.fps() } else { 25.0 },
        topology: model.topology().clone(),
        features: model.features().clone(),
        sequences: vec![Sequence {
            person: args.person.clone(),
            expression: st.expression.clone(),
            frames: seq,
        }],
    };
    data.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "wrote {} frames of {} ({} vertices) to {}",
        args.frames,
        st.expression,
        model.n_vertices(),
        args.out.display()
    );
    Ok(())
}
