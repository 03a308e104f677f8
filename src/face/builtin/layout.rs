//! The person-independent layout of the built-in head: a curved grid of rows (height) and
//! columns (angle around the head) with slits for the mouth and the eyes, plus two eyeballs.
//! Every person shares this topology and vertex order; only positions differ.

use std::sync::OnceLock;

use crate::face::mesh::Polygons;

/// Half the angular span of the grid around the head (radians, ~115 degrees).
pub(crate) const PHI_MAX: f64 = 2.0;
/// Number of grid columns (odd, so a column runs down the midline).
pub(crate) const N_COLS: usize = 61;
/// Number of grid rows.
pub(crate) const N_ROWS: usize = 58;
/// Reference height of the bottom grid row (mm, pupils at 0).
pub(crate) const Y_BOTTOM: f64 = -138.0;
/// Reference height of the top grid row.
pub(crate) const Y_TOP: f64 = 92.0;
/// Reference mouth line height.
pub(crate) const Y_MOUTH: f64 = -70.0;
/// Eyeball rings from the front pole to the back pole.
pub(crate) const EYE_LAT: usize = 16;
/// Eyeball vertices per ring.
pub(crate) const EYE_LON: usize = 16;

/// The grid and its slits.
#[derive(Debug)]
pub(crate) struct Layout {
    /// Reference height of each row, bottom to top.
    pub rows: Vec<f64>,
    /// Reference angle of each column, from the face's right side (negative) to its left.
    pub cols: Vec<f64>,
    /// Row of the mouth slit.
    pub mouth_row: usize,
    /// Columns of the mouth corners (right, left); the slit opens strictly between them.
    pub mouth_cols: (usize, usize),
    /// Row of the eye slits.
    pub eye_row: usize,
    /// Corner columns of each eye slit: `[right eye, left eye]`, each (smaller, larger).
    pub eye_cols: [(usize, usize); 2],
    /// Vertex index of each grid node (the upper copy on a slit).
    grid: Vec<u32>,
    /// Vertex index of the lower copy on a slit (equal to `grid` elsewhere).
    lower: Vec<u32>,
    /// First vertex of each eyeball (`[right, left]`).
    pub eye_start: [usize; 2],
    /// Total vertex count (the last vertex is the apex capping the top of the head).
    pub n_vertices: usize,
    /// Triangles, counter-clockwise seen from outside.
    pub polygons: Polygons,
}

/// Vertices per eyeball: front pole, `EYE_LAT - 1` rings, back pole.
pub(crate) const EYE_VERTICES: usize = 2 + (EYE_LAT - 1) * EYE_LON;

/// The shared layout (built once).
pub(crate) fn layout() -> &'static Layout {
    static L: OnceLock<Layout> = OnceLock::new();
    L.get_or_init(Layout::build)
}

/// `n` samples of `[lo, hi]` spaced inversely to `spacing` (dense where it is small).
fn distribute(n: usize, lo: f64, hi: f64, spacing: impl Fn(f64) -> f64) -> Vec<f64> {
    const FINE: usize = 4000;
    let mut cum = vec![0.0; FINE + 1];
    let dx = (hi - lo) / FINE as f64;
    for i in 0..FINE {
        let x = lo + (i as f64 + 0.5) * dx;
        cum[i + 1] = cum[i] + dx / spacing(x);
    }
    let total = cum[FINE];
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let target = total * k as f64 / (n - 1) as f64;
        while j + 1 < FINE && cum[j + 1] < target {
            j += 1;
        }
        let seg = (cum[j + 1] - cum[j]).max(1e-12);
        let t = ((target - cum[j]) / seg).clamp(0.0, 1.0);
        out.push(lo + (j as f64 + t) * dx);
    }
    out[0] = lo;
    out[n - 1] = hi;
    out
}

fn gauss(x: f64, c: f64, w: f64) -> f64 {
    (-((x - c) / w).powi(2)).exp()
}

fn nearest(v: &[f64], target: f64) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if (x - target).abs() < (v[best] - target).abs() {
            best = i;
        }
    }
    best
}

impl Layout {
    fn build() -> Layout {
        let rows = distribute(N_ROWS, Y_BOTTOM, Y_TOP, |y| {
            5.5 - 4.2 * gauss(y, Y_MOUTH, 15.0)
                - 3.8 * gauss(y, 0.0, 11.0)
                - 2.4 * gauss(y, -42.0, 14.0)
                - 2.2 * gauss(y, 17.0, 8.0)
                - 1.8 * gauss(y, -108.0, 14.0)
        });
        let cols = distribute(N_COLS, -PHI_MAX, PHI_MAX, |p| {
            0.115 - 0.075 * gauss(p, 0.0, 0.28) - 0.06 * gauss(p.abs(), 0.45, 0.22)
        });
        let mouth_row = nearest(&rows, Y_MOUTH);
        let eye_row = nearest(&rows, 0.0);
        // Reference angles of the corners on a ~70 mm half-width face.
        let mouth_c = nearest(&cols, (25.0f64 / 66.0).asin());
        let mid = N_COLS / 2;
        let mouth_cols = (2 * mid - mouth_c, mouth_c);
        let e_in = nearest(&cols, (17.5f64 / 70.0).asin());
        let e_out = nearest(&cols, (45.5f64 / 70.0).asin());
        let eye_cols = [(2 * mid - e_out, 2 * mid - e_in), (e_in, e_out)];

        let mut grid = vec![0u32; N_ROWS * N_COLS];
        let mut lower = vec![0u32; N_ROWS * N_COLS];
        let mut next = 0u32;
        let is_slit = |r: usize, c: usize| {
            (r == mouth_row && c > mouth_cols.0 && c < mouth_cols.1)
                || (r == eye_row && eye_cols.iter().any(|&(c0, c1)| c > c0 && c < c1))
        };
        for r in 0..N_ROWS {
            for c in 0..N_COLS {
                grid[r * N_COLS + c] = next;
                next += 1;
            }
        }
        for r in 0..N_ROWS {
            for c in 0..N_COLS {
                lower[r * N_COLS + c] = if is_slit(r, c) {
                    next += 1;
                    next - 1
                } else {
                    grid[r * N_COLS + c]
                };
            }
        }
        let mut polygons: Polygons = Vec::new();
        for r in 0..N_ROWS - 1 {
            for c in 0..N_COLS - 1 {
                let p00 = grid[r * N_COLS + c];
                let p10 = grid[r * N_COLS + c + 1];
                let p01 = lower[(r + 1) * N_COLS + c];
                let p11 = lower[(r + 1) * N_COLS + c + 1];
                polygons.push(vec![p00, p10, p11]);
                polygons.push(vec![p00, p11, p01]);
            }
        }
        let mut eye_start = [0usize; 2];
        for (e, start) in eye_start.iter_mut().enumerate() {
            *start = next as usize + e * EYE_VERTICES;
        }
        for &s in &eye_start {
            let s = s as u32;
            let ring = |k: usize, j: usize| s + 1 + ((k - 1) * EYE_LON + (j % EYE_LON)) as u32;
            let back = s + EYE_VERTICES as u32 - 1;
            for j in 0..EYE_LON {
                polygons.push(vec![s, ring(1, j), ring(1, j + 1)]);
                for k in 1..EYE_LAT - 1 {
                    polygons.push(vec![ring(k, j), ring(k + 1, j), ring(k + 1, j + 1)]);
                    polygons.push(vec![ring(k, j), ring(k + 1, j + 1), ring(k, j + 1)]);
                }
                polygons.push(vec![ring(EYE_LAT - 1, j), back, ring(EYE_LAT - 1, j + 1)]);
            }
        }
        // A cap over the top of the head: a fan from the top row to one apex vertex.
        let apex = (next as usize + 2 * EYE_VERTICES) as u32;
        for c in 0..N_COLS - 1 {
            let r = N_ROWS - 1;
            polygons.push(vec![grid[r * N_COLS + c], grid[r * N_COLS + c + 1], apex]);
        }
        let n_vertices = apex as usize + 1;
        Layout {
            rows,
            cols,
            mouth_row,
            mouth_cols,
            eye_row,
            eye_cols,
            grid,
            lower,
            eye_start,
            n_vertices,
            polygons,
        }
    }

    /// Vertex of grid node (row, col); on a slit, the upper copy.
    pub(crate) fn upper(&self, r: usize, c: usize) -> usize {
        self.grid[r * N_COLS + c] as usize
    }

    /// Vertex of grid node (row, col); on a slit, the lower copy.
    pub(crate) fn lower(&self, r: usize, c: usize) -> usize {
        self.lower[r * N_COLS + c] as usize
    }

    /// Whether (row, col) is on a slit (has two vertices).
    pub(crate) fn is_slit(&self, r: usize, c: usize) -> bool {
        self.upper(r, c) != self.lower(r, c)
    }

    /// The apex vertex capping the top of the head.
    pub(crate) fn apex(&self) -> usize {
        self.n_vertices - 1
    }

    /// Number of grid vertices including slit copies (eyeballs follow them).
    pub(crate) fn n_grid_vertices(&self) -> usize {
        self.eye_start[0]
    }
}
