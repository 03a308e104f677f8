//! `fapstream fap extract`: synthesise an expression with a model (or take a dataset's captured
//! frames), extract MPEG-4 FAPs and write a `.fap` file.
//!
//! With no `--model` and no `--data`, a model is trained in memory on the built-in face with
//! default options (said on stderr), then used exactly like a model file.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::engine::ModelFapSource;
use fapstream::face::Dataset;
use fapstream::fap::FapValues;
use fapstream::fap::sequence::{self, CaptureOptions};
use fapstream::fap::text::{FapFile, Profile, WriteOptions, write_fap_file};
use fapstream::fap::{ExtractOptions, LipReference};
use fapstream::model::{FaceModel, FitConfig};

use super::style_args::StyleArgs;

/// Arguments of `fap extract`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model file to synthesise with (default: a model trained in memory on the built-in face).
    #[arg(long, conflicts_with = "data")]
    pub model: Option<PathBuf>,
    /// The expression and style to synthesise (with --data: --expression picks the sequence).
    #[command(flatten)]
    pub style: StyleArgs,
    /// Frame rate of the synthesised stream, a whole number of frames per second 1..=10000
    /// (with --data: the dataset's capture rate is used).
    #[arg(long, default_value = "25", value_parser = super::args::fps, allow_negative_numbers = true)]
    pub fps: super::args::Fps,
    /// Number of frames of one expression cycle (neutral -> peak -> neutral).
    #[arg(long, conflicts_with = "seconds")]
    pub frames: Option<usize>,
    /// Duration of one expression cycle in seconds (default 2).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Take the captured frames of this dataset instead of synthesising.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// With --data: the person whose sequence to convert (default: the first).
    #[arg(long, requires = "data")]
    pub person: Option<String>,
    /// Output `.fap` file.
    #[arg(long)]
    pub out: PathBuf,
    /// Target player dialect.
    #[arg(long, value_enum, default_value_t = Profile::Safe)]
    pub profile: Profile,
    /// Only FAPs whose |value| exceeds this many units enter a frame's mask.
    #[arg(long)]
    pub moved_threshold: Option<u32>,
    /// What lower-face FAPs are measured from while the jaw is open. jaw (default): from
    /// where the jaw, turned by FAP 3 about its hinge, carries the neutral point, so a lower
    /// lip riding on the opening jaw reads about 0 and lip FAPs say what the lips do on top
    /// of the jaw (how players apply them). neutral: the plain MPEG-4 displacement from the
    /// neutral face, so that lip reads the jaw's whole drop as well. Both agree whenever the
    /// jaw is closed (FAP 3 = 0) and on every FAP of the upper face.
    #[arg(long, default_value = "jaw", value_parser = super::args::lip_reference)]
    pub lip_reference: LipReference,
    /// Also send FAP 2 (the expression, intensity following the motion) when the expression
    /// is one of MPEG-4's six (written by the xface and visage profiles).
    #[arg(long)]
    pub fap2: bool,
}

/// Runs `fap extract`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let (name, fps, frames) = match &args.data {
        Some(dir) => from_data(dir, &args)?,
        None => from_model(&args)?,
    };
    let file = FapFile::from_values(&name, fps, frames);
    let report = write_fap_file(
        &args.out,
        &file,
        &WriteOptions {
            profile: args.profile,
            ..Default::default()
        },
    )?;
    for note in &report.notes {
        eprintln!("{}: {note}", args.out.display());
    }
    eprintln!(
        "{} frames at {fps} fps -> {}",
        report.frames,
        args.out.display()
    );
    Ok(())
}

fn from_model(args: &Args) -> anyhow::Result<(String, f64, Vec<FapValues>)> {
    let fps = args.fps.hz();
    let model = match &args.model {
        Some(path) => {
            FaceModel::load(path).with_context(|| format!("loading {}", path.display()))?
        }
        None => {
            eprintln!(
                "no --model: training a model on the built-in face with default options (in memory)"
            );
            let data = fapstream::face::builtin::try_dataset(&Default::default())
                .context("building the built-in dataset")?;
            FaceModel::fit(&data, &FitConfig::default()).context("training on the built-in face")?
        }
    };
    let s = &args.style;
    let expression = model.require_expression(&s.expression)?;
    let style = s.mix.style(&model)?;
    let n = match (args.frames, args.seconds) {
        (Some(n), _) => n,
        (None, Some(sec)) if sec.is_finite() && sec > 0.0 => (sec * fps).round() as usize,
        (None, Some(sec)) => bail!("--seconds must be positive, got {sec}"),
        (None, None) => (2.0 * fps).round() as usize,
    };
    if n == 0 {
        bail!("no frames to synthesise (--frames or --seconds x --fps is 0)");
    }
    let opts = ExtractOptions {
        moved_threshold: args.moved_threshold,
        lip_reference: args.lip_reference,
        ..Default::default()
    };
    let mut source = ModelFapSource::new(&model, expression, &style, opts)
        .context("setting up FAP extraction on the model's face")?;
    source.extractor_mut().set_expression(None);
    let (mut frames, magnitude) = source.cycle(n)?;
    if args.fap2 {
        match sequence::mpeg4_expression(&s.expression) {
            Some(id) => sequence::add_fap2(&mut frames, &magnitude, id),
            None => eprintln!(
                "--fap2: {:?} is not one of MPEG-4's six expressions; FAP 2 left out",
                s.expression
            ),
        }
    }
    Ok((s.expression.clone(), fps, frames))
}

fn from_data(dir: &std::path::Path, args: &Args) -> anyhow::Result<(String, f64, Vec<FapValues>)> {
    let data = Dataset::load(dir).with_context(|| format!("loading {}", dir.display()))?;
    let opts = CaptureOptions {
        moved_threshold: args.moved_threshold,
        lip_reference: args.lip_reference,
        fap2: args.fap2,
    };
    let got = sequence::from_dataset(&data, args.person.as_deref(), &args.style.expression, opts)
        .with_context(|| dir.display().to_string())?;
    Ok((got.name, got.fps, got.frames))
}
