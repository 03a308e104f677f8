//! Running the `fapstream` binary from the CLI tests.

#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs `fapstream` with `args` and returns what it did, success or not.
pub fn fapstream(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(args)
        .output()
        .expect("run fapstream")
}

/// Runs `fapstream` with `args`, failing the test with its stderr unless it succeeds.
pub fn fapstream_ok(args: &[&str]) -> Output {
    let out = fapstream(args);
    assert!(
        out.status.success(),
        "fapstream {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The stderr of a run, as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}
