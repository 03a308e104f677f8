//! A mesh (vertex positions plus optional polygons) and a sequence of frames sharing one
//! topology.

use nalgebra::{Matrix4, Point3};

/// Polygons of a mesh, each a list of vertex indices (triangles, quads or larger).
pub type Polygons = Vec<Vec<u32>>;

/// One face mesh: vertex positions in mm and, optionally, its polygons.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions, `[x, y, z]` in mm.
    pub vertices: Vec<[f64; 3]>,
    /// Polygons indexing `vertices`; empty when the mesh is a bare point set.
    pub polygons: Polygons,
}

impl Mesh {
    /// A mesh from vertices and polygons.
    pub fn new(vertices: Vec<[f64; 3]>, polygons: Polygons) -> Self {
        Mesh { vertices, polygons }
    }

    /// A mesh from a flat vertex-major slice `(x1, y1, z1, x2, ...)`.
    pub fn from_flat(flat: &[f64], polygons: Polygons) -> Self {
        Mesh {
            vertices: flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            polygons,
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.vertices.len()
    }

    /// Whether the mesh has no vertices.
    pub fn is_empty(&self) -> bool {
        self.vertices.is_empty()
    }

    /// Vertex `i` as an nalgebra point.
    pub fn point(&self, i: usize) -> Point3<f64> {
        let [x, y, z] = self.vertices[i];
        Point3::new(x, y, z)
    }

    /// The vertex positions flattened vertex-major.
    pub fn to_flat(&self) -> Vec<f64> {
        self.vertices.iter().flatten().copied().collect()
    }
}

/// T frames of the same N vertices (frame 0 neutral), each stored flat and vertex-major
/// `(x1, y1, z1, x2, ...)`, plus an optional rigid head pose per frame (face -> world).
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSequence {
    n_vertices: usize,
    frames: Vec<Vec<f64>>,
    /// Rigid head pose of each frame (face -> world), when the capture has head motion.
    pub head_pose: Option<Vec<Matrix4<f64>>>,
}

/// Why frames could not form a [`MeshSequence`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SequenceError {
    /// A frame's length is not 3 x the vertex count.
    #[error("frame {frame} has {len} values, expected {expected} (3 x {n_vertices} vertices)")]
    FrameLength {
        /// Index of the offending frame.
        frame: usize,
        /// Its length.
        len: usize,
        /// 3 x `n_vertices`.
        expected: usize,
        /// The sequence's vertex count.
        n_vertices: usize,
    },
    /// The head pose list's length differs from the frame count.
    #[error("{poses} head poses for {frames} frames")]
    PoseCount {
        /// Number of poses given.
        poses: usize,
        /// Number of frames.
        frames: usize,
    },
}

impl MeshSequence {
    /// A sequence from flat frames of `n_vertices` vertices each.
    pub fn new(n_vertices: usize, frames: Vec<Vec<f64>>) -> Result<Self, SequenceError> {
        for (t, f) in frames.iter().enumerate() {
            if f.len() != 3 * n_vertices {
                return Err(SequenceError::FrameLength {
                    frame: t,
                    len: f.len(),
                    expected: 3 * n_vertices,
                    n_vertices,
                });
            }
        }
        Ok(MeshSequence {
            n_vertices,
            frames,
            head_pose: None,
        })
    }

    /// Attaches one rigid head pose per frame.
    pub fn with_head_pose(mut self, poses: Vec<Matrix4<f64>>) -> Result<Self, SequenceError> {
        if poses.len() != self.frames.len() {
            return Err(SequenceError::PoseCount {
                poses: poses.len(),
                frames: self.frames.len(),
            });
        }
        self.head_pose = Some(poses);
        Ok(self)
    }

    /// Number of vertices per frame.
    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    /// Number of frames T.
    pub fn n_frames(&self) -> usize {
        self.frames.len()
    }

    /// Frame `t`, flat vertex-major.
    pub fn frame(&self, t: usize) -> &[f64] {
        &self.frames[t]
    }

    /// Every frame, flat vertex-major.
    pub fn frames(&self) -> &[Vec<f64>] {
        &self.frames
    }

    /// Vertex `i` of frame `t`.
    pub fn vertex(&self, t: usize, i: usize) -> [f64; 3] {
        let f = &self.frames[t];
        [f[3 * i], f[3 * i + 1], f[3 * i + 2]]
    }

    /// Frame `t` as a [`Mesh`] with the given polygons.
    pub fn mesh(&self, t: usize, polygons: Polygons) -> Mesh {
        Mesh::from_flat(&self.frames[t], polygons)
    }

    /// Frame 0, the neutral face.
    pub fn neutral(&self) -> &[f64] {
        &self.frames[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_checks_lengths() {
        assert!(MeshSequence::new(2, vec![vec![0.0; 6], vec![0.0; 5]]).is_err());
        let s = MeshSequence::new(2, vec![vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]]).unwrap();
        assert_eq!(s.vertex(0, 1), [3.0, 4.0, 5.0]);
        assert!(s.clone().with_head_pose(vec![]).is_err());
        assert_eq!(s.mesh(0, vec![]).to_flat(), s.frame(0));
    }
}
