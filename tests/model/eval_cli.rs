//! `fapstream eval --json` on a small dataset written to a temporary directory.

use crate::eval_common;

use crate::cli_support::{fapstream, fapstream_ok, stderr};

#[test]
fn cli_eval_json() {
    let data = eval_common::small_builtin(3, 2, 12, 10);
    let dir = tempfile::tempdir().unwrap();
    data.save(dir.path()).unwrap();
    let data_dir = dir.path().to_str().unwrap();
    let out = fapstream_ok(&["eval", "--json", "--centres", "8", "--data", data_dir]);
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).expect("one JSON object");
    assert!(v.is_object());
    assert_eq!(v["config"]["centres"], 8);
    assert_eq!(v["config"]["people"], 3);
    assert!(v["train_vrmse_mm"].as_f64().unwrap() >= 0.0);
    assert!(v["improved"]["new_person_half_vrmse_mm"].as_f64().is_some());

    // A bad option is a clear error, not a panic.
    let bad = fapstream(&["eval", "--kernel", "cubic", "--data", data_dir]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("tps or gauss"));
    let missing = fapstream(&["eval", "--data", "/nonexistent/fapstream-eval"]);
    assert!(!missing.status.success());
    assert!(stderr(&missing).contains("fapstream-eval"));
}
