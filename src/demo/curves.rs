//! The programme's FAP curves: the FAPs that move most, one panel each, over the
//! programme's time, its parts shaded alternately and named. Drawn with plotters' bitmap
//! backend as [`crate::sim::plot`] draws the trial plot (text only when a font was
//! registered there, [`has_font`]), written through [`crate::render::Image`].

use std::path::Path;

use fapstream_protocol::FapValues;
use plotters::prelude::*;

use super::DemoError;
use super::programme::Segment;
use crate::fap::FAPS;
use crate::render::Image;
use crate::sim::plot::{PlotError, has_font};

/// Panels drawn at most.
const MAX_PANELS: usize = 10;
/// Plot width and panel height, px.
const WIDTH: u32 = 1400;
const PANEL_H: u32 = 110;

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// The low-level FAPs (3..=68) with the largest peak magnitude over `frames`, largest
/// first, at most ten, none that never moves.
pub fn busiest_faps(frames: &[FapValues]) -> Vec<usize> {
    let mut peaks: Vec<(usize, i32)> = (3..=68)
        .map(|n| {
            let peak = frames
                .iter()
                .filter_map(|v| v.get(n))
                .map(i32::abs)
                .max()
                .unwrap_or(0);
            (n, peak)
        })
        .filter(|&(_, p)| p > 0)
        .collect();
    peaks.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    peaks.into_iter().take(MAX_PANELS).map(|(n, _)| n).collect()
}

/// `FAP 3 open_jaw`.
fn fap_label(n: usize) -> String {
    let name = FAPS
        .iter()
        .find(|f| usize::from(f.number) == n)
        .map_or("", |f| f.name);
    format!("FAP {n} {name} (FAPU)")
}

/// Draws the curves of [`busiest_faps`] of `frames` (at `rate` Hz) with `segments` shaded,
/// and writes the PNG to `path`; returns its size.
pub fn write_curves(
    frames: &[FapValues],
    segments: &[Segment],
    rate: u16,
    path: &Path,
) -> Result<(u32, u32), DemoError> {
    let faps = busiest_faps(frames);
    if faps.is_empty() {
        return Err(PlotError::Empty.into());
    }
    let labels = has_font();
    let height = PANEL_H * faps.len() as u32 + if labels { 30 } else { 0 };
    let mut img = Image::new(WIDTH, height, [255, 255, 255]);
    {
        let root = BitMapBackend::with_buffer(&mut img.data, (WIDTH, height)).into_drawing_area();
        let body = if labels {
            let (top, body) = root.split_vertically(30);
            let names: Vec<String> = (segments.iter().enumerate())
                .map(|(i, s)| format!("{}: {}", i + 1, short(&s.label)))
                .collect();
            top.draw(&Text::new(
                format!("FAPs sent per frame; parts {}", names.join(" | ")),
                (10, 8),
                ("sans-serif", 14).into_font(),
            ))
            .map_err(draw_err)?;
            body
        } else {
            root.clone()
        };
        let t_end = frames.len().max(1) as f64 / f64::from(rate.max(1));
        for (panel, &n) in body.split_evenly((faps.len(), 1)).iter().zip(&faps) {
            draw_panel(panel, frames, segments, rate, n, t_end, labels)?;
        }
        root.present().map_err(draw_err)?;
    }
    img.save_png(path)?;
    Ok((WIDTH, height))
}

/// A part's label up to its style: `smile`, `"Hello..." spoken`.
fn short(label: &str) -> &str {
    label.split(" (").next().unwrap_or(label)
}

/// One FAP's panel.
fn draw_panel(
    panel: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    frames: &[FapValues],
    segments: &[Segment],
    rate: u16,
    n: usize,
    t_end: f64,
    labels: bool,
) -> Result<(), PlotError> {
    let values: Vec<(f64, f64)> = (frames.iter().enumerate())
        .map(|(i, v)| {
            let t = i as f64 / f64::from(rate.max(1));
            (t, f64::from(v.get(n).unwrap_or(0)))
        })
        .collect();
    let lo = values.iter().map(|p| p.1).fold(0.0, f64::min);
    let hi = values.iter().map(|p| p.1).fold(0.0, f64::max);
    let pad = (hi - lo).max(1.0) * 0.08;
    let (y0, y1) = (lo - pad, hi + pad);
    let mut builder = ChartBuilder::on(panel);
    builder.margin(5);
    if labels {
        builder
            .caption(fap_label(n), ("sans-serif", 13))
            .x_label_area_size(18)
            .y_label_area_size(50);
    }
    let mut chart = builder
        .build_cartesian_2d(0f64..t_end, y0..y1)
        .map_err(draw_err)?;
    let rate = f64::from(rate.max(1));
    for (i, s) in segments.iter().enumerate() {
        let shade = if i % 2 == 0 { 245 } else { 228 };
        let (a, b) = (s.start as f64 / rate, (s.start + s.len) as f64 / rate);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(a, y0), (b, y1)],
                RGBColor(shade, shade, 250).filled(),
            )))
            .map_err(draw_err)?;
    }
    if labels {
        chart
            .configure_mesh()
            .x_labels(8)
            .y_labels(3)
            .light_line_style(WHITE)
            .label_style(("sans-serif", 11))
            .x_label_formatter(&|x| format!("{x:.1} s"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw()
            .map_err(draw_err)?;
    }
    chart
        .draw_series(LineSeries::new(
            [(0.0, 0.0), (t_end, 0.0)],
            RGBColor(150, 150, 150).stroke_width(1),
        ))
        .map_err(draw_err)?;
    chart
        .draw_series(LineSeries::new(
            values,
            RGBColor(20, 60, 170).stroke_width(2),
        ))
        .map_err(draw_err)?;
    Ok(())
}
