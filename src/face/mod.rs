//! Dense face data: meshes in one-to-one vertex correspondence, sequences of them, and
//! datasets of people x expressions.
//!
//! This is the bottom layer: `model`, `fap` and `render` build on it. Coordinates are in
//! millimetres, face-centred (head motion removed; it travels separately as a rigid pose per
//! frame), with +x towards the face's own left, +y up and +z out of the face (MPEG-4's axes).

pub mod builtin;
mod dataset;
mod features;
pub mod import;
mod manifest;
mod mesh;
pub mod npy;
pub mod obj;
mod random;
pub mod select;

pub use dataset::{Dataset, Sequence, Units};
pub use features::{FeatureMap, FeaturePoint, FeatureVertex};
pub use manifest::{DatasetError, FORMAT, FrameStorage, MANIFEST, MIN_FRAMES, SaveOptions};
pub use mesh::{Mesh, MeshSequence, Polygons, SequenceError};
