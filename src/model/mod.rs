//! The decomposable nonlinear generative model of Lee, Elgammal and Metaxas
//! (`../shared/reference/model-method.md` pins the method down).
//!
//! Fitting ([`FaceModel::fit`]): each sequence is placed on the unit circle
//! ([`circle_angles`]), mapped to its motion by a GRBF (the least squares of [`fit_mapping`],
//! done for every sequence in one blocked, multi-threaded pass over the data), and the mapping
//! coefficients of each expression and the people's neutral geometries are split into bases
//! and style vectors by SVD ([`bilinear`]). Synthesis ([`FaceModel::synthesize`],
//! [`FaceModel::prepare`]) mixes styles with caricature gamma and intensity tau.

pub mod bilinear;
mod codec;
pub mod column_major;
pub mod config;
pub mod embedding;
mod error;
pub mod eval;
pub mod file;
mod fit_kernels;
mod fit_pass;
pub mod frame_helper;
pub mod generative;
pub mod grbf;
pub mod improved;
mod kernels;
mod linalg;
pub mod new_person;
mod parallel;
pub mod synthesis;

pub use bilinear::{GeometryBasis, MotionBasis, SvdMethod};
pub use column_major::ColumnMajor;
pub use config::FitConfig;
pub use embedding::{Embedding, circle_angles};
pub use error::ModelError;
pub use frame_helper::set_frame_helper;
pub use generative::FaceModel;
pub use grbf::{Grbf, Kernel, MappingSolver, SideConditions, fit_mapping};
pub use new_person::{NewPersonOptions, PersonStyle};
pub use parallel::{fit_threads, set_fit_threads};
pub use synthesis::{Prepared, Style};
