//! A mesh sequence drawn frame by frame to PNG files.

use std::path::Path;

use nalgebra::Point3;

use super::image::ImageError;
use super::{Framing, View, draw};
use crate::face::{Mesh, MeshSequence, Polygons};

/// Writes one front-view PNG per frame of `seq` (`frame_00000.png`, ...) into `dir` (created
/// when missing), every frame framed like the first (neutral) one, the sequence's head pose
/// applied; the number of files written.
pub fn write_sequence_pngs(
    seq: &MeshSequence,
    topology: &Polygons,
    colours: Option<&[[u8; 3]]>,
    dir: &Path,
) -> Result<usize, ImageError> {
    std::fs::create_dir_all(dir).map_err(|source| ImageError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let neutral = seq.mesh(0, topology.clone());
    let framing = Framing::fit(&[&neutral], View::Front, 360, 440);
    for t in 0..seq.n_frames() {
        let mut mesh: Mesh = seq.mesh(t, topology.clone());
        if let Some(poses) = &seq.head_pose {
            for v in &mut mesh.vertices {
                let p = poses[t].transform_point(&Point3::new(v[0], v[1], v[2]));
                *v = [p.x, p.y, p.z];
            }
        }
        draw(&mesh, &framing, colours).save_png(&dir.join(format!("frame_{t:05}.png")))?;
    }
    Ok(seq.n_frames())
}
