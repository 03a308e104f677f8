//! Importers checked against facts of the source files in ../shared/data/faces, and the
//! sequences built from them. Each test says SKIPPED when the data is absent.

use std::path::{Path, PathBuf};

use fapstream::face::import::{self, FromModelOptions, ModelKind, candide, ict, sfm};
use fapstream::face::{Dataset, FeaturePoint};
use fapstream::fap::FapuLengths;

fn faces(sub: &str) -> Option<PathBuf> {
    let p = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/faces")).join(sub);
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("SKIPPED: ../shared/data/faces/{sub} not found");
        None
    }
}

fn fp(s: &str) -> FeaturePoint {
    s.parse().unwrap()
}

#[test]
fn sfm_matches_its_files() {
    let Some(dir) = faces("sfm") else { return };
    let m = sfm::read_model(&dir).unwrap();
    assert_eq!(m.mean.len(), 3 * 3448);
    assert_eq!(m.triangles.len(), 6736);
    assert_eq!((m.n_modes, m.eigenvalues.len()), (63, 63));
    let names: Vec<&str> = m.blendshapes.iter().map(|b| b.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "anger",
            "disgust",
            "fear",
            "happiness",
            "sadness",
            "surprise"
        ]
    );
    assert_eq!(m.landmarks.len(), 50);
    assert_eq!(
        (m.landmarks[&9], m.landmarks[&31], m.landmarks[&55]),
        (33, 114, 812)
    );

    let model = import::load_model(ModelKind::Sfm, &dir, &FapuLengths).unwrap();
    let f = &model.features;
    // Landmark points are exact: 8.3 = ibug 55 = vertex 812, 2.1 = ibug 9 = 33.
    assert_eq!(
        f.get(fp("8.3")).map(|v| (v.vertex, v.estimated)),
        Some((812, false))
    );
    assert_eq!(f.vertex(fp("2.1")), Some(33));
    assert!(f.get(fp("2.4")).unwrap().estimated, "SFM lacks ibug 65");
    // The nose tip (ibug 31) is the most forward vertex of the mean, within 1 mm.
    let zmax = model.mean.chunks(3).map(|v| v[2]).fold(f64::MIN, f64::max);
    assert!((model.mean[3 * 114 + 2] - zmax).abs() < 1.0);
    // The model's own symmetry list pairs our left and right feature points.
    let sym_text = std::fs::read_to_string(dir.join("sfm_reference_symmetry.txt")).unwrap();
    let sym: Vec<usize> = sym_text
        .lines()
        .filter_map(|l| l.split_whitespace().next()?.parse::<usize>().ok())
        .map(|v| v - 1)
        .collect();
    assert_eq!(sym.len(), 845);
    for (l, r) in [
        ("8.3", "8.4"),
        ("3.7", "3.12"),
        ("4.1", "4.2"),
        ("4.5", "4.6"),
        ("9.1", "9.2"),
    ] {
        let (vl, vr) = (f.vertex(fp(l)).unwrap(), f.vertex(fp(r)).unwrap());
        assert_eq!(sym[vl], vr, "{l}/{r}");
        assert!(
            model.mean[3 * vl] > 0.0 && model.mean[3 * vr] < 0.0,
            "+x is the face's left"
        );
    }
}

#[test]
fn ict_matches_its_files() {
    let Some(dir) = faces("ict") else { return };
    let m = ict::read_model(&dir).unwrap();
    assert_eq!(m.neutral.len(), 3 * 9409);
    assert_eq!(m.quads.len(), 9230);
    assert_eq!((m.identity.len(), m.expressions.len()), (100, 53));
    assert_eq!(m.expression_names[45], "mouthSmile_L");
    // The landmark list printed in the model's README.
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let line = readme
        .lines()
        .find(|l| l.trim_start().starts_with("1225, 1888"))
        .expect("README landmark list");
    let listed: Vec<usize> = line.split(',').map(|s| s.trim().parse().unwrap()).collect();
    assert_eq!(m.landmarks68, listed);

    let model = ict::shape_model_from(&m);
    let f = &model.features;
    assert_eq!(f.vertex(fp("8.3")), Some(listed[54]));
    assert_eq!(f.vertex(fp("8.1")), Some(0), "ibug 52 is vertex 0");
    assert_eq!(f.vertex(fp("9.3")), Some(4857));
    // cm -> mm, and ICT's `_L` shapes act on +x (the face's left).
    assert!((model.mean[3 * 4857 + 2] - 10.0 * m.neutral[3 * 4857 + 2]).abs() < 1e-9);
    let smile = model
        .shapes
        .iter()
        .find(|s| s.name == "mouthSmile_L")
        .unwrap();
    let moved = (0..9409).max_by(|&a, &b| {
        let n = |i: usize| {
            smile.delta[3 * i..3 * i + 3]
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
        };
        n(a).total_cmp(&n(b))
    });
    assert!(model.mean[3 * moved.unwrap()] > 0.0);
    for p in ["10.1", "10.2", "10.3", "10.4"] {
        assert!(
            f.get(fp(p)).unwrap().estimated,
            "ears are placed geometrically"
        );
    }
}

/// FAPU of FAPs 3..=64 in the MPEG-4 table (../shared/reference/mpeg4-fap.md section 2).
fn table_fapu(fap: u8) -> &'static str {
    match fap {
        3..=5 | 8..=14 | 16..=18 => "MNS",
        6 | 7 | 15 | 53 | 54 => "MW",
        19..=22 | 29 | 30 => "IRISD",
        23..=26 => "AU",
        27 | 28 | 37..=40 => "ES",
        31..=36 | 41 | 42 | 61..=64 => "ENS",
        51 | 52 | 55..=60 => "MNS",
        _ => "?",
    }
}

#[test]
fn candide_matches_its_file_and_the_fap_table() {
    let Some(dir) = faces("candide") else { return };
    let m = candide::read_model(&dir).unwrap();
    assert_eq!((m.vertices.len(), m.triangles.len()), (113, 184));
    assert_eq!(
        (m.action_units.len(), m.fap_units.len(), m.shape_units.len()),
        (11, 54, 14)
    );
    assert_eq!(m.vertices[10], [0.0, -0.852, 0.063]);
    let open_jaw = &m.fap_units[0];
    assert_eq!((open_jaw.fap, open_jaw.name.as_str()), (3, "open_jaw"));
    assert_eq!(open_jaw.displacements[0], (10, [0.0, -1.0, 0.0]));
    // Every tag agrees with the MPEG-4 table except shift_jaw (CANDIDE: MNS, table: MW);
    // the eyeball units (23-30) carry no tag.
    for u in &m.fap_units {
        match (u.fap, u.fapu.as_deref()) {
            (23..=30, tag) => assert_eq!(tag, None, "FAP {}", u.fap),
            (15, Some(tag)) => assert_eq!((tag, table_fapu(15)), ("MNS", "MW")),
            (fap, Some(tag)) => assert_eq!(tag, table_fapu(fap), "FAP {fap} {}", u.name),
            (fap, None) => panic!("FAP {fap} untagged"),
        }
    }
    // Feature points from the units: each FAP's point is the vertex its unit moves most.
    let f = candide::features(&m);
    for (p, v) in [
        ("2.1", 10),
        ("2.2", 87),
        ("2.3", 40),
        ("8.3", 31),
        ("8.4", 64),
        ("3.1", 21),
        ("4.1", 17),
        ("9.3", 5),
    ] {
        assert_eq!(
            f.get(fp(p)).map(|e| (e.vertex, e.estimated)),
            Some((v, false)),
            "{p}"
        );
    }
    assert!(
        f.get(fp("3.5")).unwrap().estimated,
        "no pupil-centre vertex"
    );
    // FAPU from the neutral mesh (mm at 100 mm per CANDIDE unit).
    let mean: Vec<f64> = m
        .vertices
        .iter()
        .flatten()
        .map(|x| x * candide::MM_PER_UNIT)
        .collect();
    let d = fapstream::fap::FapuDistances::measure(&mean, &f).unwrap();
    assert!(
        (d.mw0 - 49.2).abs() < 1e-9 && (d.irisd0 - 8.2).abs() < 1e-9,
        "{d:?}"
    );
    assert!((d.mns0 - 19.6).abs() < 1e-9, "{d:?}");
    assert!(
        d.es0 > 60.0 && d.es0 < 72.0 && d.ens0 > 30.0 && d.ens0 < 45.0,
        "{d:?}"
    );
    // A FAP unit shape moves its vertex FAPU mm per unit value.
    let model = import::load_model(ModelKind::Candide, &dir, &FapuLengths).unwrap();
    let s = model
        .shapes
        .iter()
        .find(|s| s.name == "stretch_l_cornerlip_o")
        .unwrap();
    assert!((s.delta[3 * 31] - d.mw0 / 1024.0).abs() < 1e-12);
    // The file mixes windings; the import turns every triangle outward (here: mostly +z).
    let facing = model
        .topology
        .iter()
        .filter(|t| {
            let v = |i: u32| m.vertices[i as usize];
            let (a, b, c) = (v(t[0]), v(t[1]), v(t[2]));
            (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]) > 0.0
        })
        .count();
    assert!(facing > 150, "{facing} of 184 triangles face the viewer");
}

fn cos_dist(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    1.0 - dot / (na * nb).max(1e-300)
}

fn check_sequences(kind: ModelKind, dir: &Path) {
    let model = import::load_model(kind, dir, &FapuLengths).unwrap();
    let ex: Vec<String> = import::default_expressions(&model)
        .into_iter()
        .take(2)
        .collect();
    let opts = FromModelOptions {
        people: 2,
        expressions: Some(ex.clone()),
        frames: 12,
        seed: 7,
        head_motion: true,
        ..Default::default()
    };
    let d = import::build_from_model(&model, &opts, |_| {}).unwrap();
    assert_eq!(d.sequences.len(), 4);
    assert_eq!(d.people(), ["p0", "p1"]);
    assert_eq!(d.expressions(), ex);
    for s in &d.sequences {
        let f = s.frames.frames();
        assert_eq!(f.len(), 12);
        // Frame 0 is exactly the person's neutral; the last frame is neutral again.
        let other = d.sequence(&s.person, &ex[1]).unwrap();
        assert_eq!(f[0], other.frames.frames()[0]);
        assert_eq!(f[11], f[0]);
        let poses = s.frames.head_pose.as_ref().unwrap();
        assert_eq!(poses[0], nalgebra::Matrix4::identity());
        // Moves, and not along one straight line (nonlinear in time).
        let disp: Vec<Vec<f64>> = f
            .iter()
            .map(|x| x.iter().zip(&f[0]).map(|(a, b)| a - b).collect())
            .collect();
        let norms: Vec<f64> = disp
            .iter()
            .map(|d| d.iter().map(|x| x * x).sum::<f64>().sqrt())
            .collect();
        let peak = (0..12)
            .max_by(|&a, &b| norms[a].total_cmp(&norms[b]))
            .unwrap();
        assert!(
            norms[peak] > 1.0,
            "{kind:?} {} {}: peak {}",
            s.person,
            s.expression,
            norms[peak]
        );
        let bend = (1..11)
            .filter(|&t| norms[t] > 0.05 * norms[peak])
            .map(|t| cos_dist(&disp[t], &disp[peak]))
            .fold(0.0, f64::max);
        assert!(bend > 1e-4, "{kind:?}: trajectory is a straight line");
    }
    // People differ; the same seed gives the same data and person 0 does not depend on
    // how many people are asked for; another seed gives other people.
    assert_ne!(
        d.sequences[0].frames.frames()[0],
        d.sequences[2].frames.frames()[0]
    );
    let one = FromModelOptions {
        people: 1,
        ..opts.clone()
    };
    let again = import::build_from_model(&model, &one, |_| {}).unwrap();
    assert_eq!(again.sequences[..], d.sequences[..2]);
    let other = FromModelOptions { seed: 8, ..one };
    let other = import::build_from_model(&model, &other, |_| {}).unwrap();
    assert_ne!(
        other.sequences[0].frames.frames()[0],
        d.sequences[0].frames.frames()[0]
    );
    // Saved and loaded back as a dataset directory.
    let tmp = tempfile::tempdir().unwrap();
    d.save(tmp.path()).unwrap();
    let back = Dataset::load(tmp.path()).unwrap();
    assert_eq!(back.features, d.features);
    assert_eq!(back.topology, model.topology);
    assert_eq!(back.n_vertices(), model.n_vertices());
    assert!(back.sequences[3].frames.head_pose.is_some());
}

#[test]
fn sfm_sequences() {
    let Some(dir) = faces("sfm") else { return };
    check_sequences(ModelKind::Sfm, &dir);
}

#[test]
fn ict_sequences() {
    let Some(dir) = faces("ict") else { return };
    check_sequences(ModelKind::Ict, &dir);
}

#[test]
fn candide_sequences_and_expression_lists() {
    let Some(dir) = faces("candide") else { return };
    check_sequences(ModelKind::Candide, &dir);
    let names = import::list_expressions(ModelKind::Candide, &dir, &FapuLengths).unwrap();
    for e in [
        "smile", "surprise", "anger", "sadness", "jaw_drop", "open_jaw",
    ] {
        assert!(names.iter().any(|n| n == e), "{e} missing from {names:?}");
    }
    let opts = FromModelOptions {
        people: 1,
        expressions: Some(vec!["grin".into()]),
        ..Default::default()
    };
    let e = import::build_dataset(ModelKind::Candide, &dir, &FapuLengths, &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"grin\"") && e.contains("smile"), "{e}");
    let opts = FromModelOptions {
        frames: 5,
        ..Default::default()
    };
    assert!(
        import::build_dataset(ModelKind::Candide, &dir, &FapuLengths, &opts)
            .unwrap_err()
            .to_string()
            .contains("at least 8")
    );
}

#[test]
fn missing_model_files_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    for kind in [ModelKind::Sfm, ModelKind::Ict, ModelKind::Candide] {
        let e = import::load_model(kind, tmp.path(), &FapuLengths)
            .unwrap_err()
            .to_string();
        assert!(e.contains(tmp.path().to_str().unwrap()), "{e}");
    }
    std::fs::write(
        tmp.path().join("candide3.wfm"),
        "# VERTEX LIST:\n2\n0 0 0\n0 x 0\n",
    )
    .unwrap();
    let e = import::load_model(ModelKind::Candide, tmp.path(), &FapuLengths)
        .unwrap_err()
        .to_string();
    assert!(e.contains("candide3.wfm") && e.contains("line 4"), "{e}");
}
