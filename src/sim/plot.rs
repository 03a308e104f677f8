//! The trial plot: commanded (blue) and actual (red) position of every channel over time,
//! each channel in its own panel, its neutral dotted, the disconnects shaded grey with a
//! dark line where the link dropped.
//!
//! Drawn with plotters' bitmap backend into memory and written as PNG with the `png` crate.
//! Text needs a font: [`register_font_file`] loads one into plotters' font table (a
//! process-wide table owned by plotters, so the binary calls it, once); without one the plot
//! is drawn without any text, never panicking.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use super::trial::Trace;

/// Font files tried by [`find_font`], in order (Debian's `fonts-dejavu-core` first).
pub const FONT_CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Why a plot could not be drawn or written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("drawing the plot: {0}")]
    Draw(String),
    /// Writing the PNG failed.
    #[error("{path}: {message}")]
    Write {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// Nothing to draw.
    #[error("the trace is empty (no samples or no channels)")]
    Empty,
}

/// The first font of `FAPSTREAM_PLOT_FONT` (if set) and [`FONT_CANDIDATES`] that exists.
pub fn find_font() -> Option<PathBuf> {
    let from_env = std::env::var_os("FAPSTREAM_PLOT_FONT").map(PathBuf::from);
    from_env
        .into_iter()
        .chain(FONT_CANDIDATES.iter().map(PathBuf::from))
        .find(|p| p.is_file())
}

static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Loads a TrueType/OpenType font and registers it with plotters as `sans-serif`. Plotters
/// keeps fonts in a process-wide table for the life of the process, so the bytes are kept
/// (leaked) once; later calls do nothing and return the first call's result.
pub fn register_font_file(path: &Path) -> bool {
    *REGISTERED.get_or_init(|| {
        let Ok(bytes) = std::fs::read(path) else {
            return false;
        };
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
    })
}

/// Whether a font was registered, so that text can be drawn.
pub fn has_font() -> bool {
    REGISTERED.get().copied().unwrap_or(false)
}

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Draws `trace` into an RGB buffer of `width` x `height`; text only when `labels` (which
/// needs [`has_font`]).
pub fn render_rgb(
    trace: &Trace,
    width: u32,
    height: u32,
    labels: bool,
) -> Result<Vec<u8>, PlotError> {
    let n = trace.names.len();
    if n == 0 || trace.t_ms.is_empty() {
        return Err(PlotError::Empty);
    }
    let labels = labels && has_font();
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let body = if labels {
            let (top, body) = root.split_vertically(28);
            top.draw(&Text::new(
                "commanded (blue) and actual (red) position per channel; grey: link down",
                (10, 6),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(draw_err)?;
            body
        } else {
            root.clone()
        };
        let cols = if n > 8 {
            3
        } else if n > 3 {
            2
        } else {
            1
        };
        let rows = n.div_ceil(cols);
        let t_end = trace.t_ms.last().copied().unwrap_or(1.0).max(1.0);
        let panels = body.split_evenly((rows, cols));
        for (i, panel) in panels.iter().enumerate().take(n) {
            draw_channel(panel, trace, i, t_end, labels)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// Draws channel `i` of `trace` into its `panel`: the outages, the neutral line, the
/// commanded and actual positions (axes and caption only when `labels`).
fn draw_channel(
    panel: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    trace: &Trace,
    i: usize,
    t_end: f64,
    labels: bool,
) -> Result<(), PlotError> {
    let (lo, neutral, hi) = trace.ranges[i];
    let pad = f64::from((hi - lo).max(1.0)) * 0.06;
    let (y0, y1) = (f64::from(lo) - pad, f64::from(hi) + pad);
    let mut builder = ChartBuilder::on(panel);
    builder.margin(6);
    if labels {
        builder
            .caption(&trace.names[i], ("sans-serif", 14))
            .x_label_area_size(18)
            .y_label_area_size(44);
    }
    let mut chart = builder
        .build_cartesian_2d(0f64..t_end, y0..y1)
        .map_err(draw_err)?;
    if labels {
        chart
            .configure_mesh()
            .x_labels(5)
            .y_labels(3)
            .light_line_style(WHITE)
            .label_style(("sans-serif", 11))
            .x_label_formatter(&|x| format!("{:.0} s", x / 1000.0))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(draw_err)?;
    } else {
        let area = chart.plotting_area();
        area.draw(&Rectangle::new(
            [(0.0, y0), (t_end, y1)],
            BLACK.stroke_width(1),
        ))
        .map_err(draw_err)?;
    }
    for &(a, b) in &trace.outages {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (b, y1)],
                RGBColor(225, 225, 225).filled(),
            )))
            .map_err(draw_err)?;
        chart
            .draw_series(LineSeries::new(
                [(a, y0), (a, y1)],
                RGBColor(60, 60, 60).stroke_width(2),
            ))
            .map_err(draw_err)?;
    }
    let neutral_line = [(0.0, f64::from(neutral)), (t_end, f64::from(neutral))];
    chart
        .draw_series(DashedLineSeries::new(
            neutral_line,
            4,
            4,
            RGBColor(120, 120, 120).into(),
        ))
        .map_err(draw_err)?;
    let series = |v: &[f32]| -> Vec<(f64, f64)> {
        trace
            .t_ms
            .iter()
            .zip(v)
            .map(|(&t, &p)| (t, f64::from(p)))
            .collect()
    };
    chart
        .draw_series(LineSeries::new(
            series(&trace.commanded[i]),
            BLUE.stroke_width(1),
        ))
        .map_err(draw_err)?;
    chart
        .draw_series(LineSeries::new(
            series(&trace.actual[i]),
            RED.stroke_width(1),
        ))
        .map_err(draw_err)?;
    Ok(())
}

/// Draws `trace` (see [`render_rgb`]) and writes it to `path` as PNG.
pub fn write_png(trace: &Trace, path: &Path, labels: bool) -> Result<(), PlotError> {
    let n = trace.names.len().max(1);
    let (width, height) = (
        1400u32,
        (170 * n.div_ceil(if n > 8 {
            3
        } else if n > 3 {
            2
        } else {
            1
        }) + 40) as u32,
    );
    let rgb = render_rgb(trace, width, height, labels)?;
    let werr = |message: String| PlotError::Write {
        path: path.display().to_string(),
        message,
    };
    let file = std::fs::File::create(path).map_err(|e| werr(e.to_string()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| werr(e.to_string()))?;
    writer
        .write_image_data(&rgb)
        .map_err(|e| werr(e.to_string()))?;
    writer.finish().map_err(|e| werr(e.to_string()))?;
    Ok(())
}
