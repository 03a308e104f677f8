//! The vectors against a second implementation: `firmware-protocol/independent/` (Python,
//! written from `PROTOCOL.md` alone) decodes, re-encodes, rejects, frames, segments, verifies
//! and maps every line of every vector file (issue #17: "a second implementation written from
//! the new PROTOCOL.md alone passes every vector"). It says SKIPPED when no `python3` runs.

use std::path::Path;
use std::process::Command;

#[test]
fn a_second_implementation_passes_every_vector() {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("independent/check.py");
    let out = match Command::new("python3").arg(&script).output() {
        Ok(out) => out,
        Err(e) => {
            println!("SKIPPED: python3 could not be run ({e}): the second implementation's check");
            return;
        }
    };
    let text = String::from_utf8_lossy(&out.stdout);
    let last = text.lines().last().unwrap_or("");
    assert!(
        out.status.success() && last.starts_with("TOTAL "),
        "{}\n{}",
        text,
        String::from_utf8_lossy(&out.stderr)
    );
    println!("independent implementation: {last}");
}
