//! The device core must run on a Cortex-M4F as is: no std, no allocation, no f64, no
//! panicking shortcuts. The crate is `#![no_std]` without `alloc`, so std or heap use would
//! not compile for a bare-metal target; this test also reads the module's sources so that
//! a host-only build (where std is linked for the tests) cannot hide a slip.

use std::fs;
use std::path::Path;

/// Tokens that must not appear in the device core's non-test code.
const FORBIDDEN: &[&str] = &[
    "std::",
    "extern crate",
    "alloc::",
    "Box<",
    "String",
    "vec!",
    "Vec::with_capacity",
    "f64",
    ".unwrap()",
    ".expect(",
    "panic!",
    "unreachable!",
    "todo!",
    "unimplemented!",
    "unsafe",
    "Instant",
    "SystemTime",
];

fn code_lines(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut previous = "";
    for (n, line) in text.lines().enumerate() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("#[cfg(test)]") {
            break; // unit tests run on the host only
        }
        let is_comment = trimmed.starts_with("//");
        // `impl std::error::Error` under the host-only `std` feature is allowed.
        let std_gated = previous.starts_with("#[cfg(feature = \"std\")]");
        if !is_comment && !std_gated {
            let code = trimmed.split("//").next().unwrap_or("");
            out.push((n + 1, code));
        }
        if !trimmed.is_empty() {
            previous = trimmed;
        }
    }
    out
}

#[test]
fn device_core_uses_no_std_no_heap_no_f64() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/device");
    let mut files = 0;
    let mut problems = Vec::new();
    for entry in fs::read_dir(&dir).expect("src/device exists") {
        let path = entry.expect("dir entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("rs") {
            continue;
        }
        files += 1;
        let text = fs::read_to_string(&path).expect("readable source");
        for (line, code) in code_lines(&text) {
            for token in FORBIDDEN {
                if code.contains(token) {
                    problems.push(format!("{}:{line}: `{token}` in `{code}`", path.display()));
                }
            }
        }
    }
    assert!(files >= 5, "expected the device module's files in {dir:?}");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn crate_is_no_std_without_alloc() {
    let lib = fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/src/lib.rs"))
        .expect("lib.rs readable");
    assert!(lib.contains("#![no_std]"), "lib.rs must be #![no_std]");
    assert!(
        !lib.contains("extern crate alloc"),
        "the crate must not link alloc"
    );
}

#[test]
fn scanner_catches_a_forbidden_token() {
    // The scanner itself must be able to fail.
    let sample = "fn f(x: f64) -> f64 { x }\n// f64 in a comment is fine\n";
    let lines = code_lines(sample);
    assert_eq!(lines.len(), 1);
    assert!(lines[0].1.contains("f64"));
    let gated = "#[cfg(feature = \"std\")]\nimpl std::error::Error for E {}\nuse std::fmt;\n";
    let lines = code_lines(gated);
    assert!(lines.iter().any(|(_, c)| c.contains("use std::fmt")));
    assert!(!lines.iter().any(|(_, c)| c.contains("std::error")));
}
