//! The demo's model stage: the built-in face built and the model fitted on it, the model's
//! training error, and the styles of the programme's expressions.

use std::time::Instant;

use super::{DemoError, check};
use crate::face::Dataset;
use crate::face::builtin::{self, BuiltinOptions};
use crate::model::eval::vrmse;
use crate::model::{FaceModel, FitConfig, Style};

/// An expression of the programme and its style (person weights by person name).
#[derive(Clone, Debug)]
pub struct StyleChoice {
    /// The expression, e.g. `smile`.
    pub expression: String,
    /// Geometry style as person weights (`None`: the mean style).
    pub geometry: Option<Vec<(String, f64)>>,
    /// Motion style as person weights (`None`: the mean style).
    pub motion: Option<Vec<(String, f64)>>,
    /// Geometry exaggeration (caricature).
    pub gamma: f64,
    /// Motion intensity.
    pub tau: f64,
}

/// `[("p0", 0.6), ...]` from `&[("p0", 0.6), ...]`.
fn weights(w: &[(&str, f64)]) -> Option<Vec<(String, f64)>> {
    Some(w.iter().map(|&(p, x)| (p.to_string(), x)).collect())
}

/// The demo's programme: a smile mixing p0's and p1's geometry with p2's and p3's motion
/// as learned (gamma 1, tau 1), then a surprise on p1's and p3's geometry, exaggerated
/// (gamma 1.3), with p0's and p2's motion stronger than learned (tau 1.5).
pub fn default_programme() -> Vec<StyleChoice> {
    vec![
        StyleChoice {
            expression: "smile".into(),
            geometry: weights(&[("p0", 0.6), ("p1", 0.4)]),
            motion: weights(&[("p2", 0.7), ("p3", 0.3)]),
            gamma: 1.0,
            tau: 1.0,
        },
        StyleChoice {
            expression: "surprise".into(),
            geometry: weights(&[("p1", 0.5), ("p3", 0.5)]),
            motion: weights(&[("p0", 0.5), ("p2", 0.5)]),
            gamma: 1.3,
            tau: 1.5,
        },
    ]
}

impl StyleChoice {
    /// The style over `model`'s people.
    pub fn style(&self, model: &FaceModel) -> Result<Style, DemoError> {
        Ok(Style::from_weights(
            model,
            self.geometry.as_deref(),
            self.motion.as_deref(),
            self.gamma,
            self.tau,
        )?)
    }

    /// `smile (geometry p0=0.6,p1=0.4, motion p2=0.7,p3=0.3, gamma 1, tau 1)`.
    pub fn describe(&self) -> String {
        let text = |w: &Option<Vec<(String, f64)>>| match w {
            None => "mean".to_string(),
            Some(w) => w
                .iter()
                .map(|(p, x)| format!("{p}={x}"))
                .collect::<Vec<_>>()
                .join(","),
        };
        format!(
            "{} (geometry {}, motion {}, gamma {}, tau {})",
            self.expression,
            text(&self.geometry),
            text(&self.motion),
            self.gamma,
            self.tau
        )
    }
}

/// The built-in face and the model trained on it.
pub(super) struct Trained {
    /// The dataset the model learned from.
    pub data: Dataset,
    /// The model.
    pub model: FaceModel,
    /// Seconds spent building the dataset.
    pub build_s: f64,
    /// Seconds spent fitting.
    pub fit_s: f64,
}

/// Builds the built-in face with `people` people (at least 2) and fits the model on it,
/// saying what it did to `out` (one line per stage).
pub fn fit_builtin(people: usize, out: &mut dyn FnMut(&str)) -> Result<FaceModel, DemoError> {
    let t = train(people)?;
    out(&dataset_line(&t));
    out(&format!(
        "model: GRBF ({} centres, thin-plate) + bilinear styles fitted in {:.2} s",
        t.model.config().centres,
        t.fit_s
    ));
    Ok(t.model)
}

/// Builds the built-in face with `people` people (at least 2) and fits the model on it.
pub(super) fn train(people: usize) -> Result<Trained, DemoError> {
    check(people >= 2, || "--people must be at least 2".into())?;
    let t0 = Instant::now();
    let data = builtin::try_dataset(&BuiltinOptions {
        people,
        ..Default::default()
    })?;
    let build_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let model = FaceModel::fit(&data, &FitConfig::default()).map_err(DemoError::Fit)?;
    Ok(Trained {
        data,
        model,
        build_s,
        fit_s: t1.elapsed().as_secs_f64(),
    })
}

/// `built-in face: 6 people x 4 expressions x 40 frames, ... vertices, ... feature points`.
pub(super) fn dataset_line(t: &Trained) -> String {
    let data = &t.data;
    format!(
        "built-in face: {} people x {} expressions x {} frames, {} vertices, {} feature points ({:.2} s)",
        data.people().len(),
        data.expressions().len(),
        data.sequences.first().map_or(0, |s| s.frames.n_frames()),
        data.n_vertices(),
        data.features.len(),
        t.build_s
    )
}

/// How well the model reproduces what it learned from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TrainingError {
    /// vRMSE (mm) of the model's synthesis of the training frames compared (every fourth
    /// of each sequence) in their person's style at their fitted angle, against them.
    pub vrmse_mm: f64,
    /// RMS motion of those frames from their neutral frame (mm), for scale.
    pub motion_mm: f64,
    /// Frames compared.
    pub frames: usize,
}

/// Every how many frames of a training sequence the training error takes one.
const ERROR_EVERY: usize = 4;

/// The model's training error on `data` (every sequence, every fourth frame).
pub(super) fn training_error(
    data: &Dataset,
    model: &FaceModel,
) -> Result<TrainingError, DemoError> {
    let p = model.people().len();
    // Every frame has the same vertex count, so the mean of the frames' squared vRMSE is
    // the squared vRMSE of all of them.
    let (mut err2, mut motion2, mut n) = (0.0, 0.0, 0usize);
    for seq in &data.sequences {
        let person = model.require_person(&seq.person)?;
        let expression = model.require_expression(&seq.expression)?;
        let style = Style::person(p, person);
        let thetas = model.thetas(person, expression);
        let frames = seq.frames.frames();
        for (frame, &theta) in frames.iter().zip(thetas).step_by(ERROR_EVERY) {
            let pred = model.synthesize(expression, &style, theta);
            err2 += vrmse(&[&pred], &[frame]).powi(2);
            motion2 += vrmse(&[&frames[0]], &[frame]).powi(2);
            n += 1;
        }
    }
    let mean = |x: f64| (x / n.max(1) as f64).sqrt();
    Ok(TrainingError {
        vrmse_mm: mean(err2),
        motion_mm: mean(motion2),
        frames: n,
    })
}
