//! `fapstream dataset from-model` and `dataset info --json` through the binary.

use std::path::Path;
use std::process::Command;

#[test]
fn from_model_then_info_json() {
    let src = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/faces/candide"
    ));
    if !src.is_dir() {
        eprintln!("SKIPPED: ../shared/data/faces/candide not found");
        return;
    }
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("ds");
    let bin = env!("CARGO_BIN_EXE_fapstream");
    let st = Command::new(bin)
        .args([
            "dataset",
            "from-model",
            "candide",
            "--people",
            "2",
            "--expressions",
            "smile,anger",
        ])
        .args(["--frames", "12", "--seed", "3", "--head-motion", "--source"])
        .arg(src)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let info = Command::new(bin)
        .args(["dataset", "info", "--json"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        info.status.success(),
        "{}",
        String::from_utf8_lossy(&info.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(v["people"], serde_json::json!(["p0", "p1"]));
    assert_eq!(v["expressions"], serde_json::json!(["smile", "anger"]));
    assert_eq!(v["vertices"], 113);
    assert_eq!(v["sequences"].as_array().unwrap().len(), 4);
    assert_eq!(v["sequences"][0]["frames"], 12);
    assert_eq!(v["sequences"][0]["person"], "p0");
    assert_eq!(v["features"], 38);
    assert_eq!(
        (v["units"].as_str(), v["fps"].as_f64()),
        (Some("mm"), Some(25.0))
    );

    let list = Command::new(bin)
        .args(["dataset", "from-model", "candide", "--list", "--source"])
        .arg(src)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&list.stdout);
    assert!(
        text.contains("smile") && text.contains("jaw_drop"),
        "{text}"
    );

    let bad = Command::new(bin)
        .args(["dataset", "info"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no dataset.toml"));
}
