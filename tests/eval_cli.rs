//! `fapstream eval --json` on a small dataset written to a temporary directory.

mod eval_common;

use std::process::Command;

#[test]
fn cli_eval_json() {
    let data = eval_common::small_builtin(3, 2, 12, 10);
    let dir = tempfile::tempdir().unwrap();
    data.save(dir.path()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["eval", "--json", "--centres", "8", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "eval failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).expect("one JSON object");
    assert!(v.is_object());
    assert_eq!(v["config"]["centres"], 8);
    assert_eq!(v["config"]["people"], 3);
    assert!(v["train_vrmse_mm"].as_f64().unwrap() >= 0.0);
    assert!(v["improved"]["new_person_half_vrmse_mm"].as_f64().is_some());

    // A bad option is a clear error, not a panic.
    let bad = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["eval", "--kernel", "cubic", "--data"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("tps or gauss"));
    let missing = Command::new(env!("CARGO_BIN_EXE_fapstream"))
        .args(["eval", "--data", "/nonexistent/fapstream-eval"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("fapstream-eval"));
}
