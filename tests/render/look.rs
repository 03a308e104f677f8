//! How the built-in face looks: a rounded skull in the three-quarter view (measured on its
//! silhouette) and smooth skin under the lips (measured on the mesh).

use fapstream::face::builtin;
use fapstream::face::{FeaturePoint, Mesh};
use fapstream::render::{BACKGROUND, Image, View, render_mesh};

/// Per row of `img`: the leftmost and rightmost pixel that is not background.
fn silhouette(img: &Image) -> Vec<Option<(u32, u32)>> {
    (0..img.height)
        .map(|y| {
            let ink: Vec<u32> = (0..img.width)
                .filter(|&x| img.get(x, y) != Some(BACKGROUND))
                .collect();
            Some((*ink.first()?, *ink.last()?))
        })
        .collect()
}

#[test]
fn the_three_quarter_skull_is_rounded_at_the_top_and_back() {
    for person in [0, 3, 6] {
        let img = render_mesh(&builtin::neutral(person), View::ThreeQuarter, 320, 320);
        let rows = silhouette(&img);
        let top = rows.iter().position(Option::is_some).unwrap();
        let bottom = rows.iter().rposition(Option::is_some).unwrap();
        let height = (bottom - top) as f64;
        let spans: Vec<(u32, u32)> = rows.iter().flatten().copied().collect();
        let widest = spans.iter().map(|s| s.1 - s.0).max().unwrap() as f64;
        let back = spans.iter().map(|s| s.1).max().unwrap() as f64;
        let at = |fraction: f64| rows[top + (fraction * height) as usize].unwrap();
        // A flat, cylindrical skull is nearly full width a few per cent below its top, and
        // its back corner is square (the back edge reaches its furthest point up there).
        let (l, r) = at(0.05);
        let width = f64::from(r - l) / widest;
        assert!(
            width < 0.7,
            "p{person}: 5 % below the top the head is {width:.2} of its width"
        );
        for (fraction, inset) in [(0.05, 0.1), (0.1, 0.05)] {
            let (_, r) = at(fraction);
            let inward = (back - f64::from(r)) / widest;
            assert!(
                inward > inset,
                "p{person}: the back of the skull is square: {inward:.2} in at {fraction}"
            );
        }
    }
}

#[test]
fn the_skin_under_the_lips_is_smooth_across() {
    let features = builtin::features();
    let vertex = |s: &str| features.vertex(s.parse::<FeaturePoint>().unwrap()).unwrap();
    for person in [0, 2, 5] {
        let m: Mesh = builtin::neutral(person);
        let lip_bottom = m.vertices[vertex("8.2")];
        let corner = m.vertices[vertex("8.4")][0].abs();
        // (The rippled skin this replaced had ridges of about 1 mm, two grid columns apart.)
        // Each vertex's neighbours along its row (same height, left and right).
        let mut row_neighbours = vec![Vec::new(); m.vertices.len()];
        for poly in &m.polygons {
            for (k, &a) in poly.iter().enumerate() {
                let b = poly[(k + 1) % poly.len()];
                let (pa, pb) = (m.vertices[a as usize], m.vertices[b as usize]);
                if (pa[1] - pb[1]).abs() < 0.05 {
                    row_neighbours[a as usize].push(b as usize);
                    row_neighbours[b as usize].push(a as usize);
                }
            }
        }
        let mut worst = (0.0f64, [0.0; 3]);
        for (i, p) in m.vertices.iter().enumerate() {
            let below = lip_bottom[1] - p[1];
            if !(1.0..14.0).contains(&below) || p[0].abs() > 0.8 * corner {
                continue;
            }
            let mut n = row_neighbours[i].clone();
            n.sort_unstable();
            n.dedup();
            let [a, b] = n[..] else { continue };
            let ripple = (p[2] - (m.vertices[a][2] + m.vertices[b][2]) / 2.0).abs();
            if ripple > worst.0 {
                worst = (ripple, *p);
            }
        }
        assert!(
            worst.0 < 0.3,
            "p{person}: a ridge of {:.2} mm under the lips at {:?}",
            worst.0,
            worst.1
        );
    }
}
