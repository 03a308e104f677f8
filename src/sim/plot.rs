//! The trial plot: commanded (a wide light-blue band) and actual (a thin dark-orange line
//! drawn over it, so both show where they overlap) position of every channel over time, each
//! channel in its own panel with its unit on the y axis, its neutral dashed, the disconnects
//! shaded grey with a dark line where the link dropped, a legend above. The time axis is
//! ticked at round steps for any duration ([`time_ticks`]: 0.1 s to minutes, never two equal
//! labels).
//!
//! Drawn with plotters' bitmap backend into memory and written as PNG through
//! [`crate::render::Image::save_png`] (a path that is not `.png` is refused).
//! Text needs a font: [`register_font_file`] loads one into plotters' font table (a
//! process-wide table owned by plotters, so the binary calls it, once); without one the plot
//! is drawn without any text, never panicking.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

use super::trial::Trace;
use crate::render::{Image, ImageError};

/// Commanded position: a wide, light band.
const COMMANDED: RGBColor = RGBColor(110, 160, 235);
/// Actual position: a thin, dark line over the band.
const ACTUAL: RGBColor = RGBColor(205, 85, 0);
/// Neutral: dashed grey.
const NEUTRAL: RGBColor = RGBColor(120, 120, 120);
/// Link down: a light grey box.
const OUTAGE: RGBColor = RGBColor(225, 225, 225);
/// Height of the legend above the panels, px.
const LEGEND_PX: u32 = 30;
/// Most time ticks on a panel's axis.
const MAX_TIME_TICKS: usize = 6;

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
    /// The image could not be written (or its path is not `.png`).
    #[error(transparent)]
    Image(#[from] ImageError),
}

/// One labelled tick of a time axis.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeTick {
    /// Where, ms.
    pub at_ms: f64,
    /// Its label ("0.5 s", "2 min").
    pub label: String,
}

/// Steps a time axis may be ticked at, ms.
const TIME_STEPS_MS: [f64; 22] = [
    1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 250.0, 500.0, 1e3, 2e3, 5e3, 10e3, 15e3, 30e3,
    60e3, 120e3, 300e3, 600e3, 900e3, 1800e3,
];

/// Ticks for a time axis from 0 to `t_end_ms`: the smallest round step (1 ms .. 30 min, then
/// whole hours) that gives at most `max_ticks` ticks (at least 2), labelled in seconds with
/// as many decimals as the step needs, or in minutes for steps of whole minutes. Labels are
/// distinct and in order.
pub fn time_ticks(t_end_ms: f64, max_ticks: usize) -> Vec<TimeTick> {
    let t_end = if t_end_ms.is_finite() && t_end_ms > 0.0 {
        t_end_ms
    } else {
        1.0
    };
    let max_ticks = max_ticks.max(2);
    let fits = |step: f64| ((t_end / step).floor() as usize) < max_ticks;
    let step = TIME_STEPS_MS
        .iter()
        .copied()
        .find(|&s| fits(s))
        .unwrap_or_else(|| {
            let hours = (t_end / 3.6e6 / (max_ticks - 1) as f64).ceil().max(1.0);
            hours * 3.6e6
        });
    let count = (t_end / step + 1e-9).floor() as usize;
    (0..=count)
        .map(|k| {
            let at_ms = k as f64 * step;
            TimeTick {
                at_ms,
                label: time_label(at_ms, step),
            }
        })
        .collect()
}

/// `at_ms` as a label on an axis ticked every `step_ms`.
fn time_label(at_ms: f64, step_ms: f64) -> String {
    if step_ms >= 60e3 && (step_ms % 60e3) == 0.0 {
        return format!("{} min", (at_ms / 60e3).round());
    }
    let decimals = (0..4)
        .find(|&d| {
            let scaled = step_ms / 1e3 * 10f64.powi(d);
            (scaled - scaled.round()).abs() < 1e-6
        })
        .unwrap_or(3) as usize;
    let text = format!("{:.*}", decimals, at_ms / 1e3);
    let text = if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    };
    format!("{text} s")
}

/// Columns of the plot's panels for `n` channels (readable at 1400 px: at most four).
pub fn columns(n: usize) -> usize {
    match n {
        0..=3 => 1,
        4..=8 => 2,
        9..=18 => 3,
        _ => 4,
    }
}

/// `units` as an axis shows them ("us" is written µs).
fn unit_label(units: &str) -> &str {
    match units {
        "us" => "µs",
        "" => "device units",
        u => u,
    }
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

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Draws `trace` into an RGB buffer of `width` x `height`; text (legend, captions, axes)
/// only when `labels` (which needs [`has_font`]).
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
            let (top, body) = root.split_vertically(LEGEND_PX);
            draw_legend(&top, unit_label(&trace.units))?;
            body
        } else {
            root.clone()
        };
        let cols = columns(n);
        let rows = n.div_ceil(cols);
        let t_end = trace.t_ms.last().copied().unwrap_or(1.0).max(1.0);
        let ticks = time_ticks(t_end, MAX_TIME_TICKS);
        let panels = body.split_evenly((rows, cols));
        for (i, panel) in panels.iter().enumerate().take(n) {
            draw_channel(panel, trace, i, (t_end, &ticks), labels)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// The legend: a sample of each line and what it means, and the unit of the y axes.
fn draw_legend(top: &Area<'_>, units: &str) -> Result<(), PlotError> {
    let font = ("sans-serif", 15).into_font();
    let y = 15;
    let mut x = 12;
    let mut item = |sample: &dyn Fn(i32) -> Result<(), PlotError>, text: &str| {
        sample(x)?;
        top.draw(&Text::new(text.to_string(), (x + 34, y - 8), font.clone()))
            .map_err(draw_err)?;
        x += 60 + 9 * text.chars().count() as i32;
        Ok::<(), PlotError>(())
    };
    let line = |colour: RGBColor, width: u32| {
        move |x: i32| {
            top.draw(&PathElement::new(
                [(x, y), (x + 28, y)],
                colour.stroke_width(width),
            ))
            .map_err(draw_err)
        }
    };
    item(&line(COMMANDED, 5), "commanded")?;
    item(&line(ACTUAL, 2), "actual")?;
    item(
        &|x| {
            top.draw(&PathElement::new(
                [(x, y), (x + 10, y)],
                NEUTRAL.stroke_width(1),
            ))
            .and_then(|_| {
                top.draw(&PathElement::new(
                    [(x + 16, y), (x + 26, y)],
                    NEUTRAL.stroke_width(1),
                ))
            })
            .map_err(draw_err)
        },
        "neutral",
    )?;
    item(
        &|x| {
            top.draw(&Rectangle::new(
                [(x, y - 7), (x + 28, y + 7)],
                OUTAGE.filled(),
            ))
            .map_err(draw_err)
        },
        "link down",
    )?;
    item(
        &|_| Ok(()),
        &format!("position per channel, {units}; time in s"),
    )
}

/// Draws channel `i` of `trace` into its `panel`: the outages, the neutral line, the
/// commanded band and the actual line over it (axes, unit and caption only when `labels`).
fn draw_channel(
    panel: &Area<'_>,
    trace: &Trace,
    i: usize,
    (t_end, ticks): (f64, &[TimeTick]),
    labels: bool,
) -> Result<(), PlotError> {
    let (lo, neutral, hi) = trace.ranges[i];
    let pad = f64::from((hi - lo).max(1.0)) * 0.06;
    let (y0, y1) = (f64::from(lo) - pad, f64::from(hi) + pad);
    let mut builder = ChartBuilder::on(panel);
    // The right margin leaves room for the last time tick's label ("10 s"), centred on
    // the axis's end.
    builder.margin(6).margin_right(20);
    if labels {
        builder
            .caption(&trace.names[i], ("sans-serif", 14))
            .x_label_area_size(18)
            .y_label_area_size(58);
    }
    let mut chart = builder
        .build_cartesian_2d(0f64..t_end, y0..y1)
        .map_err(draw_err)?;
    if labels {
        let decimals = if hi - lo < 10.0 { 1 } else { 0 };
        chart
            .configure_mesh()
            .x_labels(0)
            .y_labels(3)
            .light_line_style(WHITE)
            .label_style(("sans-serif", 11))
            .y_label_formatter(&|y| format!("{y:.decimals$}"))
            .y_desc(unit_label(&trace.units))
            .axis_desc_style(("sans-serif", 11))
            .draw()
            .map_err(draw_err)?;
        draw_time_axis(panel, &chart, ticks, (y0, y1))?;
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
                OUTAGE.filled(),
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
        .draw_series(DashedLineSeries::new(neutral_line, 4, 4, NEUTRAL.into()))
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
            COMMANDED.stroke_width(5),
        ))
        .map_err(draw_err)?;
    chart
        .draw_series(LineSeries::new(
            series(&trace.actual[i]),
            ACTUAL.stroke_width(2),
        ))
        .map_err(draw_err)?;
    Ok(())
}

/// The time axis of a panel: a grid line and a label at each of `ticks`, the labels centred
/// under the plotting area.
fn draw_time_axis(
    panel: &Area<'_>,
    chart: &ChartContext<'_, BitMapBackend<'_>, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ticks: &[TimeTick],
    (y0, y1): (f64, f64),
) -> Result<(), PlotError> {
    let base = panel.get_base_pixel();
    let style = ("sans-serif", 11)
        .into_font()
        .into_text_style(panel)
        .pos(Pos::new(HPos::Center, VPos::Top));
    for t in ticks {
        let grid = [(t.at_ms, y0), (t.at_ms, y1)];
        chart
            .plotting_area()
            .draw(&PathElement::new(grid, RGBColor(232, 232, 232)))
            .map_err(draw_err)?;
        let (x, y) = chart.backend_coord(&(t.at_ms, y0));
        let at = (x - base.0, y - base.1 + 3);
        panel
            .draw(&Text::new(t.label.clone(), at, style.clone()))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// The size [`write_png`] draws `trace` at: 1400 px wide, 170 px per row of panels plus the
/// legend.
pub fn plot_size(trace: &Trace) -> (u32, u32) {
    let n = trace.names.len().max(1);
    let rows = n.div_ceil(columns(n)) as u32;
    (1400, 170 * rows + LEGEND_PX + 10)
}

/// Draws `trace` (see [`render_rgb`]) at [`plot_size`] and writes it to `path` as PNG; a
/// path that is not `.png` is refused before anything is drawn.
pub fn write_png(trace: &Trace, path: &Path, labels: bool) -> Result<(), PlotError> {
    crate::render::check_png_path(path)?;
    let (width, height) = plot_size(trace);
    let data = render_rgb(trace, width, height, labels)?;
    Image {
        width,
        height,
        data,
    }
    .save_png(path)?;
    Ok(())
}
