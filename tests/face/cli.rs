//! `fapstream dataset from-model` and `dataset info --json` through the binary.

use std::path::Path;

use crate::cli_support::{fapstream, fapstream_ok, stderr};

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
    let (src, dir) = (src.to_str().unwrap(), dir.to_str().unwrap());
    fapstream_ok(&[
        "dataset",
        "from-model",
        "candide",
        "--people",
        "2",
        "--expressions",
        "smile,anger",
        "--frames",
        "12",
        "--seed",
        "3",
        "--head-motion",
        "--source",
        src,
        "--out",
        dir,
    ]);
    let info = fapstream_ok(&["dataset", "info", "--json", dir]);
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

    let list = fapstream(&[
        "dataset",
        "from-model",
        "candide",
        "--list",
        "--source",
        src,
    ]);
    let text = String::from_utf8_lossy(&list.stdout);
    assert!(
        text.contains("smile") && text.contains("jaw_drop"),
        "{text}"
    );

    let bad = fapstream(&["dataset", "info", out.path().to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("no dataset.toml"));
}
