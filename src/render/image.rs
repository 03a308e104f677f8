//! An RGB image with PNG output.

use std::io::BufWriter;
use std::path::Path;

/// An 8-bit RGB image, row-major from the top-left corner.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height * 3` bytes, RGB.
    pub data: Vec<u8>,
}

/// Why an image could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be created or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file's extension names a format other than PNG (the format follows the
    /// extension; only PNG is written).
    #[error(
        "{path}: cannot write {format} images; only .png is supported (the format follows the file's extension)"
    )]
    Format {
        /// The file.
        path: String,
        /// The extension as given (`.jpg`), or "extension-less" when there is none.
        format: String,
    },
    /// PNG encoding failed.
    #[error("{path}: PNG encoding failed")]
    Png {
        /// The file.
        path: String,
        /// The cause.
        source: png::EncodingError,
    },
}

/// Refuses a path whose extension is not `.png` (any case), naming the extension: image
/// writers follow the file's extension and only write PNG.
pub fn check_png_path(path: &Path) -> Result<(), ImageError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(()),
        other => Err(ImageError::Format {
            path: path.display().to_string(),
            format: other.map_or("extension-less".to_string(), |e| format!(".{e}")),
        }),
    }
}

impl Image {
    /// A `width` x `height` image filled with `rgb`.
    pub fn new(width: u32, height: u32, rgb: [u8; 3]) -> Image {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(n * 3);
        for _ in 0..n {
            data.extend_from_slice(&rgb);
        }
        Image {
            width,
            height,
            data,
        }
    }

    /// The colour at (x, y), or `None` outside the image.
    pub fn get(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y as usize * self.width as usize + x as usize);
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    /// Sets (x, y) to `rgb`; ignored outside the image.
    pub fn set(&mut self, x: u32, y: u32, rgb: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.data[i..i + 3].copy_from_slice(&rgb);
        }
    }

    /// Copies `other` into this image with its top-left corner at (x0, y0), clipped.
    pub fn blit(&mut self, other: &Image, x0: u32, y0: u32) {
        for y in 0..other.height {
            for x in 0..other.width {
                if let Some(c) = other.get(x, y) {
                    self.set(x0 + x, y0 + y, c);
                }
            }
        }
    }

    /// The image encoded as PNG bytes.
    pub fn encode_png(&self) -> Result<Vec<u8>, png::EncodingError> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.width, self.height);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header()?;
            w.write_image_data(&self.data)?;
        }
        Ok(bytes)
    }

    /// Writes the image to `path` as PNG; a path not ending in `.png` is refused
    /// ([`check_png_path`]) before anything is written.
    pub fn save_png(&self, path: &Path) -> Result<(), ImageError> {
        check_png_path(path)?;
        let name = path.display().to_string();
        let file = std::fs::File::create(path).map_err(|source| ImageError::Io {
            path: name.clone(),
            source,
        })?;
        let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = |source| ImageError::Png {
            path: name.clone(),
            source,
        };
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&self.data).map_err(png_err)?;
        w.finish().map_err(png_err)?;
        Ok(())
    }
}
