//! MPEG-4 feature points on the built-in layout. Lip and eyelid points sit on the slit
//! copies (so inner upper and lower lip are distinct vertices), pupils on the eyeball front
//! poles; the rest are the grid nodes nearest to their anatomical place on person 0.

use super::identity::Identity;
use super::layout::{Layout, N_COLS, N_ROWS, layout};
use super::shape::{brow_line, frame, lip_height, neutral_vertices, node_params};
use crate::face::features::{FeatureMap, FeaturePoint};

/// The feature map shared by every built-in person.
/// Long (about 105 lines): a table, one line per MPEG-4 feature point placed on the
/// built-in mesh.
pub(crate) fn features() -> FeatureMap {
    let lay = layout();
    let id = Identity::of(0);
    let fr = frame(&id);
    let v = neutral_vertices(&id);
    let mut m = FeatureMap::new();
    let mut put = |g: u8, i: u8, vertex: usize| m.insert(FeaturePoint::new(g, i), vertex, false);
    let mid = N_COLS / 2;
    let (mr, (c0, c1)) = (lay.mouth_row, lay.mouth_cols);
    let near = |x: f64, y: f64| nearest_front(lay, &v, x, y);
    let my = fr.mouth_y;
    let nb = fr.nose_base_y;
    let es = id.eye_half_sep;
    let ew = id.eye_half_width;
    // Group 2: inner lips, chin, jaw.
    put(2, 1, near(0.0, fr.chin_y));
    put(2, 2, lay.upper(mr, mid));
    put(2, 3, lay.lower(mr, mid));
    put(2, 4, lay.upper(mr, c1));
    put(2, 5, lay.upper(mr, c0));
    put(2, 6, lay.upper(mr, (mid + c1) / 2));
    put(2, 7, lay.upper(mr, (mid + c0).div_ceil(2)));
    put(2, 8, lay.lower(mr, (mid + c1) / 2));
    put(2, 9, lay.lower(mr, (mid + c0).div_ceil(2)));
    put(2, 10, near(0.0, fr.chin_y + 13.0));
    put(2, 11, near(13.0, fr.chin_y + 6.0));
    put(2, 12, near(-13.0, fr.chin_y + 6.0));
    let jaw = [id.jaw_half_width * 0.97, my - 14.0, fr.jaw_hinge[2] + 15.0];
    put(2, 13, nearest_3d(lay, &v, jaw));
    put(2, 14, nearest_3d(lay, &v, [-jaw[0], jaw[1], jaw[2]]));
    // Group 3: eyes. eye_cols[1] is the left eye (x > 0).
    let er = lay.eye_row;
    let centre = |e: usize| (lay.eye_cols[e].0 + lay.eye_cols[e].1) / 2;
    put(3, 1, lay.upper(er, centre(1)));
    put(3, 2, lay.upper(er, centre(0)));
    put(3, 3, lay.lower(er, centre(1)));
    put(3, 4, lay.lower(er, centre(0)));
    put(3, 5, lay.eye_start[1]);
    put(3, 6, lay.eye_start[0]);
    put(3, 7, lay.upper(er, lay.eye_cols[1].1));
    put(3, 8, lay.upper(er, lay.eye_cols[0].1));
    put(3, 11, lay.upper(er, lay.eye_cols[1].0));
    put(3, 12, lay.upper(er, lay.eye_cols[0].0));
    let lo = -0.45 * id.eye_open - 4.0;
    let hi = 0.55 * id.eye_open + 5.0;
    put(3, 9, near(es, lo));
    put(3, 10, near(-es, lo));
    put(3, 13, near(es, hi));
    put(3, 14, near(-es, hi));
    // Group 4: brows (inner, highest, outer).
    for (k, bx) in [(1u8, -0.75), (3, 0.15), (5, 1.0)] {
        let x = es + bx * (ew + 6.0);
        let y = brow_line(&id, bx);
        put(4, k, near(x, y));
        put(4, k + 1, near(-x, y));
    }
    // Group 5: cheeks and cheekbones.
    put(5, 1, near(es + 8.0, -35.0));
    put(5, 2, near(-es - 8.0, -35.0));
    put(5, 3, near(es + 13.0, -22.0));
    put(5, 4, near(-es - 13.0, -22.0));
    // Group 8: outer lips.
    put(8, 1, near(0.0, my + lip_height(&id, 0.0, true)));
    put(8, 2, near(0.0, my - lip_height(&id, 0.0, false)));
    put(8, 3, lay.upper(mr, c1 + 1));
    put(8, 4, lay.upper(mr, c0 - 1));
    let hx = id.mouth_half_width * 0.5;
    put(8, 5, near(hx, my + lip_height(&id, hx, true)));
    put(8, 6, near(-hx, my + lip_height(&id, hx, true)));
    put(8, 7, near(hx, my - lip_height(&id, hx, false)));
    put(8, 8, near(-hx, my - lip_height(&id, hx, false)));
    put(8, 9, near(-5.0, my + lip_height(&id, 5.0, true)));
    put(8, 10, near(5.0, my + lip_height(&id, 5.0, true)));
    // Group 9: nose.
    let nw = id.nose_half_width;
    put(9, 1, near(nw, nb + 3.0));
    put(9, 2, near(-nw, nb + 3.0));
    put(9, 3, nose_tip(lay, &v, nb));
    put(9, 4, near(-nw + 4.0, nb + 0.5));
    put(9, 5, near(nw - 4.0, nb + 0.5));
    put(9, 6, near(-6.0, 2.0));
    put(9, 7, near(6.0, 2.0));
    put(9, 12, near(0.0, 0.4 * nb));
    put(9, 13, near(7.0, 0.45 * nb));
    put(9, 14, near(-7.0, 0.45 * nb));
    put(9, 15, near(0.0, nb));
    // Group 10: ears, found by (angle, height) on the side of the head.
    let ear_c = std::f64::consts::FRAC_PI_2 + 0.1;
    let cy = nb + 30.0;
    let ears = [
        (1u8, 0.0, 27.0),
        (3, 0.15, 0.0),
        (5, 0.0, -27.0),
        (7, -0.13, -18.0),
        (9, -0.13, 18.0),
    ];
    for (k, dphi, dy) in ears {
        put(10, k, nearest_side(&id, ear_c + dphi, cy + dy));
        put(10, k + 1, nearest_side(&id, -(ear_c + dphi), cy + dy));
    }
    // Group 11: hairline.
    put(11, 1, near(0.0, 72.0));
    put(11, 2, near(-48.0, 58.0));
    put(11, 3, near(48.0, 58.0));
    m.insert(FeaturePoint::new(11, 4), lay.apex(), true);
    m
}

/// The front grid vertex nearest to (x, y) in the front projection.
fn nearest_front(lay: &Layout, v: &[[f64; 3]], x: f64, y: f64) -> usize {
    let mut best = (usize::MAX, f64::INFINITY);
    for r in 0..N_ROWS {
        for c in 0..N_COLS {
            if lay.cols[c].abs() > 1.1 {
                continue;
            }
            for i in [lay.upper(r, c), lay.lower(r, c)] {
                let d = (v[i][0] - x).powi(2) + (v[i][1] - y).powi(2);
                if d < best.1 {
                    best = (i, d);
                }
            }
        }
    }
    best.0
}

fn nearest_3d(lay: &Layout, v: &[[f64; 3]], p: [f64; 3]) -> usize {
    let mut best = (0, f64::INFINITY);
    for (i, q) in v.iter().enumerate().take(lay.n_grid_vertices()) {
        let d = (0..3).map(|k| (q[k] - p[k]).powi(2)).sum::<f64>();
        if d < best.1 {
            best = (i, d);
        }
    }
    best.0
}

/// The midline vertex that projects furthest forward between the eyes and the nose base.
fn nose_tip(lay: &Layout, v: &[[f64; 3]], nb: f64) -> usize {
    let mid = N_COLS / 2;
    let mut best = (lay.upper(0, mid), f64::NEG_INFINITY);
    for r in 0..N_ROWS {
        let i = lay.upper(r, mid);
        if v[i][1] > nb && v[i][1] < 0.0 && v[i][2] > best.1 {
            best = (i, v[i][2]);
        }
    }
    best.0
}

/// The grid node nearest to (angle, height) on the head's side.
fn nearest_side(id: &Identity, phi: f64, y: f64) -> usize {
    let lay = layout();
    let mut best = (0, f64::INFINITY);
    for r in 0..N_ROWS {
        for c in 0..N_COLS {
            let (p, yy) = node_params(id, r, c);
            let d = ((p - phi) * 70.0).powi(2) + (yy - y).powi(2);
            if d < best.1 {
                best = (lay.upper(r, c), d);
            }
        }
    }
    best.0
}
