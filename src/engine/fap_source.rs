//! [`ModelFapSource`]: FAP frames of one expression, synthesised by a [`FaceModel`] in a
//! [`Style`], at any phase.

use crate::fap::FapValues;
use crate::fap::{ExtractError, ExtractOptions, FapExtractor, eyeball_centres};
use crate::model::{FaceModel, ModelError, Prepared, Style};

/// Why a [`ModelFapSource`] could not be built or could not produce a frame.
#[derive(Debug, thiserror::Error)]
pub enum FapSourceError {
    /// The model refused the expression or style.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// FAP extraction could not be set up on the style's face.
    #[error("FAP extraction on the model's face")]
    Extract(#[from] ExtractError),
}

/// Synthesises one expression in one style and extracts its FAPs, frame by frame.
///
/// Built once per style change: the style's neutral face (geometry alone, `gamma` applied)
/// gives the FAPU and the extractor's rest positions, and the model's coefficients are folded
/// into a [`Prepared`] that evaluates only the feature-point vertices the extractor reads.
pub struct ModelFapSource {
    prepared: Prepared,
    extractor: FapExtractor,
    neutral: Vec<f64>,
    compact: Vec<f32>,
}

impl ModelFapSource {
    /// A source for `expression` (an index into `model.expressions()`) in `style`.
    /// `opts.eye_centres` is filled from the model's eyeballs when left at `None`.
    pub fn new(
        model: &FaceModel,
        expression: usize,
        style: &Style,
        mut opts: ExtractOptions,
    ) -> Result<Self, FapSourceError> {
        let neutral = model.geometry(&style.alpha, style.gamma);
        if opts.eye_centres == [None, None] {
            opts.eye_centres = eyeball_centres(&neutral, model.features(), model.topology());
        }
        let extractor = FapExtractor::new(&neutral, model.features(), opts)?;
        let prepared = model.try_prepare(expression, style, Some(extractor.vertices()))?;
        let compact = vec![0.0f32; prepared.len()];
        Ok(ModelFapSource {
            prepared,
            extractor,
            neutral,
            compact,
        })
    }

    /// The FAPs at phase `theta` (radians; 0 = neutral, near pi = peak) into `out`.
    pub fn frame(&mut self, theta: f64, out: &mut FapValues) -> Result<(), FapSourceError> {
        self.prepared.frame(theta, &mut self.compact);
        self.extractor.extract_compact(&self.compact, out)?;
        Ok(())
    }

    /// `n` frames of one expression cycle (frame `i` at phase `2 pi i / n`: neutral -> peak
    /// -> neutral) and each frame's [`ModelFapSource::displacement_rms`].
    pub fn cycle(&mut self, n: usize) -> Result<(Vec<FapValues>, Vec<f64>), FapSourceError> {
        let mut frames = Vec::with_capacity(n);
        let mut magnitude = Vec::with_capacity(n);
        for i in 0..n {
            let theta = std::f64::consts::TAU * i as f64 / n as f64;
            let mut v = FapValues::default();
            self.frame(theta, &mut v)?;
            magnitude.push(self.displacement_rms());
            frames.push(v);
        }
        Ok((frames, magnitude))
    }

    /// The feature-point positions (xyz in mm, in [`FapExtractor::vertices`] order) of the
    /// last frame produced.
    pub fn feature_positions(&self) -> &[f32] {
        &self.compact
    }

    /// RMS displacement (mm) of the last frame's feature points from the style's neutral face.
    pub fn displacement_rms(&self) -> f64 {
        let vertices = self.extractor.vertices();
        if vertices.is_empty() {
            return 0.0;
        }
        let sum: f64 = vertices
            .iter()
            .enumerate()
            .map(|(slot, &v)| {
                (0..3)
                    .map(|k| {
                        let d = f64::from(self.compact[3 * slot + k]) - self.neutral[3 * v + k];
                        d * d
                    })
                    .sum::<f64>()
            })
            .sum();
        (sum / (3 * vertices.len()) as f64).sqrt()
    }

    /// The extractor (its FAPU, mask and vertex list), e.g. to set FAP 1 or FAP 2.
    pub fn extractor(&self) -> &FapExtractor {
        &self.extractor
    }

    /// Mutable access to the extractor, e.g. to set FAP 1 (viseme) or FAP 2 (expression).
    pub fn extractor_mut(&mut self) -> &mut FapExtractor {
        &mut self.extractor
    }

    /// The style's neutral face (flat 3N, mm).
    pub fn neutral(&self) -> &[f64] {
        &self.neutral
    }
}
