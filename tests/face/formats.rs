//! Round trips of every face-data format: NPY f32/f64, NPZ, OBJ (single and folder) and
//! the dataset directory (with head poses, features and topology).

use std::path::Path;

use fapstream::face::npy::{self, Precision};
use fapstream::face::{
    Dataset, FeatureMap, FeaturePoint, Mesh, MeshSequence, Sequence, Units, obj,
};
use fapstream::face::{FrameStorage, SaveOptions};
use nalgebra::{Matrix4, Rotation3, Vector3};

const N: usize = 6;
const T: usize = 10;

fn frames(seed: f64) -> Vec<Vec<f64>> {
    (0..T)
        .map(|t| {
            (0..3 * N)
                .map(|i| (i as f64 * 1.37 + seed).sin() * 40.0 + t as f64 * 0.25 * (i % 3) as f64)
                .collect()
        })
        .collect()
}

fn poses() -> Vec<Matrix4<f64>> {
    (0..T)
        .map(|t| {
            let r = Rotation3::from_euler_angles(0.01 * t as f64, -0.02 * t as f64, 0.005);
            let mut m = r.to_homogeneous();
            let tr = Vector3::new(1.5 * t as f64, -0.5, 2.0);
            for k in 0..3 {
                m[(k, 3)] = tr[k];
            }
            m
        })
        .collect()
}

/// 2 people x 2 expressions, head pose on one sequence, features and a quad topology.
pub fn sample(units: Units) -> Dataset {
    let mut features = FeatureMap::new();
    features.insert(FeaturePoint::new(8, 3), 1, false);
    features.insert(FeaturePoint::new(3, 5), 4, true);
    let mut sequences = Vec::new();
    for (k, (p, e)) in [
        ("p0", "smile"),
        ("p0", "anger"),
        ("p1", "smile"),
        ("p1", "anger"),
    ]
    .into_iter()
    .enumerate()
    {
        let mut s = MeshSequence::new(N, frames(k as f64)).unwrap();
        if k == 1 {
            s = s.with_head_pose(poses()).unwrap();
        }
        sequences.push(Sequence {
            person: p.into(),
            expression: e.into(),
            frames: s,
        });
    }
    Dataset {
        units,
        fps: 30.0,
        topology: vec![vec![0, 1, 2, 3], vec![3, 4, 5]],
        features,
        sequences,
    }
}

fn assert_close(a: &Dataset, b: &Dataset, tol: f64) {
    assert_eq!(a.units, b.units);
    assert_eq!(a.fps, b.fps);
    assert_eq!(a.topology, b.topology);
    assert_eq!(a.features, b.features);
    assert_eq!(a.sequences.len(), b.sequences.len());
    for (x, y) in a.sequences.iter().zip(&b.sequences) {
        assert_eq!((&x.person, &x.expression), (&y.person, &y.expression));
        assert_eq!(x.frames.n_frames(), y.frames.n_frames());
        for (fx, fy) in x.frames.frames().iter().zip(y.frames.frames()) {
            for (u, v) in fx.iter().zip(fy) {
                assert!((u - v).abs() <= tol * (1.0 + u.abs()), "{u} vs {v}");
            }
        }
        match (&x.frames.head_pose, &y.frames.head_pose) {
            (None, None) => {}
            (Some(p), Some(q)) => {
                for (m, n) in p.iter().zip(q) {
                    assert!((m - n).abs().max() <= tol * 10.0, "{m} vs {n}");
                }
            }
            _ => panic!("head pose presence differs"),
        }
    }
}

#[test]
fn npy_frames_and_poses_round_trip_f32_f64() {
    let dir = tempfile::tempdir().unwrap();
    let flat: Vec<f64> = frames(0.3).concat();
    for p in [Precision::F32, Precision::F64] {
        let path = dir.path().join("f.npy");
        npy::write_array(&path, &[T, N, 3], &flat, p).unwrap();
        let (a, t, n) = npy::read_frames(&path).unwrap();
        assert_eq!((t, n, a.precision), (T, N, p));
        let tol = if p == Precision::F32 { 1e-5 } else { 0.0 };
        for (x, y) in a.data.iter().zip(&flat) {
            assert!((x - y).abs() <= tol * y.abs().max(1.0));
        }
        let pflat: Vec<f64> = poses()
            .iter()
            .flat_map(|m| m.transpose().as_slice().to_vec())
            .collect();
        let ppath = dir.path().join("p.npy");
        npy::write_array(&ppath, &[T, 4, 4], &pflat, p).unwrap();
        let (b, t) = npy::read_poses(&ppath).unwrap();
        assert_eq!(t, T);
        // Row-major on disk: entry (0, 3) of frame 1 is the x translation 1.5.
        assert!((b.data[16 + 3] - 1.5).abs() < 1e-6);
    }
}

#[test]
fn npz_round_trip_and_npz_frames_in_a_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.npz");
    let f = frames(1.0).concat();
    let g: Vec<f64> = (0..16).map(|i| i as f64).collect();
    npy::write_npz(
        &path,
        &[("frames", &[T, N, 3], &f), ("other", &[4, 4], &g)],
        Precision::F64,
    )
    .unwrap();
    let mut names = npy::npz_names(&path).unwrap();
    names.sort();
    assert_eq!(names, vec!["frames", "other"]);
    assert_eq!(npy::read_npz_array(&path, "frames").unwrap().data, f);
    assert_eq!(
        npy::read_npz_array(&path, "other").unwrap().shape,
        vec![4, 4]
    );
    assert!(
        npy::read_npz_array(&path, "nope")
            .unwrap_err()
            .to_string()
            .contains("nope")
    );

    // A dataset whose frames are the npz's "frames" member.
    std::fs::write(
        dir.path().join("dataset.toml"),
        "format = \"fapstream-dataset/1\"\nunits = \"mm\"\nfps = 25.0\n\
         [[sequence]]\nperson = \"a\"\nexpression = \"x\"\nframes = \"a.npz\"\n",
    )
    .unwrap();
    let d = Dataset::load(dir.path()).unwrap();
    assert_eq!(d.sequences[0].frames.frames().concat(), f);
}

#[test]
fn obj_single_and_folder_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = Mesh::from_flat(&frames(2.0)[3], vec![vec![0, 1, 2, 3], vec![2, 4, 5]]);
    let path = dir.path().join("m.obj");
    obj::write_obj(&path, &mesh).unwrap();
    let back = obj::read_obj(&path).unwrap();
    assert_eq!(back, mesh);

    let fdir = dir.path().join("seq");
    std::fs::create_dir(&fdir).unwrap();
    // Names whose natural order differs from byte order: f2 before f10.
    let fr = frames(0.7);
    for (t, f) in fr.iter().enumerate() {
        let m = Mesh::from_flat(f, vec![]);
        obj::write_obj(&fdir.join(format!("f{t}.obj")), &m).unwrap();
    }
    let (meshes, files) = obj::read_obj_folder(&fdir).unwrap();
    assert_eq!(meshes.len(), T);
    assert!(files[2].ends_with("f2.obj") && files[9].ends_with("f9.obj"));
    for (m, f) in meshes.iter().zip(&fr) {
        assert_eq!(&m.to_flat(), f);
    }
    let wdir = dir.path().join("written");
    obj::write_obj_folder(&wdir, &fr, &vec![vec![0, 1, 2]], 1.0).unwrap();
    let (again, _) = obj::read_obj_folder(&wdir).unwrap();
    assert_eq!(again[5].to_flat(), fr[5]);
    assert_eq!(again[5].polygons, vec![vec![0, 1, 2]]);
}

#[test]
fn dataset_round_trip_exact_f64_and_f32() {
    let d = sample(Units::Millimetres);
    let dir = tempfile::tempdir().unwrap();
    let opts = SaveOptions {
        precision: Precision::F64,
        frames: FrameStorage::Npy,
    };
    d.save_with(dir.path(), opts).unwrap();
    let back = Dataset::load(dir.path()).unwrap();
    assert_close(&d, &back, 1e-12);
    assert!(dir.path().join("p0/anger_pose.npy").is_file());
    let text = std::fs::read_to_string(dir.path().join("features.toml")).unwrap();
    assert!(
        text.contains("\"3.5\" = { vertex = 4, estimated = true }"),
        "{text}"
    );

    let dir32 = tempfile::tempdir().unwrap();
    d.save(dir32.path()).unwrap();
    assert_close(&d, &Dataset::load(dir32.path()).unwrap(), 1e-6);
}

#[test]
fn dataset_units_convert_on_save_and_load() {
    let d = sample(Units::Centimetres);
    let dir = tempfile::tempdir().unwrap();
    d.save_with(
        dir.path(),
        SaveOptions {
            precision: Precision::F64,
            ..Default::default()
        },
    )
    .unwrap();
    // On disk in cm: a tenth of the mm values, poses' translations too.
    let (a, _, _) = npy::read_frames(&dir.path().join("p0/smile.npy")).unwrap();
    let mm = d.sequences[0].frames.frame(0)[4];
    assert!((a.data[4] - mm / 10.0).abs() < 1e-12);
    let (p, _) = npy::read_poses(&dir.path().join("p0/anger_pose.npy")).unwrap();
    assert!((p.data[16 + 3] - 0.15).abs() < 1e-12);
    let back = Dataset::load(dir.path()).unwrap();
    assert_close(&d, &back, 1e-12);
    let manifest = std::fs::read_to_string(dir.path().join("dataset.toml")).unwrap();
    assert!(
        manifest.contains("units = \"cm\"")
            && manifest.contains("format = \"fapstream-dataset/1\"")
    );
}

#[test]
fn dataset_with_obj_folder_frames_round_trips() {
    let d = sample(Units::Millimetres);
    let dir = tempfile::tempdir().unwrap();
    let opts = SaveOptions {
        precision: Precision::F64,
        frames: FrameStorage::ObjFolder,
    };
    d.save_with(dir.path(), opts).unwrap();
    assert!(dir.path().join("p1/smile/frame_0009.obj").is_file());
    assert_close(&d, &Dataset::load(dir.path()).unwrap(), 1e-12);
}

#[test]
fn in_memory_validation_runs_before_saving() {
    let mut d = sample(Units::Millimetres);
    d.features.insert(FeaturePoint::new(2, 1), 99, false);
    let dir = tempfile::tempdir().unwrap();
    let e = d.save(dir.path()).unwrap_err().to_string();
    assert!(e.contains("99") && e.contains("out of range"), "{e}");
    assert!(!Path::new(&dir.path().join("dataset.toml")).exists());
}
