//! MPEG-4 feature points (FDP points such as 8.3, the left outer lip corner) and the map
//! from feature points to mesh vertices.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

/// An MPEG-4 feature point `group.index`, e.g. 8.3. Groups 2..=11 are defined by MPEG-4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct FeaturePoint {
    /// Group, 2..=11.
    pub group: u8,
    /// Index within the group, from 1.
    pub index: u8,
}

impl FeaturePoint {
    /// The feature point `group.index`.
    pub const fn new(group: u8, index: u8) -> Self {
        FeaturePoint { group, index }
    }
}

impl fmt::Display for FeaturePoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{}", self.group, self.index)
    }
}

/// Why a string is not a feature point name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a feature point (expected GROUP.INDEX such as 8.3)")]
pub struct FeaturePointParseError(pub String);

impl FromStr for FeaturePoint {
    type Err = FeaturePointParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || FeaturePointParseError(s.to_string());
        let (g, i) = s.trim().split_once('.').ok_or_else(err)?;
        let group: u8 = g.parse().map_err(|_| err())?;
        let index: u8 = i.parse().map_err(|_| err())?;
        if !(2..=11).contains(&group) || index == 0 {
            return Err(err());
        }
        Ok(FeaturePoint { group, index })
    }
}

/// Where a feature point sits on a mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureVertex {
    /// The vertex index.
    pub vertex: usize,
    /// True when the point was placed geometrically (no landmark gave it), so it is an
    /// estimate.
    pub estimated: bool,
}

/// Feature point -> vertex index, for one mesh topology.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeatureMap {
    points: BTreeMap<FeaturePoint, FeatureVertex>,
}

impl FeatureMap {
    /// An empty map.
    pub fn new() -> Self {
        Self::default()
    }

    /// Maps `point` to `vertex`; `estimated` marks a geometrically placed point.
    pub fn insert(&mut self, point: FeaturePoint, vertex: usize, estimated: bool) {
        self.points
            .insert(point, FeatureVertex { vertex, estimated });
    }

    /// The vertex of `point`, if mapped.
    pub fn vertex(&self, point: FeaturePoint) -> Option<usize> {
        self.points.get(&point).map(|v| v.vertex)
    }

    /// The full entry of `point`, if mapped.
    pub fn get(&self, point: FeaturePoint) -> Option<FeatureVertex> {
        self.points.get(&point).copied()
    }

    /// Every mapped point, in feature-point order.
    pub fn iter(&self) -> impl Iterator<Item = (FeaturePoint, FeatureVertex)> + '_ {
        self.points.iter().map(|(p, v)| (*p, *v))
    }

    /// Number of mapped points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is mapped.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The largest vertex index used, for checking against a mesh.
    pub fn max_vertex(&self) -> Option<usize> {
        self.points.values().map(|v| v.vertex).max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_print() {
        let p: FeaturePoint = "8.3".parse().unwrap();
        assert_eq!(p, FeaturePoint::new(8, 3));
        assert_eq!(p.to_string(), "8.3");
        assert!("1.1".parse::<FeaturePoint>().is_err());
        assert!("8".parse::<FeaturePoint>().is_err());
        assert!("8.x".parse::<FeaturePoint>().is_err());
    }
}
