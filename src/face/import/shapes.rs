//! The common form every importer produces: a mean face, identity modes and named expression
//! shapes (each a per-vertex displacement in mm), with expression recipes that mix them.

use super::ModelKind;
use crate::face::features::FeatureMap;
use crate::face::mesh::Polygons;

/// Which side of the face a shape acts on (the face's own left is +x).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeSide {
    /// The face's left half (+x).
    Left,
    /// The face's right half (-x).
    Right,
    /// Both sides / the midline.
    Centre,
}

/// One expression shape: displacement (flat, mm) at weight 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Name as in the source (split halves end in `_L` / `_R`).
    pub name: String,
    /// The side the shape acts on.
    pub side: ShapeSide,
    /// Flat vertex-major displacement in mm.
    pub delta: Vec<f64>,
}

/// One ingredient of an expression recipe.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Shape indices (one per side for left/right pairs).
    pub shapes: Vec<usize>,
    /// Nominal weight.
    pub weight: f64,
    /// Optional parts are included for some people only (person-specific mixing).
    pub optional: bool,
}

/// A named expression: shapes mixed with weights, animated neutral -> peak -> neutral.
#[derive(Clone, Debug, PartialEq)]
pub struct Recipe {
    /// Expression name.
    pub name: String,
    /// The parts, in order of onset (later parts lag more).
    pub parts: Vec<Part>,
}

/// A face model in common form.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeModel {
    /// Which model this is.
    pub kind: ModelKind,
    /// Mean (neutral) face, flat, mm.
    pub mean: Vec<f64>,
    /// Identity modes, flat mm displacement per unit coefficient (coefficients ~ N(0, 1)).
    pub identity: Vec<Vec<f64>>,
    /// Expression shapes.
    pub shapes: Vec<Shape>,
    /// Expression recipes (the kind's default expressions).
    pub recipes: Vec<Recipe>,
    /// Polygons.
    pub topology: Polygons,
    /// Feature points.
    pub features: FeatureMap,
}

impl ShapeModel {
    /// Number of vertices.
    pub fn n_vertices(&self) -> usize {
        self.mean.len() / 3
    }

    /// Index of the shape called `name`.
    pub fn shape_index(&self, name: &str) -> Option<usize> {
        self.shapes.iter().position(|s| s.name == name)
    }

    /// Shape indices for a part name: `{S}` expands to `L`/`R`, `{s}` to `l`/`r`; a plain
    /// name matches itself or, failing that, its split halves `name_L` and `name_R`.
    pub fn resolve(&self, pattern: &str) -> Option<Vec<usize>> {
        let sides: Vec<String> = if pattern.contains("{S}") {
            vec![pattern.replace("{S}", "L"), pattern.replace("{S}", "R")]
        } else if pattern.contains("{s}") {
            vec![pattern.replace("{s}", "l"), pattern.replace("{s}", "r")]
        } else if self.shape_index(pattern).is_some() {
            vec![pattern.to_string()]
        } else {
            vec![format!("{pattern}_L"), format!("{pattern}_R")]
        };
        sides.iter().map(|n| self.shape_index(n)).collect()
    }

    /// The recipe called `name`, or a one-shape recipe when `name` is a shape (or a split
    /// pair).
    pub fn recipe(&self, name: &str) -> Option<Recipe> {
        if let Some(r) = self.recipes.iter().find(|r| r.name == name) {
            return Some(r.clone());
        }
        let shapes = self.resolve(name)?;
        Some(Recipe {
            name: name.to_string(),
            parts: vec![Part {
                shapes,
                weight: 1.0,
                optional: false,
            }],
        })
    }

    /// Builds recipes from `(name, [(part pattern, weight, optional)])`, skipping parts the
    /// model lacks (an import of a trimmed model still works); a recipe with no part left is
    /// dropped.
    pub fn add_recipes(&mut self, table: super::recipes::Table) {
        for (name, parts) in table {
            let parts: Vec<Part> = parts
                .iter()
                .filter_map(|(p, w, opt)| {
                    self.resolve(p).map(|shapes| Part {
                        shapes,
                        weight: *w,
                        optional: *opt,
                    })
                })
                .collect();
            if !parts.is_empty() {
                self.recipes.push(Recipe {
                    name: name.to_string(),
                    parts,
                });
            }
        }
    }
}

/// Splits a whole-face displacement into left and right halves with a smooth mask
/// `w_L(x) = (1 + tanh(x / width)) / 2` on the neutral x coordinate; the halves sum to the
/// original exactly.
pub(crate) fn split_left_right(delta: &[f64], mean: &[f64], width: f64) -> (Vec<f64>, Vec<f64>) {
    let mut left = vec![0.0; delta.len()];
    let mut right = vec![0.0; delta.len()];
    for i in 0..delta.len() / 3 {
        let w = 0.5 * (1.0 + (mean[3 * i] / width).tanh());
        for k in 0..3 {
            let d = delta[3 * i + k];
            left[3 * i + k] = w * d;
            right[3 * i + k] = d - w * d;
        }
    }
    (left, right)
}

/// Replaces the shapes named in `names` by their `_L` / `_R` halves.
pub(crate) fn split_shapes(
    shapes: Vec<Shape>,
    names: &[&str],
    mean: &[f64],
    width: f64,
) -> Vec<Shape> {
    let mut out = Vec::with_capacity(shapes.len() * 2);
    for s in shapes {
        if names.contains(&s.name.as_str()) {
            let (l, r) = split_left_right(&s.delta, mean, width);
            out.push(Shape {
                name: format!("{}_L", s.name),
                side: ShapeSide::Left,
                delta: l,
            });
            out.push(Shape {
                name: format!("{}_R", s.name),
                side: ShapeSide::Right,
                delta: r,
            });
        } else {
            out.push(s);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halves_sum_to_whole() {
        let mean = vec![-10.0, 0.0, 0.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0];
        let delta = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let (l, r) = split_left_right(&delta, &mean, 2.0);
        for i in 0..9 {
            assert!((l[i] + r[i] - delta[i]).abs() < 1e-12);
        }
        assert!(l[0].abs() < 0.01 && (l[6] - 7.0).abs() < 0.01 && (l[3] - 2.0).abs() < 1e-12);
    }
}
