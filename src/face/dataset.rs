//! A dataset: people x expressions -> mesh sequences in one vertex correspondence, with the
//! capture rate, source units and feature-point map.

use super::features::FeatureMap;
use super::mesh::{MeshSequence, Polygons, SequenceError};

/// Length units a dataset may be stored in; fapstream works in mm internally.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Units {
    /// Millimetres (the internal unit).
    #[default]
    Millimetres,
    /// Centimetres.
    Centimetres,
    /// Metres.
    Metres,
}

impl Units {
    /// How many mm one unit is.
    pub fn to_mm(self) -> f64 {
        match self {
            Units::Millimetres => 1.0,
            Units::Centimetres => 10.0,
            Units::Metres => 1000.0,
        }
    }

    /// The manifest spelling: "mm", "cm" or "m".
    pub fn as_str(self) -> &'static str {
        match self {
            Units::Millimetres => "mm",
            Units::Centimetres => "cm",
            Units::Metres => "m",
        }
    }

    /// Parses "mm", "cm" or "m".
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "mm" => Some(Units::Millimetres),
            "cm" => Some(Units::Centimetres),
            "m" => Some(Units::Metres),
            _ => None,
        }
    }
}

/// One captured sequence: a person performing an expression, neutral -> peak -> neutral.
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// Person id, e.g. "p0".
    pub person: String,
    /// Expression name, e.g. "smile".
    pub expression: String,
    /// The frames, in mm, face-centred.
    pub frames: MeshSequence,
}

/// People x expressions -> sequences, all with the same vertex count and correspondence.
///
/// Vertex positions held here are always in mm; `units` records what the files on disk use.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// Units of the files the dataset came from or will be written in.
    pub units: Units,
    /// Capture rate in frames per second.
    pub fps: f64,
    /// Polygons shared by every frame, for rendering (empty when unknown).
    pub topology: Polygons,
    /// MPEG-4 feature point -> vertex.
    pub features: FeatureMap,
    /// The sequences, in manifest order.
    pub sequences: Vec<Sequence>,
}

impl Dataset {
    /// Vertex count shared by every sequence (0 for an empty dataset).
    pub fn n_vertices(&self) -> usize {
        self.sequences
            .first()
            .map(|s| s.frames.n_vertices())
            .unwrap_or(0)
    }

    /// Person ids in order of first appearance.
    pub fn people(&self) -> Vec<String> {
        unique(self.sequences.iter().map(|s| s.person.as_str()))
    }

    /// Expression names in order of first appearance.
    pub fn expressions(&self) -> Vec<String> {
        unique(self.sequences.iter().map(|s| s.expression.as_str()))
    }

    /// The sequence of `person` performing `expression`, if present.
    pub fn sequence(&self, person: &str, expression: &str) -> Option<&Sequence> {
        self.sequences
            .iter()
            .find(|s| s.person == person && s.expression == expression)
    }

    /// A complete grid of `people` x `expressions` sequences of `n_vertices`-vertex frames,
    /// person p and expression e named `p{p}` and `e{e}`, the frames of (p, e) being
    /// `frames(p, e)` (called person by person, expression by expression); in mm at 25 fps,
    /// with no topology and no feature points. For synthetic data (tests, benchmarks).
    pub fn from_grid(
        people: usize,
        expressions: usize,
        n_vertices: usize,
        mut frames: impl FnMut(usize, usize) -> Vec<Vec<f64>>,
    ) -> Result<Dataset, SequenceError> {
        let mut sequences = Vec::with_capacity(people * expressions);
        for p in 0..people {
            for e in 0..expressions {
                sequences.push(Sequence {
                    person: format!("p{p}"),
                    expression: format!("e{e}"),
                    frames: MeshSequence::new(n_vertices, frames(p, e))?,
                });
            }
        }
        Ok(Dataset {
            units: Units::Millimetres,
            fps: 25.0,
            topology: Vec::new(),
            features: FeatureMap::new(),
            sequences,
        })
    }

    /// The dataset without `person`'s sequences (for leave-one-person-out protocols).
    pub fn without_person(&self, person: &str) -> Dataset {
        Dataset {
            sequences: self
                .sequences
                .iter()
                .filter(|s| s.person != person)
                .cloned()
                .collect(),
            ..self.clone()
        }
    }
}

fn unique<'a>(names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        if !out.iter().any(|o| o == n) {
            out.push(n.to_string());
        }
    }
    out
}
