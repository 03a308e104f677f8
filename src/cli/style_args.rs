//! Style options shared by `synth`, `fap extract`, `trial`, `demo` and (without the expression) `stream`: which expression, whose geometry and
//! motion, caricature (gamma) and intensity (tau).

use fapstream::model::{FaceModel, ModelError, Style};

/// The style of a synthesised expression, as given on the command line.
#[derive(clap::Args, Debug, Clone)]
pub struct StyleArgs {
    /// Expression to synthesise, e.g. smile.
    #[arg(long, default_value = "smile")]
    pub expression: String,
    /// Whose geometry and motion, gamma and tau.
    #[command(flatten)]
    pub mix: MixArgs,
}

/// A style mix as given on the command line (`stream` takes it without an expression).
#[derive(clap::Args, Debug, Clone)]
pub struct MixArgs {
    /// Geometry style as person weights, e.g. p0=0.5,p1=0.5 (default: the mean style).
    // A qualified `std::vec::Vec` keeps clap from treating the list as repeated values.
    #[arg(long, value_parser = parse_weights)]
    pub geometry: Option<std::vec::Vec<(String, f64)>>,
    /// Motion style as person weights, e.g. p2=0.7,p3=0.3 (default: the mean style).
    #[arg(long, value_parser = parse_weights)]
    pub motion: Option<std::vec::Vec<(String, f64)>>,
    /// Geometry exaggeration: 0 = mean face, 1 = the person, > 1 caricature.
    #[arg(long, default_value_t = 1.0)]
    pub gamma: f64,
    /// Motion intensity: 1 = as learned, < 1 milder, > 1 stronger.
    #[arg(long, default_value_t = 1.0)]
    pub tau: f64,
}

impl MixArgs {
    /// The style these options give over `model`'s people (names checked there).
    pub fn style(&self, model: &FaceModel) -> Result<Style, ModelError> {
        Style::from_weights(
            model,
            self.geometry.as_deref(),
            self.motion.as_deref(),
            self.gamma,
            self.tau,
        )
    }
}

/// Why a `--geometry`/`--motion` weight list was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum WeightsError {
    /// A part without `=`.
    #[error("{part:?}: expected PERSON=WEIGHT")]
    NotPair {
        /// The part.
        part: String,
    },
    /// A weight that is not a finite number.
    #[error("{part:?}: the weight must be a finite number")]
    BadWeight {
        /// The part.
        part: String,
    },
    /// Nothing given.
    #[error("expected at least one PERSON=WEIGHT")]
    Empty,
}

/// Parses `name=weight,name=weight,...`.
pub fn parse_weights(s: &str) -> Result<Vec<(String, f64)>, WeightsError> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, w) = part
            .split_once('=')
            .ok_or_else(|| WeightsError::NotPair { part: part.into() })?;
        let w: f64 = w
            .trim()
            .parse()
            .ok()
            .filter(|w: &f64| w.is_finite())
            .ok_or_else(|| WeightsError::BadWeight { part: part.into() })?;
        out.push((name.trim().to_string(), w));
    }
    if out.is_empty() {
        return Err(WeightsError::Empty);
    }
    Ok(out)
}
