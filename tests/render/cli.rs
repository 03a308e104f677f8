//! `fapstream dataset builtin` and `fapstream render` end to end.

use crate::cli_support::{fapstream, fapstream_ok, stderr};

fn png_size(path: &std::path::Path) -> (u32, u32) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let reader = dec.read_info().unwrap();
    let info = reader.info();
    (info.width, info.height)
}

#[test]
fn builtin_dataset_then_render() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let d = data.to_str().unwrap();
    fapstream_ok(&[
        "dataset",
        "builtin",
        "--people",
        "2",
        "--frames",
        "12",
        "--expressions",
        "smile,anger",
        "--out",
        d,
    ]);
    assert!(data.join("dataset.toml").exists());
    let png = dir.path().join("seq.png");
    let p = png.to_str().unwrap();
    fapstream_ok(&[
        "render",
        "--data",
        d,
        "--person",
        "p1",
        "--expression",
        "smile",
        "--every",
        "4",
        "--view",
        "both",
        "--size",
        "64",
        "--out",
        p,
    ]);
    assert_eq!(png_size(&png), (3 * 64, 2 * 64));
    fapstream_ok(&[
        "render",
        "--data",
        d,
        "--expression",
        "anger",
        "--size",
        "64",
        "--out",
        p,
    ]);
    assert_eq!(png_size(&png), (2 * 64, 64));
    // Clear errors.
    let out = fapstream(&["render", "--data", d, "--person", "p9", "--out", p]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("p9"));
    let out = fapstream(&[
        "render",
        "--data",
        d,
        "--person",
        "p0",
        "--expression",
        "smile",
        "--frames",
        "0,99",
        "--out",
        p,
    ]);
    assert!(stderr(&out).contains("frame 99"));
    let out = fapstream(&["dataset", "builtin", "--expressions", "yawn", "--out", d]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("yawn"));
}

#[test]
fn render_builtin_and_obj() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("b.png");
    fapstream_ok(&[
        "render",
        "--builtin",
        "--person",
        "p2",
        "--view",
        "three-quarter",
        "--size",
        "48",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(png_size(&png), (5 * 48, 48));
    let obj = dir.path().join("face.obj");
    fapstream::face::obj::write_obj(&obj, &fapstream::face::builtin::neutral(0)).unwrap();
    fapstream_ok(&[
        "render",
        "--mesh",
        obj.to_str().unwrap(),
        "--size",
        "40",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(png_size(&png), (40, 40));
}
