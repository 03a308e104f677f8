//! `fapstream fap apply FILE --out DIR [--png] [--data DIR]`: a `.fap` file drives the built-in
//! face (or the first person's neutral face of a dataset) and the mesh sequence is written as
//! a dataset, with PNG frames on request.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fapstream::face::{Dataset, MIN_FRAMES};
use fapstream::fap::animate::{self, FaceTarget};
use fapstream::fap::text::read_fap_file;
use fapstream::fap::{DeformOptions, FapDeformer, LipReference};
use fapstream::render::write_sequence_pngs;

/// Arguments of `fap apply`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The `.fap` file to play.
    pub file: PathBuf,
    /// Output dataset directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write one PNG per frame to OUT/png/ (front view, head rotation applied).
    #[arg(long)]
    pub png: bool,
    /// Drive this dataset's face instead of the built-in one (its first person's neutral
    /// frame, or --person's).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// With --data: whose neutral face to drive (default: the first person).
    #[arg(long, requires = "data")]
    pub person: Option<String>,
    /// A FAP missing from a frame keeps its last value (Greta/visage) instead of returning
    /// to neutral (Xface).
    #[arg(long)]
    pub hold: bool,
    /// Apply the head rotation (FAPs 48-50) to the vertices instead of storing it as the
    /// sequence's head pose.
    #[arg(long)]
    pub bake_head_pose: bool,
    /// How the file's lower-face FAPs were measured (as `fap extract --lip-reference`): jaw
    /// (default) adds them to where FAP 3's jaw rotation carries each point; neutral moves
    /// every point from the neutral face, the jaw's drop included in the lip FAPs.
    #[arg(long, default_value = "jaw", value_parser = super::args::lip_reference)]
    pub lip_reference: LipReference,
    /// Scale of every deformation influence radius.
    #[arg(long, default_value_t = 1.0)]
    pub radius_scale: f64,
}

/// Runs `fap apply`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let outcome = read_fap_file(&args.file)?;
    let shown = args.file.display();
    for w in &outcome.warnings {
        eprintln!("{shown}: tolerated: {w}");
    }
    let file = outcome.file;
    if file.frames.is_empty() {
        bail!("{shown}: no complete frame to play");
    }
    let fps = if file.header.fps.is_finite() && file.header.fps > 0.0 {
        file.header.fps
    } else {
        eprintln!(
            "{shown}: header fps {} is not usable; writing 25 fps",
            file.header.fps
        );
        25.0
    };
    let target = match &args.data {
        None => FaceTarget::builtin(),
        Some(dir) => {
            let data = Dataset::load(dir).with_context(|| format!("loading {}", dir.display()))?;
            FaceTarget::from_dataset(&data, args.person.as_deref())
                .with_context(|| dir.display().to_string())?
        }
    };
    let topo = (!target.topology.is_empty()).then_some(&target.topology);
    let options = DeformOptions {
        radius_scale: args.radius_scale,
        bake_head_pose: args.bake_head_pose,
        lip_reference: args.lip_reference,
        ..Default::default()
    };
    let deformer = FapDeformer::new(&target.neutral, &target.features, topo, options)
        .context("setting up the deformation")?;
    let values: Vec<_> = if args.hold {
        file.held()
    } else {
        file.values().copied().collect()
    };
    if values.len() < MIN_FRAMES {
        eprintln!(
            "{shown}: {} frame(s); holding the last one to {MIN_FRAMES} frames (a dataset's minimum)",
            values.len()
        );
    }
    let n = target.neutral.len() / 3;
    let seq = animate::deform_sequence(&deformer, n, &values, args.bake_head_pose)?;
    let expression = args
        .file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fap".into());
    let data = animate::as_dataset(&target, &expression, fps, seq);
    data.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    let frames = &data.sequences[0].frames;
    eprintln!(
        "{shown}: {} frames at {fps} fps on {} ({n} vertices) -> {}",
        frames.n_frames(),
        target.person,
        args.out.display()
    );
    if args.png {
        let dir = args.out.join("png");
        let colours = target.colours.as_deref();
        let written = write_sequence_pngs(frames, &target.topology, colours, &dir)?;
        eprintln!("{written} PNG frames -> {}", dir.display());
    }
    Ok(())
}
