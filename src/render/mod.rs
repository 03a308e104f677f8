//! A small software rasteriser that draws face meshes to PNG with simple shading.
//!
//! Orthographic projection, a z-buffer, Gouraud-interpolated shading from per-vertex normals
//! (a key and a fill light over a soft ambient, with a faint gloss) and two-sided lighting (faces seen from behind are drawn darker, so open meshes
//! stay readable). Meshes without polygons are drawn as points. [`render_grid`] frames every
//! cell with the same scale and centre so motion between frames stays visible;
//! [`label_grid`] (cargo feature `plot`) writes a caption under each cell and a title above.

mod image;
mod labels;
mod raster;
mod sequence;
#[cfg(feature = "plot")]
mod text;

pub use image::{Image, ImageError, check_png_path};
#[cfg(feature = "plot")]
pub use labels::label_grid;
pub use labels::{GridLabels, LABEL_RGB, caption_band, title_band};
pub use sequence::write_sequence_pngs;
#[cfg(feature = "plot")]
pub use text::{Font, FontError};

use crate::face::Mesh;
use crate::face::builtin::SKIN;
use raster::{Canvas, ScreenVertex};

/// Background colour of renders.
pub const BACKGROUND: [u8; 3] = [34, 36, 44];

/// The camera direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Looking at the face from the front (along -z).
    Front,
    /// Turned 35 degrees so the face's left side shows, seen slightly from above.
    ThreeQuarter,
}

impl View {
    /// World -> camera rotation (rows are the camera axes).
    fn rotation(self) -> [[f64; 3]; 3] {
        match self {
            View::Front => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            View::ThreeQuarter => {
                let (sb, cb) = (-35.0f64).to_radians().sin_cos();
                let (sa, ca) = 8.0f64.to_radians().sin_cos();
                // Yaw about y by b, then pitch about x by a.
                let yaw = [[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]];
                let pitch = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]];
                mul(&pitch, &yaw)
            }
        }
    }
}

fn mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn apply(m: &[[f64; 3]; 3], p: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2],
        m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2],
        m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2],
    ]
}

/// How world coordinates map to pixels: a view rotation, then a common centre and scale.
#[derive(Clone, Debug, PartialEq)]
pub struct Framing {
    rotation: [[f64; 3]; 3],
    centre: [f64; 2],
    scale: f64,
    width: u32,
    height: u32,
}

impl Framing {
    /// The framing that fits every finite vertex of `meshes` into a `width` x `height`
    /// image with a margin.
    pub fn fit(meshes: &[&Mesh], view: View, width: u32, height: u32) -> Framing {
        let rotation = view.rotation();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for m in meshes {
            for v in &m.vertices {
                if !v.iter().all(|c| c.is_finite()) {
                    continue;
                }
                let p = apply(&rotation, v);
                for k in 0..2 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
        }
        if !(lo[0].is_finite() && hi[0].is_finite()) {
            lo = [-1.0, -1.0];
            hi = [1.0, 1.0];
        }
        let span = [(hi[0] - lo[0]).max(1e-9), (hi[1] - lo[1]).max(1e-9)];
        let scale = (0.9 * width as f64 / span[0]).min(0.9 * height as f64 / span[1]);
        Framing {
            rotation,
            centre: [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
            scale,
            width,
            height,
        }
    }

    fn project(&self, p: &[f64; 3]) -> [f64; 3] {
        let q = apply(&self.rotation, p);
        [
            self.width as f64 / 2.0 + (q[0] - self.centre[0]) * self.scale,
            self.height as f64 / 2.0 - (q[1] - self.centre[1]) * self.scale,
            q[2],
        ]
    }
}

/// Draws `mesh` from `view` into a `width` x `height` image, framed to fit.
pub fn render_mesh(mesh: &Mesh, view: View, width: u32, height: u32) -> Image {
    let framing = Framing::fit(&[mesh], view, width, height);
    draw(mesh, &framing, None)
}

/// Draws `mesh` with a given framing and optional per-vertex colours (one per vertex;
/// ignored when the length differs).
/// The rasteriser's one pass (project, vertex normals, fill and shade per pixel) over shared
/// per-vertex buffers.
pub fn draw(mesh: &Mesh, framing: &Framing, colours: Option<&[[u8; 3]]>) -> Image {
    draw_canvas(mesh, framing, colours).image
}

/// How far in front of its surface a marked point may be hidden by (mesh units, mm for the
/// built-in face): a point on the surface shows, one behind the lips or lids does not.
const MARK_DEPTH_TOLERANCE: f64 = 1.5;

/// As [`draw`], with the vertices `marks` drawn on top as square dots of `rgb`, each only
/// where the surface does not hide it (the feature points a figure shows on a face).
pub fn draw_marked(
    mesh: &Mesh,
    framing: &Framing,
    colours: Option<&[[u8; 3]]>,
    marks: &[usize],
    rgb: [u8; 3],
) -> Image {
    let mut canvas = draw_canvas(mesh, framing, colours);
    let size = i64::from((framing.width.min(framing.height) / 60).max(3));
    for v in marks.iter().filter_map(|&i| mesh.vertices.get(i)) {
        let s = framing.project(v);
        if !s.iter().all(|c| c.is_finite()) {
            continue;
        }
        canvas.point(
            ScreenVertex {
                x: s[0],
                y: s[1],
                depth: s[2] + MARK_DEPTH_TOLERANCE,
                rgb: rgb.map(f64::from),
                normal: [0.0, 0.0, 1.0],
            },
            size,
        );
    }
    canvas.image
}

/// [`draw`]'s canvas, depth buffer and all.
fn draw_canvas(mesh: &Mesh, framing: &Framing, colours: Option<&[[u8; 3]]>) -> Canvas {
    let mut canvas = Canvas::new(framing.width.max(1), framing.height.max(1), BACKGROUND);
    let colours = colours.filter(|c| c.len() == mesh.vertices.len());
    let colour_of = |i: usize| -> [f64; 3] {
        let c = colours.map(|c| c[i]).unwrap_or(SKIN);
        [c[0] as f64, c[1] as f64, c[2] as f64]
    };
    let cam: Vec<[f64; 3]> = mesh
        .vertices
        .iter()
        .map(|v| apply(&framing.rotation, v))
        .collect();
    let screen: Vec<[f64; 3]> = mesh.vertices.iter().map(|v| framing.project(v)).collect();
    let n = mesh.vertices.len();
    let valid = |i: u32| (i as usize) < n && screen[i as usize].iter().all(|c| c.is_finite());
    if mesh.polygons.is_empty() {
        let size = (framing.width.min(framing.height) / 200).max(2) as i64;
        draw_points(&mut canvas, (&cam, &screen), &colour_of, size);
        return canvas;
    }
    // Area-weighted vertex normals in camera space.
    let mut normals = vec![[0.0f64; 3]; n];
    let mut tris: Vec<[u32; 3]> = Vec::new();
    for poly in &mesh.polygons {
        if poly.len() < 3 || !poly.iter().all(|&i| valid(i)) {
            continue;
        }
        for k in 1..poly.len() - 1 {
            let t = [poly[0], poly[k], poly[k + 1]];
            let nrm = tri_normal(
                &cam[t[0] as usize],
                &cam[t[1] as usize],
                &cam[t[2] as usize],
            );
            for &i in &t {
                for c in 0..3 {
                    normals[i as usize][c] += nrm[c];
                }
            }
            tris.push(t);
        }
    }
    for t in tris {
        let fnorm = tri_normal(
            &cam[t[0] as usize],
            &cam[t[1] as usize],
            &cam[t[2] as usize],
        );
        let back = fnorm[2] < 0.0;
        let mut sv = [ScreenVertex::default(); 3];
        for (k, &i) in t.iter().enumerate() {
            let i = i as usize;
            let mut nv = normalize(normals[i]);
            if back {
                nv = [-nv[0], -nv[1], -nv[2]];
            }
            sv[k] = ScreenVertex {
                x: screen[i][0],
                y: screen[i][1],
                depth: screen[i][2],
                rgb: colour_of(i),
                normal: nv,
            };
        }
        // Lit per pixel from the interpolated normal (Phong), so the lighting does not
        // follow the triangles of long, thin grid cells (lips, lids).
        let shade = |n: [f64; 3], rgb: [f64; 3]| {
            let (mut diffuse, mut gloss) = lighting(normalize(n));
            if back {
                diffuse *= 0.45;
                gloss = 0.0;
            }
            rgb.map(|c| c * diffuse + 255.0 * gloss)
        };
        canvas.triangle(sv, &shade);
    }
    canvas
}

/// Draws `meshes` in a grid of `cols` columns of `cell_w` x `cell_h` cells, all with the same
/// framing (scale and centre), so differences between them show as motion.
pub fn render_grid(meshes: &[Mesh], cols: usize, view: View, cell_w: u32, cell_h: u32) -> Image {
    let refs: Vec<&Mesh> = meshes.iter().collect();
    render_grid_views(&refs, cols, &[view], cell_w, cell_h, None)
}

/// Draws `meshes` once per view: one block of rows per view, `cols` cells per row, each
/// view with a framing common to all its cells. `colours` optionally gives per-vertex colours.
pub fn render_grid_views(
    meshes: &[&Mesh],
    cols: usize,
    views: &[View],
    cell_w: u32,
    cell_h: u32,
    colours: Option<&[[u8; 3]]>,
) -> Image {
    let cols = cols.max(1).min(meshes.len().max(1));
    let rows_per_view = meshes.len().div_ceil(cols).max(1);
    let total_rows = rows_per_view * views.len().max(1);
    let mut out = Image::new(cols as u32 * cell_w, total_rows as u32 * cell_h, BACKGROUND);
    for (vi, &view) in views.iter().enumerate() {
        let framing = Framing::fit(meshes, view, cell_w, cell_h);
        for (k, m) in meshes.iter().enumerate() {
            let img = draw(m, &framing, colours);
            let r = vi * rows_per_view + k / cols;
            let c = k % cols;
            out.blit(&img, c as u32 * cell_w, r as u32 * cell_h);
        }
    }
    out
}

/// A mesh without polygons as square dots of `size` pixels, nearer ones brighter (`cam`:
/// camera-space vertices, `screen`: projected ones).
fn draw_points(
    canvas: &mut Canvas,
    (cam, screen): (&[[f64; 3]], &[[f64; 3]]),
    colour_of: &dyn Fn(usize) -> [f64; 3],
    size: i64,
) {
    let (zmin, zmax) = cam
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[2]), b.max(p[2]))
        });
    for (i, s) in screen.iter().enumerate() {
        if !s.iter().all(|c| c.is_finite()) {
            continue;
        }
        let t = if zmax > zmin {
            (cam[i][2] - zmin) / (zmax - zmin)
        } else {
            1.0
        };
        let shade = 0.35 + 0.65 * t;
        let rgb = colour_of(i).map(|c| c * shade);
        let at = ScreenVertex {
            x: s[0],
            y: s[1],
            depth: s[2],
            rgb,
            normal: [0.0, 0.0, 1.0],
        };
        canvas.point(at, size);
    }
}

/// The key light: from the upper left, in front (camera space, towards the light).
const KEY: [f64; 3] = [-0.45, 0.55, 0.7];
/// The fill light: lower and from the right, softer.
const FILL: [f64; 3] = [0.7, -0.1, 0.7];

/// Diffuse factor and specular highlight (0-1) for a surface of camera-space normal `n`
/// seen along -z: a soft ambient, a key light that models the forms (brows, cheeks, the
/// mouth's corners), a fill light that keeps the shadow side readable, and a faint gloss so
/// skin reads as skin.
fn lighting(n: [f64; 3]) -> (f64, f64) {
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let key = normalize(KEY);
    let lambert = dot(n, key).max(0.0);
    let fill = dot(n, normalize(FILL)).max(0.0);
    // Sky above, ground below: the ambient light is a little brighter on upturned surfaces.
    let ambient = 0.16 + 0.06 * n[1];
    let half = normalize([key[0], key[1], key[2] + 1.0]);
    let gloss = 0.10 * dot(n, half).max(0.0).powi(28);
    (ambient + 0.72 * lambert + 0.22 * fill, gloss)
}

fn tri_normal(a: &[f64; 3], b: &[f64; 3], c: &[f64; 3]) -> [f64; 3] {
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if n > 0.0 {
        [v[0] / n, v[1] / n, v[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}
