//! [`ViewFace`]: the mesh the page draws and the FAP layer's deformation that moves it, and
//! the binary vertex frame pushed to the page for each stream frame shown.
//!
//! The frame (little endian): the magic `FSV1`, the tick (u32, wrapping), the vertex count N
//! (u32), the FAP count 68 (u32); then 68 FAP values (i32, [`ABSENT`] where the frame's mask
//! does not set the FAP; FAPs 1 and 2 are their viseme and expression numbers); then 3N f32
//! vertex coordinates in mm.

use std::path::Path;

use serde::Serialize;

use super::error::ViewError;
use crate::face::{FeatureMap, Polygons, builtin, obj};
use crate::fap::{DeformOptions, FapDeformer, FapValues};
use crate::model::{FaceModel, Style};
use crate::protocol::FAP_COUNT;

/// The first four bytes of every vertex frame.
pub const FRAME_MAGIC: &[u8; 4] = b"FSV1";
/// A FAP value the frame does not set.
pub const ABSENT: i32 = i32::MIN;
/// Bytes before the vertex coordinates of a frame.
pub const FRAME_HEADER: usize = 16 + 4 * FAP_COUNT;

/// A face the view draws: its neutral mesh, triangles, colours, feature points and the
/// deformation from FAPs to vertex positions.
pub struct ViewFace {
    deformer: FapDeformer,
    triangles: Vec<u32>,
    colours: Vec<[u8; 3]>,
    features: FeatureMap,
    /// Where the face came from (for the page's title line).
    source: String,
}

impl std::fmt::Debug for ViewFace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewFace")
            .field("source", &self.source)
            .field("vertices", &self.deformer.n_vertices())
            .finish()
    }
}

/// What the page loads once (`/mesh.json`): everything of the face that does not move.
#[derive(Serialize)]
pub struct MeshInfo<'a> {
    /// Where the face came from.
    pub source: &'a str,
    /// Vertex count.
    pub vertices: usize,
    /// Triangle corners, three vertex indices per triangle.
    pub triangles: &'a [u32],
    /// sRGB colour per vertex, three bytes each.
    pub colours: Vec<u8>,
    /// The neutral face, 3N mm.
    pub neutral: Vec<f32>,
    /// The MPEG-4 feature points: name (`8.3`) and vertex.
    pub features: Vec<(String, usize)>,
}

impl ViewFace {
    /// The built-in face (person 0's neutral face), with its colours.
    pub fn builtin() -> Result<ViewFace, ViewError> {
        let mesh = builtin::neutral(0);
        let colours = builtin::vertex_colours();
        Self::new(
            &mesh.to_flat(),
            &mesh.polygons,
            builtin::features(),
            colours,
            "the built-in face".to_string(),
        )
    }

    /// The model's mean face (equal weights over its people, gamma 1, no motion), with the
    /// model's topology and feature points, in skin colour.
    pub fn from_model(model: &FaceModel, source: String) -> Result<ViewFace, ViewError> {
        let p = model.people().len();
        let style = Style::mean(p);
        let neutral = model.geometry(&style.alpha, style.gamma);
        let colours = vec![builtin::SKIN; model.n_vertices()];
        Self::new(
            &neutral,
            model.topology(),
            model.features().clone(),
            colours,
            source,
        )
    }

    /// A mesh from an OBJ file with the built-in face's vertex order (a face exported by
    /// `fapstream dataset` or `synth`): the built-in face's feature points locate its FAPU.
    pub fn from_obj(path: &Path) -> Result<ViewFace, ViewError> {
        let mesh = obj::read_obj(path).map_err(|e| ViewError::Mesh {
            path: path.display().to_string(),
            reason: crate::error_text::chain(&e),
        })?;
        let expected = builtin::neutral(0).len();
        if mesh.len() != expected {
            return Err(ViewError::Mesh {
                path: path.display().to_string(),
                reason: format!(
                    "{} vertices, but the feature points are known only for the built-in face's {expected}-vertex layout",
                    mesh.len()
                ),
            });
        }
        let colours = vec![builtin::SKIN; mesh.len()];
        Self::new(
            &mesh.to_flat(),
            &mesh.polygons,
            builtin::features(),
            colours,
            path.display().to_string(),
        )
    }

    /// A face from its neutral frame (flat 3N mm), polygons, feature points and colours.
    pub fn new(
        neutral: &[f64],
        polygons: &Polygons,
        features: FeatureMap,
        colours: Vec<[u8; 3]>,
        source: String,
    ) -> Result<ViewFace, ViewError> {
        let n = neutral.len() / 3;
        let opts = DeformOptions {
            bake_head_pose: true,
            ..DeformOptions::default()
        };
        let deformer = FapDeformer::new(neutral, &features, Some(polygons), opts)
            .map_err(|e| ViewError::Deformation(crate::error_text::chain(&e)))?;
        let mut triangles = Vec::with_capacity(polygons.len() * 3);
        for poly in polygons {
            if poly.iter().any(|&v| v as usize >= n) {
                return Err(ViewError::Deformation(format!(
                    "a polygon names vertex {} of {n}",
                    poly.iter().max().copied().unwrap_or(0)
                )));
            }
            for k in 1..poly.len().saturating_sub(1) {
                triangles.extend_from_slice(&[poly[0], poly[k], poly[k + 1]]);
            }
        }
        let mut colours = colours;
        colours.resize(n, builtin::SKIN);
        Ok(ViewFace {
            deformer,
            triangles,
            colours,
            features,
            source,
        })
    }

    /// Vertex count.
    pub fn n_vertices(&self) -> usize {
        self.deformer.n_vertices()
    }

    /// Bytes of one vertex frame.
    pub fn frame_len(&self) -> usize {
        FRAME_HEADER + 12 * self.n_vertices()
    }

    /// The face's fixed parts for the page.
    pub fn info(&self) -> MeshInfo<'_> {
        MeshInfo {
            source: &self.source,
            vertices: self.n_vertices(),
            triangles: &self.triangles,
            colours: self.colours.iter().flatten().copied().collect(),
            neutral: self.deformer.neutral().iter().map(|&x| x as f32).collect(),
            features: self
                .features
                .iter()
                .map(|(p, v)| (p.to_string(), v.vertex))
                .collect(),
        }
    }

    /// Writes the vertex frame of `values` at `tick` into `out` (cleared first); `scratch`
    /// holds the deformed face between calls (no allocation once both have grown).
    pub fn write_frame(
        &self,
        values: &FapValues,
        tick: u64,
        scratch: &mut Vec<f64>,
        out: &mut Vec<u8>,
    ) {
        scratch.resize(self.deformer.neutral().len(), 0.0);
        // The lengths match by construction: deform_into cannot fail here.
        let _ = self.deformer.deform_into(values, scratch);
        out.clear();
        out.reserve(self.frame_len());
        out.extend_from_slice(FRAME_MAGIC);
        out.extend_from_slice(&(tick as u32).to_le_bytes());
        out.extend_from_slice(&(self.n_vertices() as u32).to_le_bytes());
        out.extend_from_slice(&(FAP_COUNT as u32).to_le_bytes());
        for fap in 1..=FAP_COUNT {
            let v = values.get(fap).unwrap_or(ABSENT);
            out.extend_from_slice(&v.to_le_bytes());
        }
        for &x in scratch.iter() {
            out.extend_from_slice(&(x as f32).to_le_bytes());
        }
    }
}
