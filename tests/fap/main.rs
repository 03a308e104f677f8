//! Integration tests of the FAP layer (`fapstream::fap`): the FAP table and FAPU, `.fap` reading
//! and writing, the crash-safe recorder, the `.fba` bitstream, FAP extraction and FAP-driven
//! deformation, and the `fap` commands. One test crate for the layer, one module per topic.

#[path = "../cli_support/mod.rs"]
mod cli_support;
mod fap_extract_toy;

mod deform;
mod deform_builtin;
mod extract;
mod extract_cli;
mod files_dialects;
mod files_fba;
mod files_recorder;
mod files_roundtrip;
mod files_samples;
mod lip_reference;
mod table;
