//! `fapstream fap apply FILE --out DIR [--png] [--data DIR]`: a `.fap` file drives the built-in
//! face (or the first person's neutral face of a dataset) and the mesh sequence is written as
//! a dataset, with PNG frames on request.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use fapstream::face::MIN_FRAMES;
use fapstream::face::{Dataset, FeatureMap, Mesh, MeshSequence, Polygons, Sequence, Units};
use fapstream::fap::text::read_fap_file;
use fapstream::fap::{DeformOptions, FapDeformer, LipReference};
use fapstream::render::{Framing, View, draw};
use nalgebra::{Matrix4, Point3};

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
    #[arg(long, default_value = "jaw", value_parser = super::fap_extract::parse_lip_reference)]
    pub lip_reference: LipReference,
    /// Scale of every deformation influence radius.
    #[arg(long, default_value_t = 1.0)]
    pub radius_scale: f64,
}

/// The face a FAP file drives.
struct Target {
    person: String,
    neutral: Vec<f64>,
    features: FeatureMap,
    topology: Polygons,
    /// Per-vertex colours for the PNGs (the built-in face's skin, lips and eyes).
    colours: Option<Vec<[u8; 3]>>,
}

fn target(args: &Args) -> anyhow::Result<Target> {
    let Some(dir) = &args.data else {
        return Ok(Target {
            person: "builtin".into(),
            neutral: fapstream::face::builtin::neutral(0).to_flat(),
            features: fapstream::face::builtin::features(),
            topology: fapstream::face::builtin::topology(),
            colours: Some(fapstream::face::builtin::vertex_colours()),
        });
    };
    let data = Dataset::load(dir).with_context(|| format!("loading {}", dir.display()))?;
    let people = data.people();
    let person = match &args.person {
        Some(p) if people.contains(p) => p.clone(),
        Some(p) => bail!(
            "{}: no person {p:?} (people: {})",
            dir.display(),
            people.join(", ")
        ),
        None => people
            .first()
            .cloned()
            .with_context(|| format!("{}: the dataset has no sequences", dir.display()))?,
    };
    let seq = data
        .sequences
        .iter()
        .find(|s| s.person == person)
        .with_context(|| format!("{}: no sequence of {person}", dir.display()))?;
    Ok(Target {
        person,
        neutral: seq.frames.neutral().to_vec(),
        features: data.features.clone(),
        topology: data.topology.clone(),
        colours: None,
    })
}

/// Runs `fap apply`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let outcome = read_fap_file(&args.file)?;
    for w in &outcome.warnings {
        eprintln!("{}: tolerated: {w}", args.file.display());
    }
    let file = outcome.file;
    if file.frames.is_empty() {
        bail!("{}: no complete frame to play", args.file.display());
    }
    let fps = if file.header.fps.is_finite() && file.header.fps > 0.0 {
        file.header.fps
    } else {
        eprintln!(
            "{}: header fps {} is not usable; writing 25 fps",
            args.file.display(),
            file.header.fps
        );
        25.0
    };
    let t = target(&args)?;
    let topo = (!t.topology.is_empty()).then_some(&t.topology);
    let deformer = FapDeformer::new(
        &t.neutral,
        &t.features,
        topo,
        DeformOptions {
            radius_scale: args.radius_scale,
            bake_head_pose: args.bake_head_pose,
            lip_reference: args.lip_reference,
            ..Default::default()
        },
    )
    .context("setting up the deformation")?;

    let values: Vec<_> = if args.hold {
        file.held()
    } else {
        file.values().copied().collect()
    };
    let mut frames = Vec::with_capacity(values.len().max(MIN_FRAMES));
    let mut poses = Vec::with_capacity(frames.capacity());
    let mut any_pose = false;
    for v in &values {
        frames.push(deformer.deform(v));
        let pose = if args.bake_head_pose {
            None
        } else {
            deformer.head_pose(v)
        };
        any_pose |= pose.is_some();
        poses.push(pose.unwrap_or_else(Matrix4::identity));
    }
    if frames.len() < MIN_FRAMES {
        eprintln!(
            "{}: {} frame(s); holding the last one to {MIN_FRAMES} frames (a dataset's minimum)",
            args.file.display(),
            frames.len()
        );
        while frames.len() < MIN_FRAMES {
            frames.push(frames[frames.len() - 1].clone());
            poses.push(poses[poses.len() - 1]);
        }
    }
    let n = t.neutral.len() / 3;
    let mut seq = MeshSequence::new(n, frames)?;
    if any_pose {
        seq = seq.with_head_pose(poses)?;
    }
    let expression = args
        .file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "fap".into());
    let data = Dataset {
        units: Units::Millimetres,
        fps,
        topology: t.topology.clone(),
        features: t.features.clone(),
        sequences: vec![Sequence {
            person: t.person.clone(),
            expression: expression.clone(),
            frames: seq,
        }],
    };
    data.save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "{}: {} frames at {fps} fps on {} ({} vertices) -> {}",
        args.file.display(),
        data.sequences[0].frames.n_frames(),
        t.person,
        n,
        args.out.display()
    );
    if args.png {
        write_pngs(
            &data.sequences[0].frames,
            &t.topology,
            t.colours.as_deref(),
            &args.out.join("png"),
        )?;
    }
    Ok(())
}

/// One front-view PNG per frame, all framed like the neutral face, head pose applied.
fn write_pngs(
    seq: &MeshSequence,
    topology: &Polygons,
    colours: Option<&[[u8; 3]]>,
    dir: &Path,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let neutral = seq.mesh(0, topology.clone());
    let framing = Framing::fit(&[&neutral], View::Front, 360, 440);
    for t in 0..seq.n_frames() {
        let mut mesh: Mesh = seq.mesh(t, topology.clone());
        if let Some(poses) = &seq.head_pose {
            for v in &mut mesh.vertices {
                let p = poses[t].transform_point(&Point3::new(v[0], v[1], v[2]));
                *v = [p.x, p.y, p.z];
            }
        }
        let img = draw(&mesh, &framing, colours);
        let path = dir.join(format!("frame_{t:05}.png"));
        img.save_png(&path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!("{} PNG frames -> {}", seq.n_frames(), dir.display());
    Ok(())
}
