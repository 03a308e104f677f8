//! The neutral shape of a built-in person: the layout's grid bent into a head (an elliptic
//! cross-section per height) with nose, lips, brows, eye sockets with lids, cheeks, chin and
//! ears added, and the two eyeballs.

use super::identity::Identity;
use super::layout::{EYE_LAT, EYE_LON, Layout, N_COLS, N_ROWS, layout};
use super::util::{bump, curve, linear, smoothstep};

/// Eyeball radius in mm.
pub(crate) const EYEBALL_RADIUS: f64 = 12.0;

/// How far the front of the eyeball lies behind the bare head surface, mm.
const EYE_SET_BACK: f64 = 5.5;

/// Where a person's main landmarks sit (mm), derived from the identity.
#[derive(Clone, Debug)]
pub(crate) struct Frame {
    /// Height of the mouth line.
    pub mouth_y: f64,
    /// Height of the bottom of the nose (9.15).
    pub nose_base_y: f64,
    /// Height of the bottom of the chin.
    pub chin_y: f64,
    /// Height of the brow middle.
    pub brow_y: f64,
    /// Eyeball centres `[right, left]`.
    pub eye_centre: [[f64; 3]; 2],
    /// Jaw hinge (temporomandibular joint), on the midline between the two joints.
    pub jaw_hinge: [f64; 3],
}

/// The person's landmark frame.
pub(crate) fn frame(id: &Identity) -> Frame {
    let nose_base_y = -id.nose_length;
    let mouth_y = nose_base_y - id.upper_lip_length;
    let chin_y = mouth_y - id.chin_length;
    // The eyeballs sit in their sockets, behind the brow ridge and the nose's bridge.
    let ez = base_z(id, id.eye_half_sep, 0.0) - EYE_SET_BACK - EYEBALL_RADIUS;
    Frame {
        mouth_y,
        nose_base_y,
        chin_y,
        brow_y: id.brow_height,
        eye_centre: [[-id.eye_half_sep, 0.0, ez], [id.eye_half_sep, 0.0, ez]],
        jaw_hinge: [0.0, nose_base_y + 18.0, -id.head_half_depth * 0.72],
    }
}

/// Half-width of the head at height `y`.
fn half_width(id: &Identity, y: f64) -> f64 {
    let f = frame_y(id);
    let w = id.face_half_width;
    curve(
        &[
            (f.2 - 25.0, id.jaw_half_width * 0.8),
            (f.2, id.jaw_half_width * 0.82),
            (f.1 - 12.0, id.jaw_half_width),
            (f.0, w * 0.97),
            (-20.0, w),
            (20.0, w * 0.96),
            (55.0, w * 0.93),
            (92.0, w * 0.74),
        ],
        y,
    )
}

/// (nose base, mouth, chin) heights.
fn frame_y(id: &Identity) -> (f64, f64, f64) {
    let nb = -id.nose_length;
    let m = nb - id.upper_lip_length;
    (nb, m, m - id.chin_length)
}

/// Midline depth of the head's front at height `y` (before the features).
fn front_z(id: &Identity, y: f64) -> f64 {
    let (nb, m, c) = frame_y(id);
    curve(
        &[
            (c - 25.0, -38.0),
            (c - 8.0, -14.0),
            (c + 2.0, -4.0),
            (m, 3.0),
            (nb, 2.0),
            (0.0, 0.0),
            (id.brow_height, 3.0),
            (50.0, -3.0),
            (92.0, -26.0),
        ],
        y,
    )
}

/// Base head surface depth at (x, y) on the front (no features).
fn base_z(id: &Identity, x: f64, y: f64) -> f64 {
    let a = half_width(id, y);
    let s = (x / a).clamp(-1.0, 1.0);
    let phi = s.asin();
    front_z(id, y) - id.head_half_depth * (1.0 - phi.cos())
}

/// The neutral mesh vertices of `id` in the layout's order.
pub(crate) fn neutral_vertices(id: &Identity) -> Vec<[f64; 3]> {
    let lay = layout();
    let fr = frame(id);
    let mut out = vec![[0.0; 3]; lay.n_vertices];
    for r in 0..N_ROWS {
        for c in 0..N_COLS {
            let up = grid_point(id, &fr, lay, r, c, Copy::Upper);
            out[lay.upper(r, c)] = up;
            if lay.is_slit(r, c) {
                out[lay.lower(r, c)] = grid_point(id, &fr, lay, r, c, Copy::Lower);
            }
        }
    }
    // The apex closes the dome's top ring at its centre, a little above it.
    let top = lay.upper(N_ROWS - 1, N_COLS / 2);
    let y_top = out[top][1];
    let (_, zc, _) = section(id, &fr, dome_start(&fr) + dome_rise(id, &fr));
    // The ring is at u = 1 of the dome's circle (k = sqrt(0.1)); the circle closes at
    // u = 1/sqrt(0.9), 5.4 % of the rise higher.
    out[lay.apex()] = [0.0, y_top + 0.054 * dome_rise(id, &fr) * DOME_SQUASH, zc];
    for (e, &start) in lay.eye_start.iter().enumerate() {
        eyeball(
            &fr.eye_centre[e],
            &mut out[start..start + super::layout::EYE_VERTICES],
        );
    }
    out
}

#[derive(Clone, Copy, PartialEq)]
enum Copy {
    Upper,
    Lower,
}

/// The person's height of reference row height `y_ref`.
fn warp_y(id: &Identity, fr: &Frame, lay: &Layout, y_ref: f64) -> f64 {
    let ym_ref = lay.rows[lay.mouth_row];
    let ye_ref = lay.rows[lay.eye_row];
    linear(
        &[
            (lay.rows[0], fr.chin_y - 22.0),
            (ym_ref - 45.0, fr.chin_y),
            (ym_ref - 20.0, fr.mouth_y - 0.45 * id.chin_length),
            (ym_ref, fr.mouth_y),
            (ym_ref + 20.0, fr.nose_base_y),
            (ye_ref, 0.0),
            (ye_ref + 16.0, fr.brow_y),
            (lay.rows[N_ROWS - 1], 92.0 + (fr.brow_y - 16.0) * 0.5),
        ],
        y_ref,
    )
}

/// The person's angle of reference column angle `phi_ref` at height `y`.
fn warp_phi(id: &Identity, fr: &Frame, lay: &Layout, phi_ref: f64, y: f64) -> f64 {
    let pm = lay.cols[lay.mouth_cols.1];
    let (ei, eo) = lay.eye_cols[1];
    let pmax = super::layout::PHI_MAX;
    let asin = |x: f64, yy: f64| (x / half_width(id, yy)).clamp(-0.99, 0.99).asin();
    let s = phi_ref.signum();
    let p = phi_ref.abs();
    let mouth = linear(
        &[
            (0.0, 0.0),
            (pm, asin(id.mouth_half_width, fr.mouth_y)),
            (pmax, pmax),
        ],
        p,
    );
    let eye = linear(
        &[
            (0.0, 0.0),
            (lay.cols[ei], asin(id.eye_half_sep - id.eye_half_width, 0.0)),
            (lay.cols[eo], asin(id.eye_half_sep + id.eye_half_width, 0.0)),
            (pmax, pmax),
        ],
        p,
    );
    let w = smoothstep(fr.mouth_y + 8.0, fr.nose_base_y + 10.0, y);
    s * (mouth + w * (eye - mouth))
}

fn grid_point(id: &Identity, fr: &Frame, lay: &Layout, r: usize, c: usize, copy: Copy) -> [f64; 3] {
    let y0 = warp_y(id, fr, lay, lay.rows[r]);
    let phi = warp_phi(id, fr, lay, lay.cols[c], y0);
    let a = half_width(id, y0);
    let x = a * phi.sin();
    // Open the eyes: lids move apart along the slit; nearby rows follow.
    let mut y = y0;
    for (e, ec) in fr.eye_centre.iter().enumerate() {
        let (c0, c1) = lay.eye_cols[e];
        if c < c0 || c > c1 {
            continue;
        }
        let dx = (x - ec[0]) / id.eye_half_width;
        let across = (1.0 - dx * dx).max(0.0);
        let h = 0.5 * id.eye_open * across.powf(0.6);
        let on_slit = r == lay.eye_row;
        if on_slit {
            y += if copy == Copy::Upper {
                1.1 * h
            } else {
                -0.9 * h
            };
        } else {
            // The rows around the slit make room for the open eye, fading smoothly (no crease
            // at the eye's corners or where the shift ends).
            let soft = 0.5 * id.eye_open * across.powf(1.5);
            y += if y0 > 0.0 {
                1.1 * soft * smoothstep(14.0, 0.0, y0)
            } else {
                -0.9 * soft * smoothstep(-11.0, 0.0, y0)
            };
        }
    }
    let front = smoothstep(1.75, 1.2, phi.abs());
    let (a_dome, zc, depth) = section(id, fr, y);
    let (x, y) = if y > dome_start(fr) {
        let y0 = dome_start(fr);
        (a_dome * phi.sin(), y0 + (y - y0) * DOME_SQUASH)
    } else {
        (x, y)
    };
    let mut z = zc + depth * phi.cos();
    z += front * features_z(id, fr, x, y);
    z = eye_socket(id, fr, x, y, z);
    let mut p = [x, y, z];
    jaw_tuck(id, fr, phi, &mut p);
    ear(id, fr, phi, &mut p);
    p
}

/// The dome's height is squashed by this factor, so the crown is round rather than tall.
const DOME_SQUASH: f64 = 0.85;

/// Height where the skull starts to round over into its dome (above the brows).
fn dome_start(fr: &Frame) -> f64 {
    fr.brow_y + 22.0
}

/// How far the dome's top row is above [`dome_start`], mm.
fn dome_rise(id: &Identity, fr: &Frame) -> f64 {
    let lay = layout();
    (warp_y(id, fr, lay, lay.rows[N_ROWS - 1]) - dome_start(fr)).max(1.0)
}

/// The head's cross-section at height `y`: half-width, the z of its centre and its
/// half-depth (a point at angle phi is at x = w sin phi, z = centre + depth cos phi). Below
/// [`dome_start`] the front follows [`front_z`]; above it the section shrinks on a circle
/// towards the top, so the skull is rounded over the forehead, the crown and the back.
fn section(id: &Identity, fr: &Frame, y: f64) -> (f64, f64, f64) {
    let d = id.head_half_depth;
    let y0 = dome_start(fr);
    if y <= y0 {
        return (half_width(id, y), front_z(id, y) - d, d);
    }
    let u = ((y - y0) / dome_rise(id, fr)).clamp(0.0, 1.0);
    let k = (1.0 - 0.9 * u * u).sqrt();
    // The forehead's slope carries on into the dome: its centre moves back a little.
    let centre = front_z(id, y0) - d - 6.0 * u * u;
    (half_width(id, y0) * k, centre, d * k)
}

/// Depth added by nose, lips, brows, cheeks and chin at (x, y).
fn features_z(id: &Identity, fr: &Frame, x: f64, y: f64) -> f64 {
    let mut dz = 0.0;
    let ax = x.abs();
    // Nose: a ridge from the nasion to the tip, the lobule and the wings.
    let nb = fr.nose_base_y;
    let tip_y = nb + 7.0;
    if y > nb - 6.0 && y < 12.0 {
        let t = ((y - tip_y) / (8.0 - tip_y)).clamp(0.0, 1.0);
        let ridge = if y >= tip_y {
            id.nose_projection * (1.0 - t).powf(1.15) + 3.0 * t
        } else {
            id.nose_projection * (1.0 - ((tip_y - y) / 9.0).min(1.0).powi(2))
        };
        // The ridge and the lobule widen with the nose, so the wings join them.
        let wide = id.nose_half_width / 17.0;
        let w = if y >= tip_y {
            6.0 + 4.5 * wide * (1.0 - t).powi(2)
        } else {
            10.0 * wide
        };
        let fade = smoothstep(12.0, 5.0, y);
        dz += fade * ridge * (1.0 - (ax / w).powi(2)).max(0.0).powf(1.6);
        // Wings and nostril dents.
        let wx = id.nose_half_width - 5.0;
        let d = ((ax - wx).powi(2) + ((y - nb - 4.0) * 1.2).powi(2)).sqrt();
        dz += 6.0 * bump(d, 7.5);
        let dn = ((ax - 6.0).powi(2) + ((y - nb - 0.5) * 1.5).powi(2)).sqrt();
        dz -= 2.5 * bump(dn, 3.5);
    }
    // Lips: the upper and lower lip bulge out from the mouth line, with a Cupid's bow.
    let mw = id.mouth_half_width;
    if ax < mw + 6.0 && y > fr.mouth_y - 18.0 && y < nb {
        let across = (1.0 - (ax / (mw + 1.5)).powi(2)).max(0.0).sqrt();
        let upper = y >= fr.mouth_y;
        let height = lip_height(id, x, upper);
        let thick = if upper { 4.5 } else { 5.0 };
        let v = (y - fr.mouth_y).abs() / height;
        let bulge = thick * id.lip_thickness * (-((v - 0.45) / 0.55).powi(2)).exp();
        // (bump takes a distance: the offsets are made positive, or its cosine would ripple
        // across the lips and under them.)
        dz += bulge * across.powf(0.6)
            - 2.0 * bump((ax - mw).abs(), 4.0) * bump((y - fr.mouth_y).abs(), 6.0);
        // Philtrum groove.
        if upper {
            dz -= 0.8 * bump(ax, 4.0) * bump((y - (fr.mouth_y + nb) * 0.5 - 2.0).abs(), 7.0);
        }
    }
    // Chin boss and the groove under the lower lip.
    dz += 6.0
        * bump(
            ((x / 1.6).powi(2) + (y - fr.chin_y - 13.0).powi(2)).sqrt(),
            20.0,
        );
    dz -= 2.0
        * bump(
            ((x / 2.5).powi(2) + (y - fr.mouth_y + 15.0).powi(2)).sqrt(),
            6.0,
        );
    // Cheekbones: a ridge under the eye running out to the temple, where the front of the
    // face turns into its side; a soft hollow below it.
    let cx = id.eye_half_sep + 14.0;
    let dc = (((ax - cx) / 1.5).powi(2) + ((y + 23.0) * 1.1).powi(2)).sqrt();
    dz += 7.0 * id.cheek_fullness * bump(dc, 20.0);
    let dh = ((ax - cx - 2.0).powi(2) + ((y - fr.mouth_y - 8.0) * 0.8).powi(2)).sqrt();
    dz -= 2.5 / id.cheek_fullness * bump(dh, 18.0);
    // The socket's outer rim, beside the eye's outer corner: it hides the far eye's white in
    // a three-quarter view.
    let rx = ax - id.eye_half_sep - id.eye_half_width - 4.0;
    dz += 6.0 * bump(rx.hypot((y + 4.0) / 2.2), 12.0);
    // Temples: a shallow dip behind the brow's outer end.
    let dt = ((ax - id.eye_half_sep - 26.0).powi(2) + ((y - 14.0) * 0.7).powi(2)).sqrt();
    dz -= 3.0 * bump(dt, 16.0);
    // The nasolabial fold, from the nose's wing to beyond the mouth's corner: the muzzle
    // over the teeth stands out from the cheek.
    let a = [id.nose_half_width + 1.0, nb + 2.0];
    let b = [mw + 7.0, fr.mouth_y - 10.0];
    let fold = segment_distance([ax, y], a, b);
    dz -= 1.8 * bump(fold, 6.0);
    dz
}

/// Distance from point `p` to the segment from `a` to `b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let t = ((ap[0] * ab[0] + ap[1] * ab[1]) / (ab[0] * ab[0] + ab[1] * ab[1])).clamp(0.0, 1.0);
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

/// Vermilion height of the upper (or lower) lip at `x`.
pub(crate) fn lip_height(id: &Identity, x: f64, upper: bool) -> f64 {
    let ax = x.abs();
    let across = (1.0 - (ax / (id.mouth_half_width + 1.5)).powi(2))
        .max(0.0)
        .sqrt();
    if upper {
        7.5 * id.lip_thickness * (0.6 + 0.4 * across) + 1.5 * bump((ax - 5.0).abs(), 4.0)
    } else {
        9.5 * id.lip_thickness * (0.6 + 0.4 * across)
    }
}

/// Height of the brow arc at `bx` (-1 inner end, 0 over the pupil, 1 outer end).
pub(crate) fn brow_line(id: &Identity, bx: f64) -> f64 {
    id.brow_height + 2.5 * (1.0 - (bx - 0.15).powi(2) * 2.0) - 3.0
}

/// The warped (angle, height) of grid node (row, col) before the eyes are opened.
pub(crate) fn node_params(id: &Identity, r: usize, c: usize) -> (f64, f64) {
    let lay = layout();
    let fr = frame(id);
    let y0 = warp_y(id, &fr, lay, lay.rows[r]);
    (warp_phi(id, &fr, lay, lay.cols[c], y0), y0)
}

/// Pulls the surface near each eye onto the lids around the eyeball.
fn eye_socket(id: &Identity, fr: &Frame, x: f64, y: f64, z: f64) -> f64 {
    let mut z = z;
    for ec in &fr.eye_centre {
        let dx = x - ec[0];
        let dy = y - ec[1];
        let rx = id.eye_half_width + 1.5;
        // The upper lid reaches up to its crease under the brow, the lower one less far.
        let (ry, fade) = if dy > 0.0 { (13.0, 7.0) } else { (10.0, 12.0) };
        let d = ((dx / (rx + 9.0)).powi(2) + (dy / (ry + fade)).powi(2)).sqrt();
        if d >= 1.0 {
            continue;
        }
        // The lower lid lies flatter than the eyeball under it, so it meets the cheek
        // without a groove.
        let flat = if dy > 0.0 { 1.0 } else { 0.25 };
        let q = 1.0 - (dx / rx).powi(2) - flat * (dy / ry).powi(2);
        // The lids over the eyeball, folding into a shallow groove at their edge; outside
        // them the socket's wall rises (smoothly) to the rim (the brow, the cheekbone, the
        // nose's bridge), which is never pushed forward.
        let lid = EYEBALL_RADIUS + 1.8;
        let shell = if q >= 0.0 {
            ec[2] + lid * (0.3 + 0.7 * q).sqrt()
        } else {
            ec[2] + lid * (0.3f64.sqrt() + 0.35 / 0.3f64.sqrt() * q) + 45.0 * q * q
        };
        let w = smoothstep(1.0, 0.45, d);
        z += w * (smooth_min(shell, z, 4.0) - z);
    }
    z
}

/// Height of the lower border of the jaw at angle `phi` around the head: the chin at the
/// front, rising along the jaw to its angle and behind it to the ear lobe and the skull's base.
fn jaw_line(id: &Identity, fr: &Frame, phi: f64) -> f64 {
    curve(
        &[
            (-0.3, fr.chin_y + 4.0),
            (0.0, fr.chin_y),
            (0.3, fr.chin_y + 4.0),
            (0.75, fr.chin_y + 0.4 * id.chin_length),
            (1.1, fr.mouth_y - 10.0),
            (1.45, fr.nose_base_y - 14.0),
            (2.0, fr.nose_base_y - 6.0),
        ],
        phi.abs(),
    )
}

/// Below the jaw line the skin turns in under the jaw and runs into the neck (a narrower,
/// rounder section behind the face), so the chin and the jaw's edge stand out.
fn jaw_tuck(id: &Identity, fr: &Frame, phi: f64, p: &mut [f64; 3]) {
    let u = jaw_line(id, fr, phi) - p[1];
    if u <= -2.0 {
        return;
    }
    let reach = 14.0 + 8.0 * phi.abs().min(1.2);
    let t = smoothstep(-2.0, reach, u);
    let half_width = 0.84 * id.jaw_half_width;
    let centre = front_z(id, fr.chin_y) - 0.55 * id.head_half_depth - half_width;
    let neck = [
        half_width * phi.sin(),
        centre + half_width * 1.05 * phi.cos(),
    ];
    p[0] += t * (neck[0] - p[0]);
    p[2] += t * (neck[1] - p[2]);
}

/// A minimum of `a` and `b` rounded over a width of about `k`, so the join has no crease.
fn smooth_min(a: f64, b: f64, k: f64) -> f64 {
    let h = (0.5 + 0.5 * (b - a) / k).clamp(0.0, 1.0);
    b + h * (a - b) - k * h * (1.0 - h)
}

/// Ears: a rimmed bump on each side of the head.
fn ear(id: &Identity, fr: &Frame, phi: f64, p: &mut [f64; 3]) {
    let side = phi.abs() - std::f64::consts::FRAC_PI_2 - 0.1;
    let arc = side * id.head_half_depth * 0.8;
    let cy = fr.nose_base_y + 30.0;
    let d = ((arc / 13.0).powi(2) + ((p[1] - cy) / 30.0).powi(2)).sqrt();
    if d >= 1.0 {
        return;
    }
    let out = 10.0 * (1.0 - d.powi(4)) - 4.0 * bump(d, 0.6);
    let s = p[0].signum();
    let n = [phi.sin().abs() * s, 0.0, phi.cos()];
    p[0] += out * n[0];
    p[2] += out * n[2] * 0.5;
    let _ = id;
}

/// Places an eyeball (pole at +z = pupil) around `centre`, with a cornea bulge.
fn eyeball(centre: &[f64; 3], out: &mut [[f64; 3]]) {
    let r = EYEBALL_RADIUS;
    out[0] = [centre[0], centre[1], centre[2] + r + 1.0];
    for k in 1..EYE_LAT {
        let theta = std::f64::consts::PI * k as f64 / EYE_LAT as f64;
        let cornea = if theta < 0.6 {
            0.8 * (1.0 - theta / 0.6).max(0.0).sqrt() + 0.2
        } else {
            0.0
        };
        let rr = r + cornea;
        for j in 0..EYE_LON {
            let a = std::f64::consts::TAU * j as f64 / EYE_LON as f64;
            out[1 + (k - 1) * EYE_LON + j] = [
                centre[0] + rr * theta.sin() * a.cos(),
                centre[1] + rr * theta.sin() * a.sin(),
                centre[2] + rr * theta.cos(),
            ];
        }
    }
    let last = out.len() - 1;
    out[last] = [centre[0], centre[1], centre[2] - r];
}
