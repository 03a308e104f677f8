//! Captions under the cells of a grid and a title above it ("gamma = 0.7", "person 2"), so a
//! figure says what each cell shows.

#[cfg(feature = "plot")]
use super::{BACKGROUND, image::Image, text::Font};

/// Colour of captions and titles.
pub const LABEL_RGB: [u8; 3] = [232, 232, 238];

/// What to write on a grid.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GridLabels {
    /// A line above the grid (`None`: no title band).
    pub title: Option<String>,
    /// One caption per cell, row by row, left to right (fewer than the cells, or empty
    /// strings: those cells' bands stay blank; none at all: no caption bands).
    pub captions: Vec<String>,
}

impl GridLabels {
    /// Labels with `captions` and no title.
    pub fn captions<S: Into<String>>(captions: impl IntoIterator<Item = S>) -> GridLabels {
        GridLabels {
            title: None,
            captions: captions.into_iter().map(Into::into).collect(),
        }
    }

    /// The same labels with `title` above the grid.
    pub fn with_title(mut self, title: impl Into<String>) -> GridLabels {
        self.title = Some(title.into());
        self
    }
}

/// Height of the caption band under each cell of height `cell_h`, pixels.
pub fn caption_band(cell_h: u32) -> u32 {
    (cell_h / 9).clamp(14, 48)
}

/// Height of the title band for cells of height `cell_h`, pixels.
pub fn title_band(cell_h: u32) -> u32 {
    caption_band(cell_h) * 3 / 2
}

/// `grid` (cells of `cell_w` x `cell_h`, as [`super::render_grid_views`] draws them) with a
/// caption band under every row of cells and, when `labels` has a title, a title band above:
/// the text in `font`, centred, shrunk to fit its cell. The grid's width is kept; its height
/// grows by the bands. (Cargo feature `plot`, which brings the font rasteriser.)
#[cfg(feature = "plot")]
pub fn label_grid(
    grid: &Image,
    cell_w: u32,
    cell_h: u32,
    labels: &GridLabels,
    font: &Font,
) -> Image {
    let (cell_w, cell_h) = (cell_w.max(1), cell_h.max(1));
    let cols = (grid.width / cell_w).max(1);
    let rows = grid.height.div_ceil(cell_h).max(1);
    let cap_h = if labels.captions.is_empty() {
        0
    } else {
        caption_band(cell_h)
    };
    let top = labels.title.as_ref().map_or(0, |_| title_band(cell_h));
    let mut out = Image::new(grid.width, top + rows * (cell_h + cap_h), BACKGROUND);
    for r in 0..rows {
        let y0 = top + r * (cell_h + cap_h);
        let band = crop(grid, 0, r * cell_h, grid.width, cell_h);
        out.blit(&band, 0, y0);
        if cap_h == 0 {
            continue;
        }
        for c in 0..cols {
            let Some(text) = labels.captions.get((r * cols + c) as usize) else {
                continue;
            };
            let cx = (c * cell_w) as f32 + cell_w as f32 / 2.0;
            let y = (y0 + cell_h) as f32 + cap_h as f32 * 0.12;
            write_fitted(&mut out, font, text, cx, y, cap_h as f32 * 0.7, cell_w);
        }
    }
    if let Some(title) = &labels.title {
        let cx = grid.width as f32 / 2.0;
        write_fitted(
            &mut out,
            font,
            title,
            cx,
            top as f32 * 0.15,
            top as f32 * 0.65,
            grid.width,
        );
    }
    out
}

/// Writes `text` centred on `cx` at `px` pixels, smaller when it would be wider than 95 % of
/// `room`.
#[cfg(feature = "plot")]
fn write_fitted(image: &mut Image, font: &Font, text: &str, cx: f32, y: f32, px: f32, room: u32) {
    let width = font.width(text, px);
    let fit = room as f32 * 0.95;
    let px = if width > fit { px * fit / width } else { px };
    font.draw_centred(image, text, cx, y, px, LABEL_RGB);
}

/// The `w` x `h` part of `image` whose top-left corner is (x0, y0), clipped.
#[cfg(feature = "plot")]
fn crop(image: &Image, x0: u32, y0: u32, w: u32, h: u32) -> Image {
    let mut out = Image::new(w, h, BACKGROUND);
    for y in 0..h {
        for x in 0..w {
            if let Some(c) = image.get(x0 + x, y0 + y) {
                out.set(x, y, c);
            }
        }
    }
    out
}
