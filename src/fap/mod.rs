//! MPEG-4 facial animation parameters: the 68-FAP table, FAPU, extraction, deformation and
//! FAP files.
//!
//! - [`table`]: the 68 FAPs as data (unit, direction, group, feature point, quantiser).
//! - [`fdp`]: the feature points of FDP groups 2..=11 with short descriptions.
//! - [`fapu`]: FAP units measured on a neutral face.
//! - [`text`]: `.fap` files: tolerant reader, strict mode, writer profiles, recorder.
//! - [`fba`]: the binary MPEG-4 FBA bitstream (`.fba`) encoder and decoder.
//! - [`extract`]: FAP values from face vertices; [`deform`]: the inverse.

pub mod deform;
pub mod extract;
pub mod fapu;
pub mod fba;
pub mod fdp;
pub mod table;
pub mod text;

pub use fapstream_protocol::{Expression, FapMask, FapValues, Viseme};
pub use fapu::{Fapu, FapuDistances, FapuError};
pub use table::{Axis, FAPS, FapInfo, FapuKind, Motion, by_name, fap};
