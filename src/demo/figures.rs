//! The paper's figures drawn from the demo's model ([`crate::render`]): Fig. 1, geometry
//! caricature (gamma); Fig. 2, motion intensity (tau) over a smile; Fig. 3(b), the
//! FAP-driven re-synthesis ([`FapDeformer`]) of synthesised expressions beside them.

use std::path::{Path, PathBuf};

use super::DemoError;
use crate::face::Dataset;
use crate::face::Mesh;
use crate::face::builtin;
use crate::fap::{DeformOptions, ExtractOptions, FapDeformer, FapExtractor, eyeball_centres};
use crate::model::eval::vrmse;
use crate::model::{FaceModel, Style};
use crate::render::{Framing, GridLabels, View, render_grid_views};

/// Cell size of the figures, px.
const CELL: u32 = 240;
/// Fig. 1's gammas (columns after the original).
pub const GAMMAS: [f64; 4] = [0.0, 0.7, 1.0, 1.3];
/// Fig. 2's taus (rows).
pub const TAUS: [f64; 4] = [0.5, 1.0, 1.25, 1.75];
/// Fig. 2's columns: phases from neutral (0) to the peak (pi).
const FIG2_STEPS: usize = 5;
/// The colour Fig. 3(b) marks the feature points in (a yellow that reads on skin).
const MARKER: [u8; 3] = [250, 215, 40];
/// Fig. 3(b)'s expressions, at their peak.
const FIG3_EXPRESSIONS: [&str; 3] = ["smile", "surprise", "anger"];

/// A figure written.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// The PNG.
    pub path: PathBuf,
    /// Its size, px.
    pub size: (u32, u32),
}

/// Fig. 3(b)'s measure: how far the FAP-driven re-synthesis is from the synthesis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resynthesis {
    /// vRMSE (mm) of the re-synthesised faces against the synthesised ones.
    pub vrmse_mm: f64,
    /// RMS motion (mm) of the synthesised faces from their neutral face, for scale.
    pub motion_mm: f64,
}

/// The meshes drawn with the built-in face's colours when they have its topology, in `cols`
/// columns, captioned and titled by `labels` (with the `plot` feature and a font found).
fn save(
    model: &FaceModel,
    meshes: &[Mesh],
    cols: usize,
    labels: &GridLabels,
    path: &Path,
) -> Result<Figure, DemoError> {
    save_marked(model, meshes, cols, labels, None, path)
}

/// As [`save`], with `marked`'s vertices drawn as dots in [`MARKER`] on the cell of that
/// index, where the face does not hide them.
fn save_marked(
    model: &FaceModel,
    meshes: &[Mesh],
    cols: usize,
    labels: &GridLabels,
    marked: Option<(usize, &[usize])>,
    path: &Path,
) -> Result<Figure, DemoError> {
    let colours = (*model.topology() == builtin::topology()).then(builtin::vertex_colours);
    let refs: Vec<&Mesh> = meshes.iter().collect();
    let mut img = render_grid_views(&refs, cols, &[View::Front], CELL, CELL, colours.as_deref());
    if let Some((k, vertices)) = marked
        && let Some(m) = meshes.get(k)
    {
        let framing = Framing::fit(&refs, View::Front, CELL, CELL);
        let cell = crate::render::draw_marked(m, &framing, colours.as_deref(), vertices, MARKER);
        let cols = cols.max(1);
        img.blit(&cell, (k % cols) as u32 * CELL, (k / cols) as u32 * CELL);
    }
    #[cfg(feature = "plot")]
    let img = match crate::sim::plot::find_font().map(|f| crate::render::Font::load(&f)) {
        Some(Ok(font)) => crate::render::label_grid(&img, CELL, CELL, labels, &font),
        _ => img,
    };
    #[cfg(not(feature = "plot"))]
    let _ = labels;
    img.save_png(path)?;
    Ok(Figure {
        path: path.to_path_buf(),
        size: (img.width, img.height),
    })
}

fn mesh(model: &FaceModel, flat: &[f64]) -> Mesh {
    Mesh::from_flat(flat, model.topology().clone())
}

/// The `n` people of `data` whose neutral faces (their first sequence's first frame) are
/// furthest from the mean neutral face, in the data's order, each with that face.
pub fn furthest_from_mean(data: &Dataset, n: usize) -> Vec<(&str, &[f64])> {
    let mut neutrals: Vec<(&str, &[f64])> = Vec::new();
    for s in &data.sequences {
        if let Some(f) = s.frames.frames().first()
            && !neutrals.iter().any(|(p, _)| *p == s.person)
        {
            neutrals.push((s.person.as_str(), f.as_slice()));
        }
    }
    let len = neutrals.first().map_or(0, |(_, f)| f.len());
    neutrals.retain(|(_, f)| f.len() == len);
    let mut mean = vec![0.0; len];
    for (_, f) in &neutrals {
        for (m, v) in mean.iter_mut().zip(f.iter()) {
            *m += v / neutrals.len() as f64;
        }
    }
    let far = |f: &[f64]| -> f64 { f.iter().zip(&mean).map(|(a, b)| (a - b) * (a - b)).sum() };
    let mut order: Vec<usize> = (0..neutrals.len()).collect();
    order.sort_by(|&a, &b| far(neutrals[b].1).total_cmp(&far(neutrals[a].1)));
    order.truncate(n);
    order.sort_unstable();
    order.into_iter().map(|i| neutrals[i]).collect()
}

/// Fig. 1: for each of `people` (training people's names), a row of its training neutral
/// face, then its geometry at each of [`GAMMAS`] (0: the mean face; 1: the person; above
/// 1: a caricature), written to `path`.
pub fn fig1(
    model: &FaceModel,
    original: &[&[f64]],
    people: &[&str],
    path: &Path,
) -> Result<Figure, DemoError> {
    let p = model.people().len();
    let (mut meshes, mut captions) = (Vec::new(), Vec::new());
    for (name, neutral) in people.iter().zip(original) {
        let i = model.require_person(name)?;
        let alpha = Style::person(p, i).alpha;
        meshes.push(mesh(model, neutral));
        captions.push(format!("{name}: training face"));
        for g in GAMMAS {
            meshes.push(mesh(model, &model.geometry(&alpha, g)));
            captions.push(format!("{name}: gamma = {g:.1}"));
        }
    }
    let labels = GridLabels::captions(captions)
        .with_title("Fig. 1: geometry caricature by gamma (0: the mean face, 1: the person)");
    save(model, &meshes, GAMMAS.len() + 1, &labels, path)
}

/// Fig. 2: `expression` in the mean style, one row per tau of [`TAUS`], columns from
/// neutral to the peak, written to `path`.
pub fn fig2(model: &FaceModel, expression: &str, path: &Path) -> Result<Figure, DemoError> {
    let e = model.require_expression(expression)?;
    let (mut meshes, mut captions) = (Vec::new(), Vec::new());
    for tau in TAUS {
        let style = Style {
            tau,
            ..Style::mean(model.people().len())
        };
        for k in 0..FIG2_STEPS {
            let phase = k as f64 / (FIG2_STEPS - 1) as f64;
            let theta = std::f64::consts::PI * phase;
            meshes.push(mesh(model, &model.synthesize(e, &style, theta)));
            captions.push(format!("tau = {tau}, {:.0} % to peak", 100.0 * phase));
        }
    }
    let labels = GridLabels::captions(captions).with_title(format!(
        "Fig. 2: intensity, tau, over a {expression} (mean style)"
    ));
    save(model, &meshes, FIG2_STEPS, &labels, path)
}

/// Fig. 3(b): in `style`, the neutral face and three expressions at their peak as the model
/// synthesises them (top row), and below each the neutral face moved by the FAPs extracted
/// from it (the FAP layer's deformer); written to `path`, with the re-synthesis error.
pub fn fig3b(
    model: &FaceModel,
    style: &Style,
    path: &Path,
) -> Result<(Figure, Resynthesis), DemoError> {
    let neutral = model.geometry(&style.alpha, style.gamma);
    let features = model.features();
    let extractor = FapExtractor::new(
        &neutral,
        features,
        ExtractOptions {
            eye_centres: eyeball_centres(&neutral, features, model.topology()),
            ..ExtractOptions::default()
        },
    )?;
    let deformer = FapDeformer::new(
        &neutral,
        features,
        Some(model.topology()),
        DeformOptions::default(),
    )?;
    let (mut top, mut bottom) = (vec![mesh(model, &neutral)], vec![mesh(model, &neutral)]);
    let (mut above, mut below) = (
        vec!["neutral, feature points marked".to_string()],
        vec!["neutral, no FAPs".to_string()],
    );
    let (mut err2, mut motion2) = (0.0, 0.0);
    let names: Vec<&str> = FIG3_EXPRESSIONS
        .into_iter()
        .filter(|e| model.expression_index(e).is_some())
        .collect();
    for name in &names {
        let e = model.require_expression(name)?;
        let synthesised = model.synthesize(e, style, std::f64::consts::PI);
        let faps = extractor.extract(&synthesised)?;
        let again = deformer.deform(&faps);
        err2 += vrmse(&[&again], &[&synthesised]).powi(2);
        motion2 += vrmse(&[&neutral], &[&synthesised]).powi(2);
        top.push(mesh(model, &synthesised));
        bottom.push(mesh(model, &again));
        above.push(format!("{name}: synthesised"));
        below.push(format!("{name}: from {} FAPs", faps.mask.count()));
    }
    let cols = top.len();
    top.extend(bottom);
    above.extend(below);
    let n = names.len().max(1) as f64;
    let labels = GridLabels::captions(above)
        .with_title("Fig. 3(b): synthesis (top) and its FAP-driven re-synthesis (bottom)");
    let points: Vec<usize> = features.iter().map(|(_, f)| f.vertex).collect();
    let figure = save_marked(model, &top, cols, &labels, Some((0, &points)), path)?;
    Ok((
        figure,
        Resynthesis {
            vrmse_mm: (err2 / n).sqrt(),
            motion_mm: (motion2 / n).sqrt(),
        },
    ))
}
