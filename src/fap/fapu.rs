//! FAP units (FAPU) measured on a neutral face.
//!
//! Each unit is a neutral-face distance X0 divided by 1024 (angles: 1e-5 rad). The distances
//! are axis-aligned differences of feature-point coordinates, as in the MPEG-4 definitions
//! (`../shared/reference/mpeg4-fap.md` §1):
//!
//! | FAPU | X0 |
//! |---|---|
//! | IRISD | 3.1.y − 3.3.y (left eye; the right eye's 3.2.y − 3.4.y when the left is absent; the mean when both exist) |
//! | ES | 3.5.x − 3.6.x (pupil to pupil) |
//! | ENS | 3.5.y − 9.15.y (pupil level to the bottom of the nose) |
//! | MNS | 9.15.y − 2.2.y (bottom of the nose to the inner upper lip) |
//! | MW | 8.3.x − 8.4.x (outer lip corners) |
//!
//! The raw distances ([`FapuDistances`]) are kept so that a FAP stream measured on one face
//! can be replayed on another ([`Fapu::retarget_factor`]).

use std::fmt;

use super::table::FapuKind;
use crate::face::import::UnitLengths;
use crate::face::{FeatureMap, FeaturePoint};

/// Divisor from a neutral distance to its FAPU.
pub const FAPU_STEPS: f64 = 1024.0;

/// The angle unit, radians per AU.
pub const AU_RAD: f64 = 1e-5;

/// The raw neutral-face distances X0, in the mesh's length unit (mm for fapstream meshes).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FapuDistances {
    /// Iris diameter (upper to lower eyelid), IRISD0.
    pub irisd0: f64,
    /// Eye separation, ES0.
    pub es0: f64,
    /// Eye-nose separation, ENS0.
    pub ens0: f64,
    /// Mouth-nose separation, MNS0.
    pub mns0: f64,
    /// Mouth width, MW0.
    pub mw0: f64,
}

/// FAP units of one face.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fapu {
    /// The neutral distances the units derive from.
    pub distances: FapuDistances,
}

/// Why FAPU cannot be measured.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FapuError {
    /// Feature points needed by some FAPU are not in the feature map.
    #[error("cannot measure FAPU: {}", describe_missing(.0))]
    MissingFeaturePoints(Vec<(FapuKind, Vec<FeaturePoint>)>),
    /// A feature point maps to a vertex the neutral mesh does not have.
    #[error(
        "feature point {point} maps to vertex {vertex}, but the neutral mesh has {vertices} vertices"
    )]
    VertexOutOfRange {
        /// The feature point.
        point: FeaturePoint,
        /// Its vertex index.
        vertex: usize,
        /// Number of vertices of the mesh.
        vertices: usize,
    },
    /// The flat coordinate array's length is not a multiple of 3.
    #[error("neutral mesh has {0} coordinates, not a multiple of 3")]
    BadLength(usize),
    /// A measured distance is zero, negative or not finite (wrong axes or a swapped point).
    #[error("{kind} neutral distance is {value} (must be positive): {hint}", kind = .kind.name())]
    NonPositive {
        /// Which FAPU.
        kind: FapuKind,
        /// The measured X0.
        value: f64,
        /// Which points and axis it came from.
        hint: &'static str,
    },
}

fn describe_missing(list: &[(FapuKind, Vec<FeaturePoint>)]) -> String {
    list.iter()
        .map(|(k, pts)| {
            let names: Vec<String> = pts.iter().map(|p| p.to_string()).collect();
            format!("{} needs {}", k.name(), names.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

const fn fp(g: u8, i: u8) -> FeaturePoint {
    FeaturePoint::new(g, i)
}

/// Coordinates of feature points on a flat neutral mesh.
struct Points<'a> {
    neutral: &'a [f64],
    features: &'a FeatureMap,
}

impl Points<'_> {
    /// The coordinate `axis` of `point`: Ok(None) when unmapped.
    fn coord(&self, point: FeaturePoint, axis: usize) -> Result<Option<f64>, FapuError> {
        let Some(v) = self.features.vertex(point) else {
            return Ok(None);
        };
        let vertices = self.neutral.len() / 3;
        if v >= vertices {
            return Err(FapuError::VertexOutOfRange {
                point,
                vertex: v,
                vertices,
            });
        }
        Ok(Some(self.neutral[3 * v + axis]))
    }

    /// `a[axis] - b[axis]`, or the list of missing points.
    fn diff(
        &self,
        a: FeaturePoint,
        b: FeaturePoint,
        axis: usize,
    ) -> Result<Result<f64, Vec<FeaturePoint>>, FapuError> {
        let (ca, cb) = (self.coord(a, axis)?, self.coord(b, axis)?);
        Ok(match (ca, cb) {
            (Some(x), Some(y)) => Ok(x - y),
            _ => Err([(a, ca), (b, cb)]
                .into_iter()
                .filter(|(_, c)| c.is_none())
                .map(|(p, _)| p)
                .collect()),
        })
    }
}

fn positive(kind: FapuKind, value: f64, hint: &'static str) -> Result<f64, FapuError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(FapuError::NonPositive { kind, value, hint })
    }
}

impl FapuDistances {
    /// Measures the five distances on a neutral mesh (flat x,y,z per vertex) with its
    /// feature-point map. Every missing feature point is named in the error.
    pub fn measure(neutral: &[f64], features: &FeatureMap) -> Result<Self, FapuError> {
        if !neutral.len().is_multiple_of(3) {
            return Err(FapuError::BadLength(neutral.len()));
        }
        let pts = Points { neutral, features };
        let mut missing = Vec::new();
        let (x, y) = (0, 1);

        let left = pts.diff(fp(3, 1), fp(3, 3), y)?;
        let right = pts.diff(fp(3, 2), fp(3, 4), y)?;
        let irisd = match (left, right) {
            (Ok(l), Ok(r)) => Some(0.5 * (l + r)),
            (Ok(l), Err(_)) => Some(l),
            (Err(_), Ok(r)) => Some(r),
            (Err(mut a), Err(b)) => {
                a.extend(b);
                missing.push((FapuKind::Irisd, a));
                None
            }
        };
        let mut take = |kind, r: Result<f64, Vec<FeaturePoint>>| match r {
            Ok(v) => Some(v),
            Err(m) => {
                missing.push((kind, m));
                None
            }
        };
        let es = take(FapuKind::Es, pts.diff(fp(3, 5), fp(3, 6), x)?);
        let ens = take(FapuKind::Ens, pts.diff(fp(3, 5), fp(9, 15), y)?);
        let mns = take(FapuKind::Mns, pts.diff(fp(9, 15), fp(2, 2), y)?);
        let mw = take(FapuKind::Mw, pts.diff(fp(8, 3), fp(8, 4), x)?);
        match (irisd, es, ens, mns, mw) {
            (Some(irisd), Some(es), Some(ens), Some(mns), Some(mw)) => Ok(FapuDistances {
                irisd0: positive(FapuKind::Irisd, irisd, "3.1.y - 3.3.y")?,
                es0: positive(FapuKind::Es, es, "3.5.x - 3.6.x")?,
                ens0: positive(FapuKind::Ens, ens, "3.5.y - 9.15.y")?,
                mns0: positive(FapuKind::Mns, mns, "9.15.y - 2.2.y")?,
                mw0: positive(FapuKind::Mw, mw, "8.3.x - 8.4.x")?,
            }),
            _ => Err(FapuError::MissingFeaturePoints(missing)),
        }
    }

    /// The distance X0 behind `kind` (`None` for AU and the high-level FAPs).
    pub fn get(&self, kind: FapuKind) -> Option<f64> {
        match kind {
            FapuKind::Irisd => Some(self.irisd0),
            FapuKind::Es => Some(self.es0),
            FapuKind::Ens => Some(self.ens0),
            FapuKind::Mns => Some(self.mns0),
            FapuKind::Mw => Some(self.mw0),
            FapuKind::Au | FapuKind::HighLevel => None,
        }
    }
}

/// The FAPU of a neutral face for the face importers ([`UnitLengths`]): CANDIDE's FAP
/// units are scaled by the lengths [`Fapu::unit`] gives.
#[derive(Clone, Copy, Debug, Default)]
pub struct FapuLengths;

impl UnitLengths for FapuLengths {
    fn measure(
        &self,
        neutral: &[f64],
        features: &FeatureMap,
    ) -> Result<Vec<(&'static str, f64)>, Box<dyn std::error::Error + Send + Sync>> {
        let fapu = Fapu::from_neutral(neutral, features)?;
        Ok(FapuKind::UNITS.map(|k| (k.name(), fapu.unit(k))).to_vec())
    }
}

impl Fapu {
    /// Measures FAPU on a neutral mesh (flat x,y,z per vertex, mm) and its feature-point map.
    pub fn from_neutral(neutral: &[f64], features: &FeatureMap) -> Result<Fapu, FapuError> {
        FapuDistances::measure(neutral, features).map(Fapu::from_distances)
    }

    /// FAPU from known neutral distances (e.g. stored with a model or read from an Xface
    /// `.fdp` `<fapu>` element).
    pub fn from_distances(d: FapuDistances) -> Fapu {
        Fapu { distances: d }
    }

    /// Length (mesh units) per FAP unit of `kind`; radians per unit for [`FapuKind::Au`];
    /// 1 for [`FapuKind::HighLevel`] (those values are field counts, not lengths).
    pub fn unit(&self, kind: FapuKind) -> f64 {
        match self.distances.get(kind) {
            Some(x0) => x0 / FAPU_STEPS,
            None if kind == FapuKind::Au => AU_RAD,
            None => 1.0,
        }
    }

    /// The factor that turns a value in *this* face's FAPU into the value that gives the same
    /// absolute displacement on `target` (`value_on_target = value × factor`). FAP values
    /// are relative to the face, so players need no factor; this is for targets that must
    /// reproduce the measured millimetres (a robot calibrated in mm). 1 for AU and FAPs 1-2.
    pub fn retarget_factor(&self, target: &Fapu, kind: FapuKind) -> f64 {
        match (self.distances.get(kind), target.distances.get(kind)) {
            (Some(a), Some(b)) if b > 0.0 => a / b,
            _ => 1.0,
        }
    }
}

/// Reads the `<fapu ENS0=".." ES0=".." IRISD0=".." MNS0=".." MW0=".."/>` element of an Xface
/// `.fdp` file (model units, not divided by 1024). `None` when the element or an attribute
/// is missing or not a positive number.
pub fn xface_fdp_fapu(fdp_text: &str) -> Option<FapuDistances> {
    let start = fdp_text.find("<fapu")?;
    let end = start + fdp_text[start..].find('>')?;
    let elem = &fdp_text[start..end];
    let attr = |name: &str| -> Option<f64> {
        let key = format!("{name}=\"");
        let i = elem.find(&key)? + key.len();
        let j = i + elem[i..].find('"')?;
        elem[i..j]
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
    };
    Some(FapuDistances {
        irisd0: attr("IRISD0")?,
        es0: attr("ES0")?,
        ens0: attr("ENS0")?,
        mns0: attr("MNS0")?,
        mw0: attr("MW0")?,
    })
}

impl fmt::Display for FapuDistances {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "IRISD0 {:.3}, ES0 {:.3}, ENS0 {:.3}, MNS0 {:.3}, MW0 {:.3}",
            self.irisd0, self.es0, self.ens0, self.mns0, self.mw0
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A toy face: each point on its own vertex, coordinates chosen by hand.
    fn toy() -> (Vec<f64>, FeatureMap) {
        let pts: [(FeaturePoint, [f64; 3]); 10] = [
            (fp(3, 1), [32.0, 41.0, 0.0]),
            (fp(3, 3), [32.0, 29.0, 0.0]),
            (fp(3, 2), [-32.0, 41.0, 0.0]),
            (fp(3, 4), [-32.0, 29.0, 0.0]),
            (fp(3, 5), [32.0, 35.0, 5.0]),
            (fp(3, 6), [-32.0, 35.0, 5.0]),
            (fp(9, 15), [0.0, -10.0, 20.0]),
            (fp(2, 2), [0.0, -25.0, 10.0]),
            (fp(8, 3), [25.0, -30.0, 5.0]),
            (fp(8, 4), [-25.0, -30.0, 5.0]),
        ];
        let mut map = FeatureMap::new();
        let mut flat = Vec::new();
        for (i, (p, c)) in pts.iter().enumerate() {
            map.insert(*p, i, false);
            flat.extend_from_slice(c);
        }
        (flat, map)
    }

    #[test]
    fn measures_axis_aligned_distances() {
        let (flat, map) = toy();
        let f = Fapu::from_neutral(&flat, &map).unwrap();
        assert_eq!(f.distances.irisd0, 12.0);
        assert_eq!(f.distances.es0, 64.0);
        assert_eq!(f.distances.ens0, 45.0);
        assert_eq!(f.distances.mns0, 15.0);
        assert_eq!(f.distances.mw0, 50.0);
        assert_eq!(f.unit(FapuKind::Mw), 50.0 / 1024.0);
        assert_eq!(f.unit(FapuKind::Au), 1e-5);
    }

    #[test]
    fn names_every_missing_point() {
        let (flat, full) = toy();
        let mut map = FeatureMap::new();
        for (p, v) in full.iter() {
            if p != fp(9, 15) && p != fp(8, 4) {
                map.insert(p, v.vertex, false);
            }
        }
        let err = Fapu::from_neutral(&flat, &map).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("ENS needs 9.15"), "{text}");
        assert!(text.contains("MNS needs 9.15"), "{text}");
        assert!(text.contains("MW needs 8.4"), "{text}");
        assert!(!text.contains("IRISD"), "{text}");
    }

    #[test]
    fn reads_xface_fdp_fapu() {
        let d =
            xface_fdp_fapu(r#"<head><fapu ENS0="51" ES0="69" IRISD0="16" MNS0="30" MW0="50"/>"#)
                .unwrap();
        assert_eq!(
            (d.ens0, d.es0, d.irisd0, d.mns0, d.mw0),
            (51.0, 69.0, 16.0, 30.0, 50.0)
        );
        assert!(xface_fdp_fapu(r#"<fapu ENS0="51" ES0="69"/>"#).is_none());
    }

    #[test]
    fn rejects_swapped_points_and_bad_vertices() {
        let (mut flat, map) = toy();
        flat[3 * 8] = -25.0; // 8.3 moved to the right of 8.4: MW0 = 0
        assert!(matches!(
            Fapu::from_neutral(&flat, &map),
            Err(FapuError::NonPositive {
                kind: FapuKind::Mw,
                ..
            })
        ));
        let mut bad = map.clone();
        bad.insert(fp(2, 2), 99, false);
        assert!(matches!(
            Fapu::from_neutral(&flat, &bad),
            Err(FapuError::VertexOutOfRange { vertex: 99, .. })
        ));
        assert!(matches!(
            Fapu::from_neutral(&flat[..4], &map),
            Err(FapuError::BadLength(4))
        ));
    }
}
