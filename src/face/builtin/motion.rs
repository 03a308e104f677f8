//! Expression motion of the built-in face. Every muscle action is a rotation of a weighted
//! skin region about its own pivot (the jaw about its hinge, lip corners and brows along
//! arcs, lids about the eyeball), applied one after another with per-vertex angles, so the
//! motion is nonlinear in space; each action has its own envelope in time, with
//! person-specific onset, peak, hold, offset, lag between regions, intensity and asymmetry.

use super::identity::Identity;
use super::layout::{N_COLS, N_ROWS, layout};
use super::shape::{Frame, frame};
use super::util::{bump, normalize, smoothstep};

/// Which region's timing a muscle action follows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Group {
    /// Brows and forehead (the timing reference).
    Brow,
    /// Eyelids.
    Lid,
    /// Mouth, jaw, cheeks and nose.
    Mouth,
}

/// One muscle action: a weighted rotation about `pivot`/`axis` of up to `angle` radians.
pub(crate) struct Action {
    pub(crate) weights: Vec<(u32, f64)>,
    pub(crate) pivot: [f64; 3],
    pub(crate) axis: [f64; 3],
    pub(crate) angle: f64,
    pub(crate) group: Group,
    /// +1 for the face's left side, -1 for its right, 0 for the midline.
    pub(crate) side: f64,
}

/// An arc path: the point starts moving along `dir`, curving towards `bend`, on a circle of
/// `radius`, and travels `distance` at full activation.
struct ArcPath {
    point: [f64; 3],
    dir: [f64; 3],
    bend: [f64; 3],
    radius: f64,
    distance: f64,
}

impl ArcPath {
    /// The rotation that moves the point along the arc: (pivot, axis, angle).
    fn rotation(&self) -> ([f64; 3], [f64; 3], f64) {
        let (point, radius) = (self.point, self.radius);
        let d = normalize(self.dir);
        let bend = self.bend;
        let dot = bend[0] * d[0] + bend[1] * d[1] + bend[2] * d[2];
        let n = normalize([
            bend[0] - dot * d[0],
            bend[1] - dot * d[1],
            bend[2] - dot * d[2],
        ]);
        // The path curves towards the pivot, which lies `radius` away along the bend.
        let pivot = [
            point[0] + radius * n[0],
            point[1] + radius * n[1],
            point[2] + radius * n[2],
        ];
        // axis = d x n, so that axis x (point - pivot) = radius * d.
        let axis = [
            d[1] * n[2] - d[2] * n[1],
            d[2] * n[0] - d[0] * n[2],
            d[0] * n[1] - d[1] * n[0],
        ];
        (pivot, axis, self.distance / radius)
    }
}

impl Action {
    /// An action that moves its skin region along `path`.
    fn along(weights: Vec<(u32, f64)>, path: ArcPath, group: Group, side: f64) -> Action {
        let (pivot, axis, angle) = path.rotation();
        Action {
            weights,
            pivot,
            axis,
            angle,
            group,
            side,
        }
    }
}

/// The per-person muscle actions, built once from the neutral face.
pub(crate) struct Rig {
    pub(crate) actions: Vec<(&'static str, Action)>,
}

fn mirror(v: [f64; 3], side: f64) -> [f64; 3] {
    [v[0] * side, v[1], v[2]]
}

impl Rig {
    /// The rig of a person with identity `id` and neutral vertices `neutral`.
    /// Long (about 350 lines): the built-in face's rig written out action by action (the jaw,
    /// the left and right actions in one loop, then the midline ones), each a weight map over
    /// the same grid; read top to bottom.
    pub(crate) fn new(id: &Identity, neutral: &[[f64; 3]]) -> Rig {
        let lay = layout();
        let fr: Frame = frame(id);
        let n_grid = lay.n_grid_vertices();
        // 1 below the mouth slit (lower lip and jaw), 0 above, 0.5 at the corners.
        let mut lower = vec![0.0f64; n_grid];
        for r in 0..N_ROWS {
            for c in 0..N_COLS {
                if r < lay.mouth_row {
                    lower[lay.upper(r, c)] = 1.0;
                } else if r == lay.mouth_row {
                    // Slit nodes: the lower copy belongs to the lower lip; corners and the
                    // mouth line beyond them are shared.
                    if lay.is_slit(r, c) {
                        lower[lay.lower(r, c)] = 1.0;
                    } else {
                        lower[lay.upper(r, c)] = 0.5;
                    }
                }
            }
        }
        let mw = id.mouth_half_width;
        let my = fr.mouth_y;
        let grid = &neutral[..n_grid];
        let collect = |f: &dyn Fn(usize, &[f64; 3]) -> f64| -> Vec<(u32, f64)> {
            grid.iter()
                .enumerate()
                .filter_map(|(i, p)| {
                    let w = f(i, p);
                    (w > 1e-4).then_some((i as u32, w.min(1.0)))
                })
                .collect()
        };
        let mut actions = Vec::new();
        // Jaw: rotates about the hinge; the lower lip follows fully, cheeks partly.
        let hinge = fr.jaw_hinge;
        let jaw = collect(&|i, p| {
            let lat = smoothstep(mw + 4.0, mw - 4.0, p[0].abs());
            let vert = smoothstep(my + 4.0, my - 24.0, p[1]);
            let w = lat * lower[i] + (1.0 - lat) * vert;
            w * smoothstep(hinge[2] - 5.0, hinge[2] + 40.0, p[2])
                * smoothstep(fr.chin_y - 26.0, fr.chin_y - 8.0, p[1])
        });
        actions.push((
            "jaw",
            Action {
                weights: jaw,
                pivot: hinge,
                axis: [1.0, 0.0, 0.0],
                angle: 0.24,
                group: Group::Mouth,
                side: 0.0,
            },
        ));
        for side in [1.0, -1.0] {
            let corner = [side * mw, my, neutral_corner_z(neutral, lay, side)];
            let near_corner = |p: &[f64; 3], r: f64| {
                // Inwards the weight fades out exactly at the midline (a smooth lip there
                // for any mouth width); outwards it reaches further.
                let dx = (p[0] - corner[0])
                    * if (p[0] - corner[0]) * side > 0.0 {
                        0.6
                    } else {
                        r / mw
                    };
                // Further up and down than across, so the moved skin fades into the cheek
                // and the chin without a ridge.
                let dy = (p[1] - corner[1]) * 0.75;
                bump((dx * dx + dy * dy).sqrt(), r)
            };
            let w_corner = collect(&|_, p| near_corner(p, 22.0) * (p[0] * side > 0.0) as u8 as f64);
            actions.push((
                "smile",
                Action::along(
                    w_corner.clone(),
                    ArcPath {
                        point: corner,
                        dir: mirror([0.55, 0.7, -0.35], side),
                        bend: mirror([-0.5, 0.1, -0.8], side),
                        radius: 28.0,
                        distance: 12.0,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
            actions.push((
                "corner_down",
                Action::along(
                    w_corner.clone(),
                    ArcPath {
                        point: corner,
                        dir: mirror([0.2, -1.0, -0.1], side),
                        bend: mirror([-0.7, 0.0, -0.4], side),
                        radius: 30.0,
                        distance: 6.5,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
            actions.push((
                "corner_narrow",
                Action::along(
                    w_corner.clone(),
                    ArcPath {
                        point: corner,
                        dir: mirror([-1.0, 0.0, 0.25], side),
                        bend: mirror([0.0, 0.0, -1.0], side),
                        radius: 40.0,
                        distance: 3.5,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
            actions.push((
                "corner_stretch",
                Action::along(
                    w_corner,
                    ArcPath {
                        point: corner,
                        dir: mirror([1.0, -0.25, -0.3], side),
                        bend: mirror([0.0, 0.3, -1.0], side),
                        radius: 35.0,
                        distance: 7.0,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
            // Cheek raise.
            let cc = [side * (id.eye_half_sep + 6.0), -30.0, 0.0];
            let w = collect(&|_, p| {
                bump(
                    ((p[0] - cc[0]).powi(2) + ((p[1] - cc[1]) * 1.2).powi(2)).sqrt(),
                    26.0,
                ) * (p[0] * side > 0.0) as u8 as f64
                    * smoothstep(-6.0, -12.0, p[1]).max(0.35)
            });
            actions.push((
                "cheek_raise",
                Action::along(
                    w,
                    ArcPath {
                        point: cc,
                        dir: mirror([0.15, 1.0, 0.25], side),
                        bend: [0.0, 0.0, -1.0],
                        radius: 40.0,
                        distance: 4.5,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
            // Brows: whole-brow raise, inner raise, lower-and-squeeze.
            let ex = side * id.eye_half_sep;
            let above = |p: &[f64; 3]| smoothstep(2.0, 9.0, p[1]);
            let w = collect(&|_, p| {
                bump(((p[0] - ex) / 1.5).hypot(p[1] - fr.brow_y), 30.0)
                    * above(p)
                    * (p[0] * side > -4.0) as u8 as f64
            });
            let bp = [ex, fr.brow_y, 0.0];
            actions.push((
                "brow_raise",
                Action::along(
                    w,
                    ArcPath {
                        point: bp,
                        dir: [0.0, 1.0, -0.05],
                        bend: [0.0, 0.0, -1.0],
                        radius: 70.0,
                        distance: 9.0,
                    },
                    Group::Brow,
                    side,
                ),
            ));
            let ib = [
                side * (id.eye_half_sep - id.eye_half_width * 0.8),
                fr.brow_y - 2.0,
                0.0,
            ];
            let w = collect(&|_, p| {
                bump((p[0] - ib[0]).hypot((p[1] - ib[1]) * 1.1), 20.0)
                    * above(p)
                    * (p[0] * side > -2.0) as u8 as f64
            });
            actions.push((
                "inner_brow_raise",
                Action::along(
                    w.clone(),
                    ArcPath {
                        point: ib,
                        dir: mirror([-0.15, 1.0, 0.0], side),
                        bend: mirror([1.0, 0.0, -0.3], side),
                        radius: 28.0,
                        distance: 6.0,
                    },
                    Group::Brow,
                    side,
                ),
            ));
            let w2 = collect(&|_, p| {
                bump((p[0] - ib[0]).hypot((p[1] - ib[1]) * 1.1), 24.0)
                    * smoothstep(-1.0, 6.0, p[1])
                    * (p[0] * side > -6.0) as u8 as f64
            });
            actions.push((
                "brow_squeeze",
                Action::along(
                    w2,
                    ArcPath {
                        point: ib,
                        dir: mirror([-0.55, -0.8, 0.15], side),
                        bend: mirror([0.6, -0.2, -0.5], side),
                        radius: 30.0,
                        distance: 6.0,
                    },
                    Group::Brow,
                    side,
                ),
            ));
            // Lids rotate about the eyeball centre.
            let e = fr.eye_centre[if side > 0.0 { 1 } else { 0 }];
            let lid = |p: &[f64; 3], up: bool| {
                let dx = (p[0] - e[0]) / (id.eye_half_width + 4.0);
                let dy = p[1] - e[1];
                let part = if up {
                    smoothstep(-0.5, 1.0, dy)
                } else {
                    smoothstep(0.5, -1.0, dy)
                };
                let reach = if up { 13.0 } else { 10.0 };
                part * bump(dx.hypot(dy / reach), 1.0)
            };
            let w = collect(&|_, p| lid(p, true));
            actions.push((
                "upper_lid",
                Action {
                    weights: w,
                    pivot: e,
                    axis: [1.0, 0.0, 0.0],
                    angle: -0.3,
                    group: Group::Lid,
                    side,
                },
            ));
            let w = collect(&|_, p| lid(p, false));
            actions.push((
                "lower_lid",
                Action {
                    weights: w,
                    pivot: e,
                    axis: [1.0, 0.0, 0.0],
                    angle: -0.22,
                    group: Group::Lid,
                    side,
                },
            ));
            // Nostril flare.
            let nw = [side * (id.nose_half_width - 4.0), fr.nose_base_y + 4.0, 0.0];
            let w = collect(&|_, p| {
                bump((p[0] - nw[0]).hypot(p[1] - nw[1]), 9.0) * (p[0] * side > 0.0) as u8 as f64
            });
            actions.push((
                "nostril_flare",
                Action::along(
                    w,
                    ArcPath {
                        point: nw,
                        dir: mirror([1.0, 0.3, 0.0], side),
                        bend: [0.0, 0.0, -1.0],
                        radius: 20.0,
                        distance: 1.8,
                    },
                    Group::Mouth,
                    side,
                ),
            ));
        }
        // Midline actions: chin raise, upper lip raise, lip press, nose wrinkle.
        let w = collect(&|i, p| {
            bump(p[0].hypot((p[1] - (my - 20.0)) * 1.1), 24.0)
                * lower[i].max(smoothstep(my, my - 6.0, p[1]))
        });
        actions.push((
            "chin_raise",
            Action::along(
                w,
                ArcPath {
                    point: [0.0, my - 20.0, 0.0],
                    dir: [0.0, 1.0, 0.4],
                    bend: [0.0, 0.0, -1.0],
                    radius: 35.0,
                    distance: 4.0,
                },
                Group::Mouth,
                0.0,
            ),
        ));
        let w = collect(&|i, p| {
            (1.0 - lower[i])
                * bump((p[0] / 1.3).hypot(p[1] - my - 4.0), 22.0)
                * smoothstep(fr.nose_base_y + 2.0, fr.nose_base_y - 4.0, p[1])
        });
        actions.push((
            "upper_lip_raise",
            Action::along(
                w,
                ArcPath {
                    point: [0.0, my + 4.0, 0.0],
                    dir: [0.0, 1.0, 0.3],
                    bend: [0.0, 0.0, -1.0],
                    radius: 30.0,
                    distance: 3.5,
                },
                Group::Mouth,
                0.0,
            ),
        ));
        let w = collect(&|_, p| {
            smoothstep(mw + 3.0, mw - 6.0, p[0].abs()) * bump((p[1] - my).abs(), 10.0)
        });
        actions.push((
            "lip_press",
            Action::along(
                w,
                ArcPath {
                    point: [0.0, my, 0.0],
                    dir: [0.0, 0.0, -1.0],
                    bend: [0.0, -1.0, 0.0],
                    radius: 30.0,
                    distance: 2.5,
                },
                Group::Mouth,
                0.0,
            ),
        ));
        let w = collect(&|_, p| bump((p[0] / 1.4).hypot(p[1] - 0.3 * fr.nose_base_y), 18.0));
        actions.push((
            "nose_wrinkle",
            Action::along(
                w,
                ArcPath {
                    point: [0.0, 0.3 * fr.nose_base_y, 0.0],
                    dir: [0.0, 1.0, 0.1],
                    bend: [0.0, 0.0, -1.0],
                    radius: 30.0,
                    distance: 2.5,
                },
                Group::Brow,
                0.0,
            ),
        ));
        Rig { actions }
    }
}

fn neutral_corner_z(neutral: &[[f64; 3]], lay: &super::layout::Layout, side: f64) -> f64 {
    let c = if side > 0.0 {
        lay.mouth_cols.1
    } else {
        lay.mouth_cols.0
    };
    neutral[lay.upper(lay.mouth_row, c)][2]
}
