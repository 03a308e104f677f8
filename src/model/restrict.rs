//! [`FaceModel::restrict_to_vertices`]: the model over a vertex subset, for synthesis at
//! those vertices only (e.g. the feature points a FAP stream reads).

use std::sync::OnceLock;

use super::bilinear::{GeometryBasis, MotionBasis};
use super::{ColumnMajor, FaceModel, ModelError};
use crate::face::FeatureMap;

/// The rows `rows(block, coordinate)` of the 3N-row blocks of `m`, column by column.
fn pick_rows(m: &ColumnMajor, blocks: usize, n: usize, vertices: &[usize]) -> ColumnMajor {
    let (d, d_new) = (3 * n, 3 * vertices.len());
    let mut data = Vec::with_capacity(blocks * d_new * m.ncols());
    for j in 0..m.ncols() {
        let col = m.col(j);
        for b in 0..blocks {
            for &v in vertices {
                data.extend_from_slice(&col[b * d + 3 * v..b * d + 3 * v + 3]);
            }
        }
    }
    ColumnMajor::new(data, blocks * d_new, m.ncols()).expect("rows x cols entries")
}

impl FaceModel {
    /// The model over only `vertices` (vertex i of the result is `vertices[i]` of this one),
    /// for synthesis at those vertices only: `restricted.prepare(e, style, None)` gives the
    /// same frames as `self.prepare(e, style, Some(vertices))`, and geometry and synthesis
    /// give those rows of this model's. Feature points are renumbered and those at other
    /// vertices dropped; the topology is empty; styles, GRBF, angles and FAPU distances are
    /// kept. Streaming keeps this instead of the full model to save memory.
    ///
    /// Errors if a vertex is out of range or listed twice.
    pub fn restrict_to_vertices(&self, vertices: &[usize]) -> Result<FaceModel, ModelError> {
        let n = self.n_vertices;
        let mut new_index = vec![None; n];
        for (i, &v) in vertices.iter().enumerate() {
            let slot = new_index.get_mut(v).ok_or_else(|| {
                ModelError::Input(format!("vertex {v} out of range ({n} vertices)"))
            })?;
            if slot.is_some() {
                return Err(ModelError::Input(format!("vertex {v} listed twice")));
            }
            *slot = Some(i);
        }
        let mut features = FeatureMap::new();
        for (p, fv) in self.features.iter() {
            if let Some(Some(i)) = new_index.get(fv.vertex) {
                features.insert(p, *i, fv.estimated);
            }
        }
        let geometry = GeometryBasis {
            d: pick_rows(&self.geometry.d, 1, n, vertices),
            styles: self.geometry.styles.clone(),
            mean: self.geometry.mean.clone(),
        };
        let motion = self
            .motion
            .iter()
            .map(|mb| MotionBasis {
                e: pick_rows(&mb.e, mb.dim, n, vertices),
                styles: mb.styles.clone(),
                mean: mb.mean.clone(),
                dim: mb.dim,
            })
            .collect::<Vec<_>>();
        Ok(FaceModel {
            config: self.config.clone(),
            grbf: self.grbf.clone(),
            people: self.people.clone(),
            expressions: self.expressions.clone(),
            n_vertices: vertices.len(),
            fps: self.fps,
            features,
            topology: Vec::new(),
            thetas: self.thetas.clone(),
            geometry,
            basis_gram: motion.iter().map(|_| OnceLock::new()).collect(),
            motion,
            fapu: self.fapu,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::face::FeaturePoint;
    use crate::model::fitter::tests::small_dataset;
    use crate::model::{FitConfig, Style};

    /// Frames of the restricted model equal the full model's at the same vertices, bit for
    /// bit (both compute each row's dot products in the same order), for several
    /// expressions, styles and phases.
    #[test]
    fn restricted_frames_equal_full_frames_at_the_subset() {
        let mut data = small_dataset(3);
        data.features.insert(FeaturePoint::new(2, 1), 7, false);
        data.features.insert(FeaturePoint::new(3, 5), 30, true);
        data.features.insert(FeaturePoint::new(9, 3), 2, false);
        let full = FaceModel::fit(&data, &FitConfig::default()).unwrap();
        let vertices = [30, 7, 12, 39, 0];
        let restricted = full.restrict_to_vertices(&vertices).unwrap();
        assert_eq!(restricted.n_vertices(), 5);
        assert_eq!(
            restricted.features().vertex(FeaturePoint::new(2, 1)),
            Some(1)
        );
        assert_eq!(
            restricted.features().vertex(FeaturePoint::new(3, 5)),
            Some(0)
        );
        assert!(
            restricted
                .features()
                .get(FeaturePoint::new(3, 5))
                .unwrap()
                .estimated
        );
        assert_eq!(restricted.features().vertex(FeaturePoint::new(9, 3)), None);
        let mut styled = Style::person(3, 1);
        styled.alpha = vec![0.2, 0.5, 0.3];
        styled.gamma = 1.4;
        styled.tau = 0.7;
        styled.head_pose = Some(nalgebra::Isometry3::new(
            nalgebra::Vector3::new(1.0, -2.0, 3.0),
            nalgebra::Vector3::new(0.1, 0.2, -0.05),
        ));
        for style in [Style::mean(3), styled] {
            for e in 0..2 {
                let a = restricted.prepare(e, &style, None);
                let b = full.prepare(e, &style, Some(&vertices));
                assert_eq!(a.len(), 15);
                for theta in [0.0, 0.8, 2.5, 5.9] {
                    let (mut fa, mut fb) = (vec![0.0f32; 15], vec![0.0f32; 15]);
                    a.frame(theta, &mut fa);
                    b.frame(theta, &mut fb);
                    assert_eq!(fa, fb, "expression {e}, theta {theta}");
                }
            }
            let g = restricted.geometry(&style.alpha, style.gamma);
            let gf = full.geometry(&style.alpha, style.gamma);
            let picked: Vec<f64> = vertices
                .iter()
                .flat_map(|&v| gf[3 * v..3 * v + 3].to_vec())
                .collect();
            assert_eq!(g, picked);
        }
    }

    #[test]
    fn bad_or_repeated_vertices_are_errors() {
        let full = FaceModel::fit(&small_dataset(2), &FitConfig::default()).unwrap();
        let err = full.restrict_to_vertices(&[1, 40]).unwrap_err();
        assert!(err.to_string().contains("vertex 40 out of range"), "{err}");
        let err = full.restrict_to_vertices(&[3, 3]).unwrap_err();
        assert!(err.to_string().contains("listed twice"), "{err}");
    }
}
