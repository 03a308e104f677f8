//! Geometry helpers of extraction: the head-pose Euler convention and the eyeball parts.

use nalgebra::{Matrix4, Rotation3, Vector3};

use super::quantise;
use crate::face::{FeatureMap, FeaturePoint};
use crate::fap::fapu::AU_RAD as AU;

/// The rotation `Ry(yaw) · Rx(pitch) · Rz(roll)` (radians; MPEG-4 axes).
pub fn rotation_yxz(pitch: f64, yaw: f64, roll: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), yaw)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), pitch)
        * Rotation3::from_axis_angle(&Vector3::z_axis(), roll)
}

/// Decomposes `r = Ry(yaw) · Rx(pitch) · Rz(roll)` into `(pitch, yaw, roll)` in radians,
/// pitch in [-pi/2, pi/2] (at +-pi/2 roll is folded into yaw).
pub fn euler_yxz(r: &Rotation3<f64>) -> (f64, f64, f64) {
    let m = r.matrix();
    let pitch = (-m[(1, 2)]).clamp(-1.0, 1.0).asin();
    if m[(1, 2)].abs() < 1.0 - 1e-12 {
        let yaw = m[(0, 2)].atan2(m[(2, 2)]);
        let roll = m[(1, 0)].atan2(m[(1, 1)]);
        (pitch, yaw, roll)
    } else {
        // Gimbal lock: only yaw +- roll is defined; put it all in yaw.
        let yaw = (-m[(2, 0)]).atan2(m[(0, 0)]);
        (pitch, yaw, 0.0)
    }
}

/// FAPs 48, 49, 50 (head pitch, yaw, roll in AU) of a head rotation.
pub fn head_pose_faps(r: &Rotation3<f64>) -> [i32; 3] {
    let (pitch, yaw, roll) = euler_yxz(r);
    let au = 1.0 / AU;
    [
        quantise(pitch * au),
        quantise(yaw * au),
        quantise(roll * au),
    ]
}

/// The rotation part of a rigid 4x4 transform, re-orthonormalised.
pub fn rotation_of(pose: &Matrix4<f64>) -> Rotation3<f64> {
    let m = pose.fixed_view::<3, 3>(0, 0).into_owned();
    Rotation3::from_matrix_eps(&m, 1e-12, 32, Rotation3::identity())
}

/// The eyeball of each pupil (`[left (3.5), right (3.6)]`) as a mesh part: the connected
/// component of `topology` holding the pupil vertex, when it is a small closed part holding no
/// other feature point (a separate eyeball, not the skin). Returns its vertices and centroid.
pub fn eyeballs(
    neutral: &[f64],
    features: &FeatureMap,
    topology: &crate::face::Polygons,
) -> [Option<(Vec<usize>, [f64; 3])>; 2] {
    let n = neutral.len() / 3;
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut a: usize) -> usize {
        while parent[a] != a {
            parent[a] = parent[parent[a]];
            a = parent[a];
        }
        a
    }
    for poly in topology {
        let Some(&first) = poly.first() else { continue };
        for &b in &poly[1..] {
            let (a, b) = (first as usize, b as usize);
            if a < n && b < n {
                let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                if ra != rb {
                    parent[ra] = rb;
                }
            }
        }
    }
    let roots: Vec<usize> = (0..n).map(|v| root(&mut parent, v)).collect();
    let pupils = [FeaturePoint::new(3, 5), FeaturePoint::new(3, 6)];
    pupils.map(|p| {
        let v = features.vertex(p).filter(|&v| v < n)?;
        let r = roots[v];
        let members: Vec<usize> = (0..n).filter(|&u| roots[u] == r).collect();
        let others = features
            .iter()
            .any(|(q, fv)| q != p && fv.vertex < n && roots[fv.vertex] == r);
        if others || members.len() < 4 || members.len() * 5 > n {
            return None;
        }
        let mut c = [0.0; 3];
        for &u in &members {
            for k in 0..3 {
                c[k] += neutral[3 * u + k];
            }
        }
        let m = members.len() as f64;
        Some((members, c.map(|x| x / m)))
    })
}

/// The eyeball centres for [`ExtractOptions::eye_centres`](super::ExtractOptions::eye_centres) (see [`eyeballs`]).
pub fn eyeball_centres(
    neutral: &[f64],
    features: &FeatureMap,
    topology: &crate::face::Polygons,
) -> [Option<[f64; 3]>; 2] {
    eyeballs(neutral, features, topology).map(|e| e.map(|(_, c)| c))
}
