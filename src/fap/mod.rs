//! MPEG-4 facial animation parameters: the 68-FAP table, FAPU, extraction, deformation and
//! FAP files.
//!
//! - [`FAPS`]: the 68 FAPs as data (unit, direction, group, feature point, quantiser).
//! - [`FDP_POINTS`]: the feature points of FDP groups 2..=11 with short descriptions.
//! - [`Fapu`]: FAP units measured on a neutral face ([`FapuDistances`]).
//! - [`text`]: `.fap` files: tolerant reader, strict mode, writer profiles, recorder.
//! - [`fba`]: the binary MPEG-4 FBA bitstream (`.fba`) encoder and decoder.
//! - [`animate`]: a FAP sequence driving a face, as a mesh sequence and a dataset.
//! - [`info`]: a `.fap` or `.fba` file read by its extension, and the FAPs it uses.
//! - [`sequence`]: a dataset's captured frames as FAPs, and FAP 2 added to a sequence.
//! - [`FapExtractor`]: FAP values from face vertices; [`FapDeformer`]: the inverse.

pub mod animate;
mod deform;
pub mod dialect;
mod extract;
mod fapu;
pub mod fba;
mod fdp;
pub mod info;
pub mod masked;
pub mod sequence;
mod table;
pub mod text;

pub use deform::{DeformError, DeformOptions, FapDeformer, Side, complete};
pub use extract::{
    ExtractError, ExtractOptions, EyeMode, FapExtractor, LipReference, euler_yxz, eyeball_centres,
    eyeballs, head_pose_faps, quantise, rotation_of, rotation_yxz,
};
pub use fapstream_protocol::{Expression, FapMask, FapValues, Viseme};
pub use fapu::{AU_RAD, FAPU_STEPS, Fapu, FapuDistances, FapuError, FapuLengths, xface_fdp_fapu};
pub use fdp::{FDP_POINTS, FdpPoint, GROUP_SIZES, describe as describe_point, is_defined};
pub use table::{
    Axis, FAPS, FapInfo, FapuKind, GROUP_BOUNDS, MotionKind, by_name, fap, group_members,
    number_by_name,
};
