//! CANDIDE-3.1.6 (`candide3.wfm`, J. Ahlberg): 113 vertices, 184 triangles, 14 shape units,
//! 11 action units and 54 MPEG-4 FAP units, each FAP unit tagged with its FAPU.
//!
//! The model is in its own units (face height about 2); the importer scales by
//! [`MM_PER_UNIT`] (interpupillary distance then about 61 mm). A FAP unit's displacement is
//! per FAPU: with FAP value `a`, vertex `v` moves `a x FAPU x d_v`.

use std::path::Path;

use super::recipes;
use super::shapes::{Shape, ShapeModel, ShapeSide, split_shapes};
use super::{ImportError, ModelKind, UnitLengths};
use crate::face::features::{FeatureMap, FeaturePoint};

mod parse;
pub use parse::parse_wfm;

/// The model file's name inside the folder.
pub const FILE: &str = "candide3.wfm";
/// mm per CANDIDE unit.
pub const MM_PER_UNIT: f64 = 100.0;
/// Standard deviation of the drawn shape-unit coefficients.
pub const SHAPE_UNIT_SD: f64 = 0.35;

/// An animation or shape unit: a name and per-vertex displacements.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    /// The name as written (e.g. `AUV11 Jaw drop (AU26/27)`, `Head height`).
    pub name: String,
    /// (vertex, displacement) pairs, in CANDIDE units per unit value.
    pub displacements: Vec<(usize, [f64; 3])>,
}

/// A FAP unit: which FAP, its FAPU tag and the displacement per FAPU.
#[derive(Clone, Debug, PartialEq)]
pub struct FapUnit {
    /// The FAP number (3..=64).
    pub fap: u8,
    /// The FAP name as written (e.g. `open_jaw`).
    pub name: String,
    /// The FAPU tag as written (`MNS`, `MW`, `ENS`, `ES`, `IRISD`); `None` for the eyeball
    /// units, which the file leaves untagged.
    pub fapu: Option<String>,
    /// (vertex, direction) pairs, per FAPU.
    pub displacements: Vec<(usize, [f64; 3])>,
}

/// CANDIDE-3 as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct CandideModel {
    /// Vertices in CANDIDE units.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles.
    pub triangles: Vec<[u32; 3]>,
    /// The 11 action units (`AUV0` ...).
    pub action_units: Vec<Unit>,
    /// The FAP units.
    pub fap_units: Vec<FapUnit>,
    /// The shape units.
    pub shape_units: Vec<Unit>,
}

/// MPEG-4 feature point moved by FAPs 3..=64 (none for 43..=50: tongue and head).
pub fn fap_feature_point(fap: u8) -> Option<FeaturePoint> {
    let (g, i) = match fap {
        3 | 14 | 15 => (2, 1),
        4 | 17 => (2, 2),
        5 | 16 => (2, 3),
        6 | 12 => (2, 4),
        7 | 13 => (2, 5),
        8 => (2, 6),
        9 => (2, 7),
        10 => (2, 8),
        11 => (2, 9),
        18 => (2, 10),
        19..=22 => (3, fap - 18),
        23 | 25 | 27 | 29 => (3, 5),
        24 | 26 | 28 | 30 => (3, 6),
        31..=36 => (4, fap - 30),
        37 => (4, 1),
        38 => (4, 2),
        39..=42 => (5, fap - 38),
        51..=58 => (8, fap - 50),
        59 => (8, 3),
        60 => (8, 4),
        61 => (9, 1),
        62 => (9, 2),
        63 | 64 => (9, 3),
        _ => return None,
    };
    Some(FeaturePoint::new(g, i))
}

/// Reads `candide3.wfm` from `dir`.
pub fn read_model(dir: &Path) -> Result<CandideModel, ImportError> {
    let path = dir.join(FILE);
    let bytes = std::fs::read(&path).map_err(|source| ImportError::Io {
        path: path.clone(),
        source,
    })?;
    parse_wfm(&String::from_utf8_lossy(&bytes), &path)
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// The vertex a FAP unit moves most: `(vertex, clear)`. When several vertices share the
/// largest displacement, the tied vertex nearest their centroid is taken if it is clearly
/// the nearest (within half the next distance, e.g. the midline vertex of a symmetric
/// set); otherwise the point is ambiguous (`clear` false) and is placed at the mesh vertex
/// nearest the centroid (lowest index on ties).
pub fn most_moved(unit: &FapUnit, vertices: &[[f64; 3]]) -> Option<(usize, bool)> {
    let mag = |d: [f64; 3]| (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let max = unit
        .displacements
        .iter()
        .map(|(_, d)| mag(*d))
        .fold(0.0, f64::max);
    if max == 0.0 {
        return None;
    }
    let mut tied: Vec<usize> = unit
        .displacements
        .iter()
        .filter(|(v, d)| mag(*d) >= max - 1e-9 && *v < vertices.len())
        .map(|(v, _)| *v)
        .collect();
    tied.sort_unstable();
    tied.dedup();
    if tied.len() == 1 {
        return Some((tied[0], true));
    }
    let mut c = [0.0; 3];
    for &v in &tied {
        for k in 0..3 {
            c[k] += vertices[v][k] / tied.len() as f64;
        }
    }
    // Distances are compared on a 1e-9 grid, so rounding noise ties go to the lower index.
    let key = |v: usize| ((dist(vertices[v], c) * 1e9).round() as i64, v);
    let mut by: Vec<(i64, usize)> = tied.iter().map(|&v| key(v)).collect();
    by.sort_unstable();
    if (by[0].0 as f64) < 0.5 * by[1].0 as f64 {
        return Some((by[0].1, true));
    }
    let nearest = (0..vertices.len()).min_by_key(|&v| key(v))?;
    Some((nearest, false))
}

/// Feature points from the FAP units: each FAP's point at the vertex its unit moves most,
/// preferring a FAP whose unit moves one vertex most (e.g. 2.2 from FAP 4, not FAP 17); an
/// ambiguous choice is marked estimated. 9.15 (bottom of the nose, for ENS/MNS), which no
/// FAP moves, is placed at the deepest midline vertex between 8.1 and 9.3 (estimated).
pub fn features(model: &CandideModel) -> FeatureMap {
    let mut best: std::collections::BTreeMap<FeaturePoint, (usize, bool)> = Default::default();
    for u in &model.fap_units {
        let (Some(p), Some((v, clear))) =
            (fap_feature_point(u.fap), most_moved(u, &model.vertices))
        else {
            continue;
        };
        match best.get(&p) {
            Some(&(_, true)) => {}
            Some(&(_, false)) if !clear => {}
            _ => {
                best.insert(p, (v, clear));
            }
        }
    }
    let mut map = FeatureMap::new();
    for (p, (v, clear)) in &best {
        map.insert(*p, *v, !clear);
    }
    let y = |p: FeaturePoint| map.vertex(p).map(|v| model.vertices[v][1]);
    if let (Some(lip), Some(tip)) = (y(FeaturePoint::new(8, 1)), y(FeaturePoint::new(9, 3))) {
        let pick = (0..model.vertices.len())
            .filter(|&i| {
                let v = model.vertices[i];
                v[0].abs() < 1e-6 && v[1] > lip && v[1] < tip
            })
            .min_by(|&a, &b| {
                model.vertices[a][2]
                    .total_cmp(&model.vertices[b][2])
                    .then(a.cmp(&b))
            });
        if let Some(v) = pick {
            map.insert(FeaturePoint::new(9, 15), v, true);
        }
    }
    map
}

/// The triangles wound counter-clockwise seen from outside (the file mixes both windings:
/// 148 of its 184 triangles face into the head). "Outside" is away from a point one face
/// depth behind the mask's centre.
pub fn outward(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let n = vertices.len().max(1) as f64;
    let mut c = [0.0; 3];
    for v in vertices {
        for k in 0..3 {
            c[k] += v[k] / n;
        }
    }
    let (zlo, zhi) = vertices
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v[2]), b.max(v[2]))
        });
    c[2] -= (zhi - zlo).max(0.0) + 0.5;
    triangles
        .iter()
        .map(|t| {
            let [a, b, d] = t.map(|i| vertices.get(i as usize).copied().unwrap_or_default());
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let w = [d[0] - a[0], d[1] - a[1], d[2] - a[2]];
            let nrm = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let out: f64 = (0..3)
                .map(|k| nrm[k] * ((a[k] + b[k] + d[k]) / 3.0 - c[k]))
                .sum();
            if out >= 0.0 {
                t.to_vec()
            } else {
                vec![t[0], t[2], t[1]]
            }
        })
        .collect()
}

fn slug(name: &str) -> String {
    let words: Vec<&str> = name.split_whitespace().collect();
    let body = words
        .iter()
        .skip(1) // the AUVn id
        .take_while(|w| !w.starts_with('('))
        .map(|w| w.to_ascii_lowercase())
        .collect::<Vec<_>>()
        .join("_");
    body.replace([',', '.'], "")
}

fn to_flat(n: usize, disp: &[(usize, [f64; 3])], scale: f64) -> Vec<f64> {
    let mut d = vec![0.0; 3 * n];
    for (v, x) in disp {
        if *v < n {
            for k in 0..3 {
                d[3 * v + k] += x[k] * scale;
            }
        }
    }
    d
}

/// CANDIDE-3 in common form (mm): shape units as identity modes (sd [`SHAPE_UNIT_SD`]);
/// action units (split into left/right halves, except jaw drop and lip presser) and the
/// FAP units of FAPs 3-22 and 31-64 scaled by the mean face's FAPU, as expression shapes.
/// The eyeball units (FAPs 23-30, rotations) are not used as shapes. `units` measures the
/// FAPU (CANDIDE defines its animation in FAPU; the FAP layer owns their definition).
pub fn shape_model(dir: &Path, units: &dyn UnitLengths) -> Result<ShapeModel, ImportError> {
    let m = read_model(dir)?;
    let n = m.vertices.len();
    let mean: Vec<f64> = m
        .vertices
        .iter()
        .flatten()
        .map(|x| x * MM_PER_UNIT)
        .collect();
    let features = features(&m);
    let fapu = units
        .measure(&mean, &features)
        .map_err(|e| ImportError::Format {
            path: dir.join(FILE),
            message: format!("FAP units do not give the feature points FAPU needs: {e}"),
        })?;
    let identity = m
        .shape_units
        .iter()
        .map(|u| to_flat(n, &u.displacements, MM_PER_UNIT * SHAPE_UNIT_SD))
        .collect();
    let aus: Vec<Shape> = m
        .action_units
        .iter()
        .map(|u| Shape {
            name: slug(&u.name),
            side: ShapeSide::Centre,
            delta: to_flat(n, &u.displacements, MM_PER_UNIT),
        })
        .collect();
    let split: Vec<String> = aus
        .iter()
        .map(|s| s.name.clone())
        .filter(|s| s != "jaw_drop" && s != "lip_presser")
        .collect();
    let split_refs: Vec<&str> = split.iter().map(String::as_str).collect();
    let mut shapes = split_shapes(aus, &split_refs, &mean, 3.0);
    for u in &m.fap_units {
        let tag = u.fapu.as_deref();
        let Some(scale) = tag.and_then(|t| fapu.iter().find(|(k, _)| *k == t).map(|(_, l)| *l))
        else {
            continue;
        };
        if (23..=30).contains(&u.fap) {
            continue;
        }
        let name = u.name.replace("strecth", "stretch");
        let side = if name.contains("_l_") || name.contains("_lm") {
            ShapeSide::Left
        } else if name.contains("_r_") || name.contains("_rm") {
            ShapeSide::Right
        } else {
            ShapeSide::Centre
        };
        shapes.push(Shape {
            name,
            side,
            delta: to_flat(n, &u.displacements, scale),
        });
    }
    let topology = outward(&m.vertices, &m.triangles);
    let mut model = ShapeModel {
        kind: ModelKind::Candide,
        mean,
        identity,
        shapes,
        recipes: Vec::new(),
        topology,
        features,
    };
    model.add_recipes(recipes::CANDIDE);
    Ok(model)
}
