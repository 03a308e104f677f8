//! The FAP table against the reference text and against CANDIDE-3's FAPU-tagged FAP units;
//! FAPU measured on CANDIDE-3.

use std::collections::BTreeMap;

use fapstream::face::{FeatureMap, FeaturePoint};
use fapstream::fap::{Axis, Fapu, FapuError, FapuKind, MotionKind};
use fapstream::fap::{FAPS, GROUP_BOUNDS, by_name, fap, group_members};
use fapstream::fap::{FDP_POINTS, GROUP_SIZES, is_defined};

const REFERENCE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/reference/mpeg4-fap.md"
);
const CANDIDE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../shared/data/faces/candide/candide3.wfm"
);

#[test]
fn table_shape_names_twins_and_groups() {
    assert_eq!(FAPS.len(), 68);
    for (i, f) in FAPS.iter().enumerate() {
        assert_eq!(usize::from(f.number), i + 1);
        assert_eq!(fap(i + 1).map(|x| x.number), Some(f.number));
        assert_eq!(by_name(f.name).map(|x| x.number), Some(f.number));
        assert_eq!(
            by_name(&f.name.to_uppercase()).map(|x| x.number),
            Some(f.number)
        );
        assert!(f.sign == 1.0 || f.sign == -1.0);
        let g = usize::from(f.group);
        assert!(
            (GROUP_BOUNDS[g - 1] + 1..=GROUP_BOUNDS[g]).contains(&(i + 1)),
            "FAP {}",
            f.number
        );
        if let Some(t) = f.twin {
            let tw = fap(usize::from(t)).unwrap();
            assert_eq!(tw.twin, Some(f.number), "twin of {}", f.name);
            assert_eq!(
                (tw.unit, tw.group, tw.quant_step),
                (f.unit, f.group, f.quant_step)
            );
            let side = |n: &str| match (
                n.contains("_l_") || n.contains("_lm"),
                n.contains("_r_") || n.contains("_rm"),
            ) {
                (true, false) => Some('l'),
                (false, true) => Some('r'),
                _ => None,
            };
            assert!(
                side(f.name).is_some() && side(f.name) != side(tw.name),
                "{} / {}",
                f.name,
                tw.name
            );
        }
        if let Some(p) = f.feature_point {
            assert!(is_defined(p), "FAP {} moves undefined point {p}", f.number);
        }
        assert_eq!(f.is_high_level(), f.number <= 2);
        assert_eq!(f.motion == MotionKind::Rotation, f.unit == FapuKind::Au);
    }
    assert!(fap(0).is_none() && fap(69).is_none());
    assert_eq!(by_name("stretch_l_corner").map(|f| f.number), Some(6));
    assert_eq!(by_name("thrust_r_eyebal").map(|f| f.number), Some(28));
    assert!(by_name("no_such_fap").is_none());
    assert_eq!(group_members(7).collect::<Vec<_>>(), vec![48, 49, 50]);
    assert_eq!(FAPS[48].direction(), [0.0, 1.0, 0.0]); // head yaw about +y
    assert_eq!(FAPS[2].direction(), [0.0, -1.0, 0.0]); // open_jaw moves 2.1 down
}

#[test]
fn feature_points_of_groups_2_to_11() {
    assert_eq!(FDP_POINTS.len(), 84);
    for (k, &size) in GROUP_SIZES.iter().enumerate() {
        let g = k as u8 + 2;
        let idx: Vec<u8> = FDP_POINTS
            .iter()
            .filter(|p| p.point.group == g)
            .map(|p| p.point.index)
            .collect();
        assert_eq!(idx, (1..=size as u8).collect::<Vec<_>>(), "group {g}");
    }
    assert!(FDP_POINTS.iter().all(|p| !p.description.is_empty()));
}

fn cell_unit(s: &str) -> Option<FapuKind> {
    Some(match s {
        "IRISD" => FapuKind::Irisd,
        "ES" => FapuKind::Es,
        "ENS" => FapuKind::Ens,
        "MNS" => FapuKind::Mns,
        "MW" => FapuKind::Mw,
        "AU" => FapuKind::Au,
        _ => return None,
    })
}

/// Where a positive rotation about `axis` moves a probe point: the point in front of the
/// pivot (0, 0, 1), or for rotations about z the top of the head (0, 1, 0): axis x probe.
fn moved_probe(axis: [f64; 3]) -> [f64; 3] {
    let p = if axis[2] != 0.0 {
        [0.0, 1.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    [
        axis[1] * p[2] - axis[2] * p[1],
        axis[2] * p[0] - axis[0] * p[2],
        axis[0] * p[1] - axis[1] * p[0],
    ]
}

/// Every column of the reference's §2 table agrees with the table in code.
#[test]
fn table_agrees_with_the_reference_text() {
    let Ok(text) = std::fs::read_to_string(REFERENCE) else {
        eprintln!("SKIPPED: ../shared/reference/mpeg4-fap.md not found");
        return;
    };
    let mut rows = 0;
    for line in text.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 14 {
            continue;
        }
        let Ok(n) = cells[1].parse::<usize>() else {
            continue;
        };
        if !(3..=68).contains(&n) || cells[2].parse::<f64>().is_ok() || cells[2].contains('–') {
            continue;
        }
        let f = fap(n).unwrap();
        assert_eq!(cells[2], f.name, "FAP {n} name");
        assert_eq!(cells[4].parse::<u8>().ok(), Some(f.group), "FAP {n} group");
        let fp = cells[5]
            .trim_end_matches('*')
            .split(',')
            .next()
            .unwrap_or("");
        assert_eq!(
            fp.parse::<FeaturePoint>().ok(),
            f.feature_point,
            "FAP {n} FDP"
        );
        assert_eq!(cell_unit(cells[6]), Some(f.unit), "FAP {n} unit");
        assert_eq!(cells[7] == "B", f.bidirectional, "FAP {n} U/B");
        let dir = f.direction();
        let want = match cells[8] {
            "down" => Some([0.0, -1.0, 0.0]),
            "up" => Some([0.0, 1.0, 0.0]),
            "left" => Some([1.0, 0.0, 0.0]),
            "right" => Some([-1.0, 0.0, 0.0]),
            "forward" => Some([0.0, 0.0, 1.0]),
            _ => None, // "growing", "concave upward"
        };
        if let Some(want) = want {
            if f.motion == MotionKind::Translation {
                assert_eq!(dir, want, "FAP {n} direction");
            } else {
                assert_eq!(moved_probe(dir), want, "FAP {n} rotation sense");
            }
        }
        assert_eq!(
            cells[9].parse::<u16>().ok(),
            Some(f.quant_step),
            "FAP {n} QP"
        );
        let range = |c: &str| c.trim_start_matches('±').parse::<u16>().ok();
        assert_eq!(range(cells[10]), Some(f.i_range), "FAP {n} I-range");
        assert_eq!(range(cells[11]), Some(f.p_range), "FAP {n} P-range");
        assert_eq!(cells[12].parse::<u8>().ok(), f.twin, "FAP {n} twin");
        rows += 1;
    }
    assert_eq!(rows, 66);
}

/// CANDIDE-3: vertices and FAP units (number -> (unit tag, [(vertex, dx, dy, dz)])).
type FapUnit = (Option<String>, Vec<(usize, [f64; 3])>);

struct Candide {
    vertices: Vec<[f64; 3]>,
    faps: BTreeMap<usize, FapUnit>,
}

fn nums(line: &str) -> Vec<f64> {
    line.split_whitespace()
        .filter_map(|t| t.parse().ok())
        .collect()
}

fn parse_candide(text: &str) -> Candide {
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let mut i = lines
        .iter()
        .position(|l| l.starts_with("# VERTEX LIST"))
        .unwrap()
        + 1;
    let n = lines[i].parse::<usize>().unwrap();
    let vertices: Vec<[f64; 3]> = lines[i + 1..i + 1 + n]
        .iter()
        .map(|l| {
            let v = nums(l);
            [v[0], v[1], v[2]]
        })
        .collect();
    let mut faps = BTreeMap::new();
    i += 1 + n;
    while i < lines.len() {
        let l = lines[i];
        i += 1;
        if l.starts_with("# FAPs not implemented") || l.starts_with("# SHAPE UNITS") {
            break;
        }
        let Some(rest) = l.strip_prefix("# FAP") else {
            continue;
        };
        let Some(num) = rest
            .split_whitespace()
            .next()
            .and_then(|t| t.parse::<usize>().ok())
        else {
            continue;
        };
        let mut unit = None;
        if let Some(u) = lines[i].strip_prefix("# ") {
            unit = Some(u.trim().to_string());
            i += 1;
        }
        let count = lines[i].parse::<usize>().unwrap();
        i += 1;
        let entries = lines[i..i + count]
            .iter()
            .map(|l| {
                let v = nums(l);
                (v[0] as usize, [v[1], v[2], v[3]])
            })
            .collect();
        i += count;
        faps.insert(num, (unit, entries));
    }
    Candide { vertices, faps }
}

fn candide() -> Option<Candide> {
    match std::fs::read(CANDIDE) {
        Ok(b) => Some(parse_candide(&String::from_utf8_lossy(&b))),
        Err(_) => {
            eprintln!("SKIPPED: ../shared/data/faces/candide/candide3.wfm not found");
            None
        }
    }
}

#[test]
fn units_and_directions_agree_with_candide_fap_units() {
    let Some(c) = candide() else { return };
    assert_eq!(c.vertices.len(), 113);
    assert_eq!(c.faps.len(), 54);
    let mut unit_disagreements = Vec::new();
    let mut direction_disagreements = Vec::new();
    for (&n, (unit, entries)) in &c.faps {
        let f = fap(n).unwrap();
        if let Some(u) = unit
            && cell_unit(u) != Some(f.unit)
        {
            unit_disagreements.push(n);
        }
        if n == 29 || n == 30 {
            continue; // pupil dilation: radial vectors, no single direction
        }
        // The first listed vertex moves along the FAP's direction of positive motion.
        let d = entries[0].1;
        let axis = (0..3)
            .max_by(|&a, &b| d[a].abs().total_cmp(&d[b].abs()))
            .unwrap();
        let dir = f.direction();
        let want = if f.motion == MotionKind::Translation {
            dir
        } else {
            moved_probe(dir) // the pupil in front of the eyeball centre
        };
        let mut got = [0.0; 3];
        got[axis] = d[axis].signum();
        if got != want {
            direction_disagreements.push(n);
        }
    }
    // CANDIDE moves the chin boss down for depress_chin (18); MPEG-4 (and the reference)
    // define its positive motion as upward (the compressed chin of sadness).
    assert_eq!(direction_disagreements, vec![18]);
    // The one disagreement: CANDIDE tags shift_jaw (15) with MNS; MPEG-4 players and the
    // reference use MW (a sideways motion measured by the mouth width).
    assert_eq!(unit_disagreements, vec![15]);
    assert_eq!(fap(15).unwrap().unit, FapuKind::Mw);
    assert_eq!(fap(15).unwrap().axis, Axis::X);
}

/// The feature-point map of CANDIDE-3 implied by its FAP units, with the pupil centres
/// (the mean of each pupil's four vertices) appended as two extra vertices.
fn candide_features(c: &Candide) -> (Vec<f64>, FeatureMap) {
    let mut flat: Vec<f64> = c.vertices.iter().flatten().copied().collect();
    let mut map = FeatureMap::new();
    let first = |n: usize| c.faps[&n].1[0].0;
    for (n, p) in [
        (19, (3, 1)),
        (20, (3, 2)),
        (21, (3, 3)),
        (22, (3, 4)),
        (4, (2, 2)),
    ] {
        map.insert(FeaturePoint::new(p.0, p.1), first(n), false);
    }
    for (n, p) in [(53, (8, 3)), (54, (8, 4)), (3, (2, 1)), (63, (9, 3))] {
        map.insert(FeaturePoint::new(p.0, p.1), first(n), false);
    }
    // 9.15, the bottom middle of the nose: vertex 6, on the mid-line between the nose tip
    // (5, moved by raise_nose) and the outer upper lip (7, moved by lower_t_midlip_o).
    assert_eq!(first(63), 5);
    assert_eq!(first(51), 7);
    map.insert(FeaturePoint::new(9, 15), 6, false);
    for (n, p) in [(23, (3, 5)), (24, (3, 6))] {
        let pts = &c.faps[&n].1;
        let mut centre = [0.0; 3];
        for (v, _) in pts {
            for (a, x) in centre.iter_mut().zip(c.vertices[*v]) {
                *a += x / pts.len() as f64;
            }
        }
        map.insert(FeaturePoint::new(p.0, p.1), flat.len() / 3, true);
        flat.extend_from_slice(&centre);
    }
    (flat, map)
}

#[test]
fn fapu_on_candide_agrees_with_its_fapu_tagged_units() {
    let Some(c) = candide() else { return };
    let (flat, map) = candide_features(&c);
    let fapu = Fapu::from_neutral(&flat, &map).unwrap();
    let d = fapu.distances;
    // Symmetric model: the two eyes give the same IRISD0.
    let y = |v: usize| c.vertices[v][1];
    assert!((y(21) - y(22) - (y(54) - y(55))).abs() < 1e-9);
    // Human proportions (CANDIDE units are arbitrary; ratios are not).
    let ratio = |a: f64, b: f64| a / b;
    assert!((0.9..1.8).contains(&ratio(d.es0, d.mw0)), "{d}");
    assert!((0.4..1.1).contains(&ratio(d.ens0, d.es0)), "{d}");
    assert!((0.15..0.7).contains(&ratio(d.mns0, d.ens0)), "{d}");
    assert!((0.05..0.4).contains(&ratio(d.irisd0, d.es0)), "{d}");
    // CANDIDE's units are FAPU-tagged unit vectors: value x FAPU moves the vertex by that
    // much. 1024 IRISD of close_t_l_eyelid (FAP 19) brings 3.1 down to the level of 3.3, and
    // 1024 MW of stretch_l_cornerlip_o plus stretch_r_cornerlip_o (53 + 54) doubles MW0.
    let (v19, d19) = c.faps[&19].1[0];
    let closed = c.vertices[v19][1] + 1024.0 * fapu.unit(FapuKind::Irisd) * d19[1];
    assert!((closed - y(22)).abs() < 1e-9, "{closed} vs {}", y(22));
    let (v53, d53) = c.faps[&53].1[0];
    let (v54, d54) = c.faps[&54].1[0];
    let w = 512.0 * fapu.unit(FapuKind::Mw);
    let wide = (c.vertices[v53][0] + w * d53[0]) - (c.vertices[v54][0] + w * d54[0]);
    assert!((wide - 2.0 * d.mw0).abs() < 1e-9);
    // Scaling the face scales every distance; AU does not change.
    let big: Vec<f64> = flat.iter().map(|x| x * 250.0).collect();
    let f2 = Fapu::from_neutral(&big, &map).unwrap();
    assert!((f2.distances.mns0 / d.mns0 - 250.0).abs() < 1e-9);
    assert!((fapu.retarget_factor(&f2, FapuKind::Mns) - 1.0 / 250.0).abs() < 1e-12);
    assert_eq!(f2.unit(FapuKind::Au), fapu.unit(FapuKind::Au));
    // Without the pupils, the error names exactly what is missing.
    let mut no_pupils = FeatureMap::new();
    for (p, v) in map.iter() {
        if p.group != 3 || p.index < 5 {
            no_pupils.insert(p, v.vertex, v.estimated);
        }
    }
    let err = Fapu::from_neutral(&flat, &no_pupils).unwrap_err();
    assert!(matches!(err, FapuError::MissingFeaturePoints(_)));
    assert_eq!(
        err.to_string(),
        "cannot measure FAPU: ES needs 3.5, 3.6; ENS needs 3.5"
    );
}
