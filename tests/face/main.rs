//! Integration tests of the face layer (`fapstream::face`): the built-in face and its motion,
//! the dataset directory and its errors, the NPY/NPZ/OBJ formats, the importers of real face
//! models, and the `dataset` commands. One test crate for the layer, one module per topic.

#[path = "../cli_support/mod.rs"]
mod cli_support;

mod builtin;
mod cli;
mod errors;
mod formats;
mod import;
mod motion;
