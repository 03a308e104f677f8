//! The decomposable nonlinear generative model of Lee, Elgammal and Metaxas
//! (`../shared/reference/model-method.md` pins the method down).
//!
//! Fitting ([`FaceModel::fit`]): each sequence is placed on the unit circle
//! ([`circle_angles`]), mapped to its motion by a GRBF (the least squares of [`fit_mapping`],
//! done for every sequence in one blocked, multi-threaded pass over the data), and the mapping
//! coefficients of each expression and the people's neutral geometries are split into bases
//! and style vectors by SVD ([`decompose`]). Synthesis ([`FaceModel::synthesize`],
//! [`FaceModel::prepare`]) mixes styles with caricature gamma and intensity tau.

mod bilinear;
mod codec;
mod column_major;
mod config;
mod embedding;
mod error;
pub mod eval;
mod file;
mod fit_kernels;
mod fit_pass;
mod fitter;
mod generative;
mod grbf;
mod improved;
mod kernels;
mod linalg;
mod new_person;
mod parallel;
mod restrict;
mod synthesis;

pub use bilinear::{Decomposition, GeometryBasis, MotionBasis, SvdMethod, decompose};
pub use column_major::ColumnMajor;
pub use config::FitConfig;
pub use embedding::{Embedding, angles_of, circle_angles};
pub use error::ModelError;
pub use file::{HEADER_LEN as FILE_HEADER_LEN, MAGIC as FILE_MAGIC, VERSION as FILE_VERSION};
pub use fitter::{FitProgress, Fitter};
pub use generative::FaceModel;
pub use grbf::{Grbf, Kernel, MappingSolver, SideConditions, fit_mapping};
pub use improved::{CorrectedPerson, ImprovedOptions, RIDGE_GRID, StylePrior, fit_corrected};
pub use new_person::{NewPersonOptions, PersonStyle};
pub use synthesis::{Prepared, Style};
