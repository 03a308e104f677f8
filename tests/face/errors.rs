//! Each kind of bad dataset input gives a clear error naming the file and the field, line or
//! frame. Broken files are written into a temporary directory.

use std::fs;
use std::path::Path;

use fapstream::face::Dataset;
use fapstream::face::DatasetError;
use fapstream::face::npy::{self, Precision};

const HEADER: &str = "format = \"fapstream-dataset/1\"\nunits = \"mm\"\nfps = 25.0\n";

fn seq_entry(person: &str, expr: &str, frames: &str) -> String {
    format!("[[sequence]]\nperson = \"{person}\"\nexpression = \"{expr}\"\nframes = \"{frames}\"\n")
}

fn write_frames(dir: &Path, name: &str, t: usize, n: usize, f: impl Fn(usize, usize) -> f64) {
    let data: Vec<f64> = (0..t * n * 3)
        .map(|i| f(i / (n * 3), i % (n * 3)))
        .collect();
    npy::write_array(&dir.join(name), &[t, n, 3], &data, Precision::F32).unwrap();
}

fn load_err(dir: &Path, manifest: &str) -> (DatasetError, String) {
    fs::write(dir.join("dataset.toml"), manifest).unwrap();
    let e = Dataset::load(dir).expect_err("load should fail");
    let s = e.to_string();
    (e, s)
}

fn smooth(t: usize, i: usize) -> f64 {
    (i as f64 * 0.7).sin() * 30.0 + t as f64 * 0.1
}

#[test]
fn vertex_counts_differing_between_sequences() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    write_frames(d.path(), "b.npy", 10, 6, smooth);
    let m = format!(
        "{HEADER}{}{}",
        seq_entry("p0", "x", "a.npy"),
        seq_entry("p1", "x", "b.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(
        matches!(
            e,
            DatasetError::VertexCount {
                found: 6,
                expected: 5,
                ..
            }
        ),
        "{s}"
    );
    assert!(s.contains("b.npy") && s.contains("a.npy"), "{s}");
}

#[test]
fn fewer_than_eight_frames() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 7, 5, smooth);
    let (e, s) = load_err(
        d.path(),
        &format!("{HEADER}{}", seq_entry("p0", "x", "a.npy")),
    );
    assert!(
        matches!(
            e,
            DatasetError::TooFewFrames {
                frames: 7,
                min: 8,
                ..
            }
        ),
        "{s}"
    );
    assert!(s.contains("a.npy") && s.contains("7 frames"), "{s}");
}

#[test]
fn nan_and_inf_name_file_and_frame() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, |t, i| {
        if t == 3 && i == 7 { f64::NAN } else { 1.0 }
    });
    let (e, s) = load_err(
        d.path(),
        &format!("{HEADER}{}", seq_entry("p0", "x", "a.npy")),
    );
    assert!(
        matches!(
            e,
            DatasetError::NonFinite {
                frame: 3,
                vertex: 2,
                ..
            }
        ),
        "{s}"
    );
    assert!(s.contains("a.npy: frame 3, vertex 2"), "{s}");
    write_frames(d.path(), "b.npy", 10, 5, |t, _| {
        if t == 9 { f64::INFINITY } else { 1.0 }
    });
    let (_, s) = load_err(
        d.path(),
        &format!("{HEADER}{}", seq_entry("p0", "x", "b.npy")),
    );
    assert!(s.contains("b.npy: frame 9") && s.contains("inf"), "{s}");
}

#[test]
fn wrong_array_shapes() {
    let d = tempfile::tempdir().unwrap();
    npy::write_array(
        &d.path().join("a.npy"),
        &[10, 5, 2],
        &[0.0; 100],
        Precision::F32,
    )
    .unwrap();
    let (e, s) = load_err(
        d.path(),
        &format!("{HEADER}{}", seq_entry("p0", "x", "a.npy")),
    );
    assert!(matches!(e, DatasetError::Npy(_)), "{s}");
    assert!(
        s.contains("a.npy") && s.contains("[10, 5, 2]") && s.contains("[T, N, 3]"),
        "{s}"
    );

    write_frames(d.path(), "ok.npy", 10, 5, smooth);
    npy::write_array(
        &d.path().join("pose.npy"),
        &[10, 3, 4],
        &[0.0; 120],
        Precision::F32,
    )
    .unwrap();
    let m = format!(
        "{HEADER}{}head_pose = \"pose.npy\"\n",
        seq_entry("p0", "x", "ok.npy")
    );
    let (_, s) = load_err(d.path(), &m);
    assert!(s.contains("pose.npy") && s.contains("[T, 4, 4]"), "{s}");
}

#[test]
fn head_pose_count_and_rigidity() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "ok.npy", 10, 5, smooth);
    let ident: Vec<f64> = (0..16)
        .map(|i| if i % 5 == 0 { 1.0 } else { 0.0 })
        .collect();
    let nine: Vec<f64> = ident.repeat(9);
    npy::write_array(&d.path().join("p9.npy"), &[9, 4, 4], &nine, Precision::F64).unwrap();
    let m = format!(
        "{HEADER}{}head_pose = \"p9.npy\"\n",
        seq_entry("p0", "x", "ok.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(
        matches!(
            e,
            DatasetError::PoseCount {
                poses: 9,
                frames: 10,
                ..
            }
        ),
        "{s}"
    );

    let mut ten = ident.repeat(10);
    ten[4 * 16] = 2.0; // frame 4 scales x
    npy::write_array(&d.path().join("p10.npy"), &[10, 4, 4], &ten, Precision::F64).unwrap();
    let m = format!(
        "{HEADER}{}head_pose = \"p10.npy\"\n",
        seq_entry("p0", "x", "ok.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(matches!(e, DatasetError::NotRigid { frame: 4, .. }), "{s}");
    assert!(s.contains("p10.npy: frame 4"), "{s}");
}

#[test]
fn unknown_keys_name_the_line() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    let m = format!(
        "{HEADER}colour = \"red\"\n{}",
        seq_entry("p0", "x", "a.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(matches!(e, DatasetError::Manifest { line: 4, .. }), "{s}");
    assert!(s.contains("dataset.toml") && s.contains("colour"), "{s}");

    let m = format!(
        "{HEADER}{}mood = \"happy\"\n",
        seq_entry("p0", "x", "a.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(
        matches!(e, DatasetError::Manifest { .. }) && s.contains("mood"),
        "{s}"
    );
}

#[test]
fn missing_files_and_missing_fields() {
    let d = tempfile::tempdir().unwrap();
    let e = Dataset::load(d.path()).unwrap_err();
    assert!(matches!(e, DatasetError::NotADataset { .. }), "{e}");
    assert!(e.to_string().contains("no dataset.toml"), "{e}");
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    let m = format!(
        "{HEADER}{}{}",
        seq_entry("p0", "x", "a.npy"),
        seq_entry("p1", "x", "gone.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(matches!(e, DatasetError::MissingFile { .. }), "{s}");
    assert!(
        s.contains("sequence[1].frames") && s.contains("gone.npy"),
        "{s}"
    );

    let m = format!(
        "{HEADER}features = \"f.toml\"\n{}",
        seq_entry("p0", "x", "a.npy")
    );
    let (_, s) = load_err(d.path(), &m);
    assert!(s.contains("features") && s.contains("f.toml"), "{s}");

    let (_, s) = load_err(d.path(), "format = \"fapstream-dataset/1\"\nfps = 25.0\n");
    assert!(s.contains("units"), "{s}");
}

#[test]
fn bad_values() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    let seq = seq_entry("p0", "x", "a.npy");
    let (_, s) = load_err(
        d.path(),
        &format!("format = \"other/2\"\nunits = \"mm\"\nfps = 25.0\n{seq}"),
    );
    assert!(s.contains("format") && s.contains("other/2"), "{s}");
    let (_, s) = load_err(
        d.path(),
        &format!("format = \"fapstream-dataset/1\"\nunits = \"in\"\nfps = 25.0\n{seq}"),
    );
    assert!(s.contains("units") && s.contains("\"in\""), "{s}");
    let (_, s) = load_err(
        d.path(),
        &format!("format = \"fapstream-dataset/1\"\nunits = \"mm\"\nfps = -1.0\n{seq}"),
    );
    assert!(s.contains("fps"), "{s}");
    let (_, s) = load_err(d.path(), &format!("{HEADER}{seq}{seq}"));
    assert!(s.contains("sequence[1]") && s.contains("twice"), "{s}");
    let (_, s) = load_err(
        d.path(),
        &format!("{HEADER}{}", seq_entry("p0", "x", "dataset.toml")),
    );
    assert!(s.contains("unsupported file type"), "{s}");
}

#[test]
fn bad_features_entries_name_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    let m = format!(
        "{HEADER}features = \"features.toml\"\n{}",
        seq_entry("p0", "x", "a.npy")
    );
    for (text, line, needle) in [
        ("\"8.3\" = 1\n\"8.4\" = 5\n", 2, "out of range"),
        ("\"8.3\" = 1\n\n\"lip\" = 2\n", 3, "not a feature point"),
        ("\"1.1\" = 1\n", 1, "not a feature point"),
        ("\"8.3\" = -2\n", 1, "out of range"),
        (
            "\"8.3\" = { vertex = 1, sure = true }\n",
            1,
            "unknown key `sure`",
        ),
        ("\"8.3\" = 1.5\n", 1, "expected a vertex index"),
        ("\"8.3\" = \n", 1, ""),
    ] {
        fs::write(d.path().join("features.toml"), text).unwrap();
        let (e, s) = load_err(d.path(), &m);
        assert!(
            matches!(e, DatasetError::Features { line: l, .. } if l == line),
            "{text:?}: {s}"
        );
        assert!(
            s.contains("features.toml") && s.contains(needle),
            "{text:?}: {s}"
        );
    }
}

#[test]
fn topology_vertex_count_mismatch() {
    let d = tempfile::tempdir().unwrap();
    write_frames(d.path(), "a.npy", 10, 5, smooth);
    fs::write(
        d.path().join("topo.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let m = format!(
        "{HEADER}topology = \"topo.obj\"\n{}",
        seq_entry("p0", "x", "a.npy")
    );
    let (e, s) = load_err(d.path(), &m);
    assert!(
        matches!(
            e,
            DatasetError::TopologyVertices {
                found: 3,
                expected: 5,
                ..
            }
        ),
        "{s}"
    );
    assert!(s.contains("topo.obj"), "{s}");
}

#[test]
fn obj_folder_problems() {
    let d = tempfile::tempdir().unwrap();
    let f = d.path().join("frames");
    fs::create_dir(&f).unwrap();
    for t in 0..9 {
        let n = if t == 6 { 2 } else { 3 };
        let text: String = (0..n).map(|i| format!("v {i} {t} 0\n")).collect();
        fs::write(f.join(format!("{t:02}.obj")), text).unwrap();
    }
    let m = format!("{HEADER}{}", seq_entry("p0", "x", "frames"));
    let (e, s) = load_err(d.path(), &m);
    assert!(matches!(e, DatasetError::Obj(_)), "{s}");
    assert!(s.contains("06.obj") && s.contains("2 vertices"), "{s}");
    fs::write(f.join("06.obj"), "v 0 6 0\nv 1 6 0\nv 2 x 0\n").unwrap();
    let (_, s) = load_err(d.path(), &m);
    assert!(s.contains("06.obj:3:"), "{s}");
}
