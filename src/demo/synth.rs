//! The demo's model stage: the built-in face fitted, one expression cycle synthesised and
//! extracted to FAPs, and the `.fap` text round trip of those frames.

use std::time::{Duration, Instant};

use fapstream_protocol::FapValues;

use super::{DemoError, check};
use crate::engine::ModelFapSource;
use crate::face::builtin::{self, BuiltinOptions};
use crate::fap::ExtractOptions;
use crate::fap::text::{FapFile, WriteOptions, read_fap, write_fap};
use crate::model::{FaceModel, FitConfig, Style};

/// The expression and style to synthesise (person weights by person name).
#[derive(Clone, Debug)]
pub struct StyleChoice {
    /// The expression, e.g. `smile`.
    pub expression: String,
    /// Geometry style as person weights (`None`: the demo's default, p0=0.6,p1=0.4).
    pub geometry: Option<Vec<(String, f64)>>,
    /// Motion style as person weights (`None`: the demo's default, p2=0.7,p3=0.3).
    pub motion: Option<Vec<(String, f64)>>,
    /// Geometry exaggeration (caricature).
    pub gamma: f64,
    /// Motion intensity.
    pub tau: f64,
}

/// What the model stage of the demo produced.
pub struct Synthesised {
    /// One FAP frame per tick of one expression cycle.
    pub frames: Vec<FapValues>,
    /// Mean time to synthesise and extract one frame.
    pub per_frame: Duration,
}

/// Builds the built-in face with `people` people (at least 2) and fits the model on it,
/// saying what it did to `out` (one line per stage).
pub fn fit_builtin(people: usize, out: &mut dyn FnMut(&str)) -> Result<FaceModel, DemoError> {
    check(people >= 2, || "--people must be at least 2".into())?;
    let t0 = Instant::now();
    let data = builtin::try_dataset(&BuiltinOptions {
        people,
        ..Default::default()
    })?;
    out(&format!(
        "built-in face: {} people x {} expressions x {} frames, {} vertices, {} feature points ({:.2} s)",
        data.people().len(),
        data.expressions().len(),
        data.sequences[0].frames.n_frames(),
        data.n_vertices(),
        data.features.len(),
        t0.elapsed().as_secs_f64()
    ));
    let t1 = Instant::now();
    let model = FaceModel::fit(&data, &FitConfig::default()).map_err(DemoError::Fit)?;
    out(&format!(
        "model: GRBF ({} centres, thin-plate) + bilinear styles fitted in {:.2} s",
        model.config().centres,
        t1.elapsed().as_secs_f64()
    ));
    Ok(model)
}

/// Person weights as `p0=0.6,p1=0.4`.
fn weights_text(w: &[(String, f64)]) -> String {
    w.iter()
        .map(|(p, x)| format!("{p}={x}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Learns the model on the built-in face and synthesises `n` FAP frames of one cycle in
/// `style`, reporting each stage to `out`.
pub fn synthesise(
    people: usize,
    style: &StyleChoice,
    n: u16,
    out: &mut dyn FnMut(&str),
) -> Result<Synthesised, DemoError> {
    let model = fit_builtin(people, out)?;
    let default_geometry = [("p0".to_string(), 0.6), ("p1".to_string(), 0.4)];
    let default_motion = [("p2".to_string(), 0.7), ("p3".to_string(), 0.3)];
    let geometry = style.geometry.as_deref().unwrap_or(&default_geometry);
    let motion = style.motion.as_deref().unwrap_or(&default_motion);
    let expression = model.require_expression(&style.expression)?;
    let st = Style::from_weights(&model, Some(geometry), Some(motion), style.gamma, style.tau)?;
    let mut source = ModelFapSource::new(&model, expression, &st, ExtractOptions::default())?;
    let t2 = Instant::now();
    let (frames, _) = source.cycle(usize::from(n))?;
    let per_frame = t2.elapsed() / u32::from(n.max(1));
    out(&format!(
        "synthesised {:?}: geometry {}, motion {}, gamma {}, tau {}; {} FAPs per frame from {} vertices, {:.2} µs per frame (synthesis + extraction)",
        style.expression,
        weights_text(geometry),
        weights_text(motion),
        style.gamma,
        style.tau,
        source.extractor().mask().count(),
        source.extractor().vertices().len(),
        per_frame.as_secs_f64() * 1e6
    ));
    Ok(Synthesised { frames, per_frame })
}

/// Writes `frames` as `.fap` text and reads them back with the tolerant reader; the bytes
/// written.
pub fn through_fap_text(frames: &[FapValues], fps: f64) -> Result<usize, DemoError> {
    let file = FapFile::from_values("demo", fps, frames.iter().copied());
    let (bytes, _) = write_fap(&file, &WriteOptions::default());
    let back = read_fap(&bytes).map_err(|source| DemoError::FapRead {
        what: "the .fap text".into(),
        source,
    })?;
    let got: Vec<FapValues> = back.file.frames.iter().map(|f| f.values).collect();
    check(got == frames, || {
        ".fap text round trip changed the frames".into()
    })?;
    Ok(bytes.len())
}
