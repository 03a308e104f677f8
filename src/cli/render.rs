//! `fapstream render`: draws meshes from a dataset, an OBJ file or the built-in face to PNG.

use anyhow::{Context, bail};

use fapstream::face::builtin::{self, BuiltinOptions};
use fapstream::face::select::{FramePick, MeshSelection};
use fapstream::face::{Dataset, Mesh};
use fapstream::render::{View, render_grid_views};

#[path = "render_args.rs"]
mod args;

pub use args::{Args, ViewArg};

/// Runs `fapstream render`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.size == 0 || args.size > 4096 {
        bail!("--size must be between 1 and 4096, got {}", args.size);
    }
    if args.every == Some(0) {
        bail!("--every must be at least 1");
    }
    fapstream::render::check_png_path(&args.out).context("--out")?;
    let (meshes, labels) = if let Some(path) = &args.mesh {
        let m = fapstream::face::obj::read_obj(path)
            .with_context(|| format!("reading mesh {}", path.display()))?;
        (vec![m], vec![path.display().to_string()])
    } else {
        let data = if let Some(dir) = &args.data {
            Dataset::load(dir).with_context(|| format!("loading dataset {}", dir.display()))?
        } else if args.builtin {
            // Only as many people as the selection needs (p3 needs p0..p3).
            let people = match args.person.as_deref().and_then(|p| p.strip_prefix('p')) {
                Some(n) => n.parse::<usize>().map(|n| n + 1).unwrap_or(8).clamp(1, 64),
                None => 8,
            };
            builtin::try_dataset(&BuiltinOptions {
                people,
                ..BuiltinOptions::default()
            })?
        } else {
            bail!("nothing to draw: give --data DIR, --mesh FILE.obj or --builtin");
        };
        let frames = match (&args.frames, args.every) {
            (Some(f), _) => FramePick::List(f.clone()),
            (None, Some(k)) => FramePick::Every(k),
            (None, None) => FramePick::Spread,
        };
        let selection = MeshSelection {
            person: args.person.clone(),
            expression: args.expression.clone(),
            frames,
        };
        data.select_meshes(&selection)?.into_iter().unzip()
    };
    if meshes.is_empty() {
        bail!("the selection is empty: nothing to draw");
    }
    let views: Vec<View> = match args.view {
        ViewArg::Front => vec![View::Front],
        ViewArg::ThreeQuarter => vec![View::ThreeQuarter],
        ViewArg::Both => vec![View::Front, View::ThreeQuarter],
    };
    let cols = args.cols.unwrap_or(meshes.len().min(8)).max(1);
    let refs: Vec<&Mesh> = meshes.iter().collect();
    // Faces with the built-in topology get its colours (lips, eye whites, irises).
    let builtin_topology = builtin::topology();
    let colours =
        (meshes.iter().all(|m| m.polygons == builtin_topology)).then(builtin::vertex_colours);
    let img = render_grid_views(
        &refs,
        cols,
        &views,
        args.size,
        args.size,
        colours.as_deref(),
    );
    let img = if args.labels || args.title.is_some() {
        let captions = if args.labels {
            views.iter().flat_map(|_| labels.iter().cloned()).collect()
        } else {
            Vec::new()
        };
        let grid_labels = fapstream::render::GridLabels {
            title: args.title.clone(),
            captions,
        };
        labelled(&img, args.size, &grid_labels)?
    } else {
        img
    };
    img.save_png(&args.out)?;
    println!(
        "wrote {} ({}x{} px, {} cells: {})",
        args.out.display(),
        img.width,
        img.height,
        meshes.len() * views.len(),
        labels.join(", ")
    );
    Ok(())
}

/// `img` with `grid_labels` written on it in the font `sim::plot::find_font` finds.
#[cfg(feature = "plot")]
fn labelled(
    img: &fapstream::render::Image,
    size: u32,
    grid_labels: &fapstream::render::GridLabels,
) -> anyhow::Result<fapstream::render::Image> {
    use fapstream::render::{Font, FontError, label_grid};
    let path = fapstream::sim::plot::find_font().ok_or(FontError::NotFound)?;
    let font = Font::load(&path)?;
    Ok(label_grid(img, size, size, grid_labels, &font))
}

/// Without the `plot` feature there is no text rasteriser.
#[cfg(not(feature = "plot"))]
fn labelled(
    _img: &fapstream::render::Image,
    _size: u32,
    _grid_labels: &fapstream::render::GridLabels,
) -> anyhow::Result<fapstream::render::Image> {
    bail!("--labels and --title need fapstream built with the `plot` cargo feature")
}
