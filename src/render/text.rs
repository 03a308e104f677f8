//! Text drawn into an [`Image`]: a TrueType/OpenType font loaded from a file (found at run
//! time, e.g. by `sim::plot::find_font`) and rasterised with ab_glyph, anti-aliased over
//! whatever is beneath. No process-wide state: each [`Font`] owns its bytes.

use std::path::Path;

use ab_glyph::{Font as _, FontVec, PxScale, ScaleFont, point};

use super::image::Image;

/// Why a font could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum FontError {
    /// No font file was found where fonts are looked for.
    #[error(
        "no font found for labels (install fonts-dejavu-core or set FAPSTREAM_PLOT_FONT to a .ttf file)"
    )]
    NotFound,
    /// The file could not be read.
    #[error("font {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a font ab_glyph can read.
    #[error("font {path}: not a TrueType/OpenType font")]
    Invalid {
        /// The file.
        path: String,
    },
}

/// A font to draw labels with.
#[derive(Debug)]
pub struct Font {
    font: FontVec,
}

impl Font {
    /// Loads the TrueType/OpenType font at `path`.
    pub fn load(path: &Path) -> Result<Font, FontError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| FontError::Io {
            path: name.clone(),
            source,
        })?;
        let font = FontVec::try_from_vec(bytes).map_err(|_| FontError::Invalid { path: name })?;
        Ok(Font { font })
    }

    /// Width of `text` at a height of `px` pixels, in pixels.
    pub fn width(&self, text: &str, px: f32) -> f32 {
        let scaled = self.font.as_scaled(PxScale::from(px));
        let mut x = 0.0;
        let mut prev = None;
        for c in text.chars() {
            let id = self.font.glyph_id(c);
            if let Some(p) = prev {
                x += scaled.kern(p, id);
            }
            x += scaled.h_advance(id);
            prev = Some(id);
        }
        x
    }

    /// Draws `text` in `rgb` at a height of `px` pixels, its top-left corner at (`x`, `y`),
    /// blended over the image (clipped at its edges).
    pub fn draw(&self, image: &mut Image, text: &str, x: f32, y: f32, px: f32, rgb: [u8; 3]) {
        let scale = PxScale::from(px);
        let scaled = self.font.as_scaled(scale);
        let baseline = y + scaled.ascent();
        let mut pen = x;
        let mut prev = None;
        for c in text.chars() {
            let id = self.font.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            let glyph = id.with_scale_and_position(scale, point(pen, baseline));
            pen += scaled.h_advance(id);
            prev = Some(id);
            let Some(outline) = self.font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, coverage| {
                let px_x = bounds.min.x as i64 + i64::from(gx);
                let px_y = bounds.min.y as i64 + i64::from(gy);
                blend(image, px_x, px_y, rgb, coverage);
            });
        }
    }

    /// Draws `text` centred horizontally on `cx`, its top at `y` (see [`Font::draw`]).
    pub fn draw_centred(
        &self,
        image: &mut Image,
        text: &str,
        cx: f32,
        y: f32,
        px: f32,
        rgb: [u8; 3],
    ) {
        let w = self.width(text, px);
        self.draw(image, text, cx - w / 2.0, y, px, rgb);
    }
}

/// Mixes `rgb` into pixel (x, y) by `coverage` (0-1); nothing outside the image.
fn blend(image: &mut Image, x: i64, y: i64, rgb: [u8; 3], coverage: f32) {
    let (Ok(x), Ok(y)) = (u32::try_from(x), u32::try_from(y)) else {
        return;
    };
    let Some(under) = image.get(x, y) else {
        return;
    };
    let a = coverage.clamp(0.0, 1.0);
    let mix = |k: usize| (f32::from(under[k]) * (1.0 - a) + f32::from(rgb[k]) * a).round() as u8;
    image.set(x, y, [mix(0), mix(1), mix(2)]);
}
