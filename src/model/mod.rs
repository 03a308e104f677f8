//! The decomposable nonlinear generative model of Lee, Elgammal and Metaxas
//! (`../shared/reference/model-method.md` pins the method down).

pub mod eval;
pub mod improved;
