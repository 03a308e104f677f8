//! Triangle and point rasterisation into a colour buffer with a z-buffer.

use super::image::Image;

/// A vertex in screen space: pixel x, pixel y (down), depth (larger is nearer), its colour
/// (0-255 per channel) and its normal in camera space (for shading per pixel).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct ScreenVertex {
    /// Pixel column.
    pub x: f64,
    /// Pixel row (grows downwards).
    pub y: f64,
    /// Depth, larger is nearer the viewer.
    pub depth: f64,
    /// Colour: shaded already for points, the surface colour for triangles.
    pub rgb: [f64; 3],
    /// Normal, camera space (triangles only).
    pub normal: [f64; 3],
}

/// A colour image with a depth buffer.
pub(crate) struct Canvas {
    /// The image being drawn.
    pub image: Image,
    depth: Vec<f64>,
}

impl Canvas {
    /// A canvas cleared to `background`.
    pub(crate) fn new(width: u32, height: u32, background: [u8; 3]) -> Canvas {
        Canvas {
            image: Image::new(width, height, background),
            depth: vec![f64::NEG_INFINITY; width as usize * height as usize],
        }
    }

    /// Fills a triangle, depth-tested: colour and normal interpolated across it, each pixel
    /// coloured by `shade(normal, colour)`.
    pub(crate) fn triangle(
        &mut self,
        v: [ScreenVertex; 3],
        shade: &dyn Fn([f64; 3], [f64; 3]) -> [f64; 3],
    ) {
        let (w, h) = (self.image.width as i64, self.image.height as i64);
        let area = edge(&v[0], &v[1], v[2].x, v[2].y);
        if area.abs() < 1e-12 {
            return;
        }
        let minx = v
            .iter()
            .map(|p| p.x)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as i64;
        let maxx = v
            .iter()
            .map(|p| p.x)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min((w - 1) as f64) as i64;
        let miny = v
            .iter()
            .map(|p| p.y)
            .fold(f64::INFINITY, f64::min)
            .floor()
            .max(0.0) as i64;
        let maxy = v
            .iter()
            .map(|p| p.y)
            .fold(f64::NEG_INFINITY, f64::max)
            .ceil()
            .min((h - 1) as f64) as i64;
        for py in miny..=maxy {
            let cy = py as f64 + 0.5;
            for px in minx..=maxx {
                let cx = px as f64 + 0.5;
                let w0 = edge(&v[1], &v[2], cx, cy) / area;
                let w1 = edge(&v[2], &v[0], cx, cy) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                    continue;
                }
                let d = w0 * v[0].depth + w1 * v[1].depth + w2 * v[2].depth;
                let i = (py * w + px) as usize;
                if d <= self.depth[i] {
                    continue;
                }
                self.depth[i] = d;
                let mix = |f: fn(&ScreenVertex) -> [f64; 3]| {
                    let (a, b, c) = (f(&v[0]), f(&v[1]), f(&v[2]));
                    [0, 1, 2].map(|k| w0 * a[k] + w1 * b[k] + w2 * c[k])
                };
                let rgb = shade(mix(|p| p.normal), mix(|p| p.rgb));
                let c = rgb.map(|x| x.round().clamp(0.0, 255.0) as u8);
                self.image.set(px as u32, py as u32, c);
            }
        }
    }

    /// Draws a square dot of `size` pixels, depth-tested.
    pub(crate) fn point(&mut self, v: ScreenVertex, size: i64) {
        let (w, h) = (self.image.width as i64, self.image.height as i64);
        let x0 = v.x.floor() as i64 - size / 2;
        let y0 = v.y.floor() as i64 - size / 2;
        for py in y0..y0 + size {
            for px in x0..x0 + size {
                if px < 0 || py < 0 || px >= w || py >= h {
                    continue;
                }
                let i = (py * w + px) as usize;
                if v.depth > self.depth[i] {
                    self.depth[i] = v.depth;
                    let c = v.rgb.map(|x| x.round().clamp(0.0, 255.0) as u8);
                    self.image.set(px as u32, py as u32, c);
                }
            }
        }
    }
}

fn edge(a: &ScreenVertex, b: &ScreenVertex, x: f64, y: f64) -> f64 {
    (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)
}
