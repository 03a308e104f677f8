//! `fapstream fap extract`: synthesise an expression with a model (or take a dataset's captured
//! frames), extract MPEG-4 FAPs and write a `.fap` file.
//!
//! With no `--model` and no `--data`, a model is trained in memory on the built-in face with
//! default options (said on stderr), then used exactly like a model file.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::engine::ModelFapSource;
use fapstream::face::{Dataset, FeatureMap, Polygons};
use fapstream::fap::text::{FapFile, Profile, WriteOptions, write_fap_file};
use fapstream::fap::{Expression, FapValues};
use fapstream::fap::{ExtractOptions, FapExtractor, LipReference, eyeball_centres};
use fapstream::model::{FaceModel, FitConfig, Style};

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
    #[arg(long, default_value = "jaw", value_parser = parse_lip_reference)]
    pub lip_reference: LipReference,
    /// Also send FAP 2 (the expression, intensity following the motion) when the expression
    /// is one of MPEG-4's six (written by the xface and visage profiles).
    #[arg(long)]
    pub fap2: bool,
}

/// Parses `--lip-reference`.
pub(crate) fn parse_lip_reference(s: &str) -> Result<LipReference, String> {
    LipReference::parse(s).ok_or_else(|| format!("{s:?}: expected jaw or neutral"))
}

/// MPEG-4 expression id (1 joy .. 6 surprise) of an expression name.
fn mpeg4_expression(name: &str) -> Option<u8> {
    match name.to_ascii_lowercase().as_str() {
        "joy" | "smile" | "happy" | "happiness" => Some(1),
        "sadness" | "sad" => Some(2),
        "anger" | "angry" => Some(3),
        "fear" | "afraid" => Some(4),
        "disgust" => Some(5),
        "surprise" | "surprised" => Some(6),
        _ => None,
    }
}

fn options(
    neutral: &[f64],
    features: &FeatureMap,
    topology: &Polygons,
    args: &Args,
) -> ExtractOptions {
    ExtractOptions {
        moved_threshold: args.moved_threshold,
        lip_reference: args.lip_reference,
        eye_centres: eyeball_centres(neutral, features, topology),
        ..Default::default()
    }
}

/// FAP 2 per frame from the motion magnitude (RMS displacement of the extracted points
/// relative to the largest over the sequence, times 63).
fn add_fap2(frames: &mut [FapValues], displacement: &[f64], id: u8) {
    let peak = displacement.iter().cloned().fold(0.0f64, f64::max);
    for (v, d) in frames.iter_mut().zip(displacement) {
        let intensity = if peak > 0.0 {
            (63.0 * d / peak).round().clamp(0.0, 63.0) as u8
        } else {
            0
        };
        v.expression = Expression {
            select1: id,
            intensity1: intensity,
            ..Default::default()
        };
        v.mask.set(2, true);
    }
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n).sqrt()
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
    let style = Style::from_weights(
        &model,
        s.geometry.as_deref(),
        s.motion.as_deref(),
        s.gamma,
        s.tau,
    )?;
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
    let mut frames = Vec::with_capacity(n);
    let mut magnitude = Vec::with_capacity(n);
    for t in 0..n {
        let theta = std::f64::consts::TAU * t as f64 / n as f64;
        let mut v = FapValues::default();
        source.frame(theta, &mut v)?;
        magnitude.push(source.displacement_rms());
        frames.push(v);
    }
    if args.fap2 {
        match mpeg4_expression(&s.expression) {
            Some(id) => add_fap2(&mut frames, &magnitude, id),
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
    let people = data.people();
    let person = match &args.person {
        Some(p) => p.clone(),
        None => people
            .first()
            .cloned()
            .with_context(|| format!("{}: the dataset has no sequences", dir.display()))?,
    };
    let e = &args.style.expression;
    let Some(seq) = data.sequence(&person, e) else {
        bail!(
            "{}: no sequence of person {person:?} with expression {e:?} (people: {}; expressions: {})",
            dir.display(),
            people.join(", "),
            data.expressions().join(", ")
        );
    };
    let frames = &seq.frames;
    let neutral = frames.neutral();
    let mut ex = FapExtractor::new(
        neutral,
        &data.features,
        options(neutral, &data.features, &data.topology, args),
    )
    .with_context(|| format!("{}: setting up FAP extraction", dir.display()))?;
    if let Some(poses) = &frames.head_pose {
        ex.set_reference_pose(&poses[0]);
    }
    let mut out = Vec::with_capacity(frames.n_frames());
    let mut magnitude = Vec::with_capacity(frames.n_frames());
    for t in 0..frames.n_frames() {
        let mut v = ex.extract(frames.frame(t))?;
        if let Some(poses) = &frames.head_pose {
            ex.add_head_pose(&poses[t], &mut v);
        }
        magnitude.push(rms(frames.frame(t), neutral));
        out.push(v);
    }
    if args.fap2
        && let Some(id) = mpeg4_expression(e)
    {
        add_fap2(&mut out, &magnitude, id);
    }
    Ok((format!("{person}_{e}"), data.fps, out))
}
