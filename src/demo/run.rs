//! [`run`]: the demo's stages in order, each said to the [`Observer`], and its summary.

use std::path::{Path, PathBuf};

use super::figures::{self, Figure};
use super::page::{self, Entry};
use super::programme::{self, Programme};
use super::stream::{self, Extra, Streamed};
use super::synth::{self, Trained};
use super::{DemoConfig, DemoError, Observer, budget, check, spoken};
use crate::sim::link::LinkSpec;

/// What the demo did.
#[derive(Clone, Debug)]
pub struct DemoReport {
    /// The summary, one line each (also on the page).
    pub summary: Vec<String>,
    /// The output directory.
    pub out: PathBuf,
    /// Frames of the programme.
    pub frames: usize,
}

/// Runs the whole demo with `extra` destinations beside its own, saying its stages to
/// `observer` and its summary line by line at the end. The recording, the pictures and
/// `index.html` stay in `config.out`. Fails after the summary when a destination of
/// `extra` never answered or refused (silence excused by `config.one_way`).
pub fn run(
    config: &DemoConfig,
    extra: Extra,
    observer: &mut dyn Observer,
) -> Result<DemoReport, DemoError> {
    check(config.people >= 4, || {
        "--people must be at least 4 (the programme mixes the styles of p0..p3)".into()
    })?;
    let rate = config.rate.max(1);
    let spec = LinkSpec::parse(&config.link)?;
    let profile = stream::head_profile(config.head_id)?;
    let out = config.out.as_path();
    std::fs::create_dir_all(out).map_err(DemoError::io(format!("creating {}", out.display())))?;
    let extras = extra.addresses.clone();

    observer.stage("building the built-in face and training the model", 0);
    let trained = synth::train(config.people)?;
    observer.stage("measuring the model's training error", 0);
    let error = synth::training_error(&trained.data, &trained.model)?;
    observer.stage(
        "composing the programme (two expressions and a sentence)",
        0,
    );
    let said = spoken::speak(&config.sentence)?;
    let prog = programme::compose(
        &trained.model,
        &config.programme,
        config.frames,
        &said,
        rate,
    )?;
    let n = prog.frames.len();
    observer.stage(
        &format!("streaming {n} frames in real time at {rate} frames/s"),
        n as u64,
    );
    let streamed =
        stream::stream_programme(&prog.frames, rate, &profile, &spec, out, extra, observer)?;
    let mut summary = vec![format!(
        "fapstream demo: the built-in face learned, a programme performed at {rate} frames/s and streamed in real time; everything is in {}",
        out.display()
    )];
    summary.extend(model_lines(&trained, &error));
    summary.extend(programme_lines(&prog, &said.how, rate));
    summary.extend(super::report::report(&streamed, &prog.frames, &spec)?);
    summary.extend(budget::report(&largest(&prog))?);
    observer.stage("drawing the figures", 5);
    let entries = draw(&trained, &prog, &streamed, config, rate, observer)?;
    summary.push(format!(
        "pictures: {} ({})",
        out.join("index.html").display(),
        entries
            .iter()
            .map(|e| e.file.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    page::write(out, &entries, &other_files(), &summary)?;
    observer.stage("done", 0);
    for line in &summary {
        observer.line(line);
    }
    let failed: Vec<String> = (streamed.status.sinks.iter())
        .filter(|k| extras.contains(&k.address))
        .filter_map(|k| {
            let state = k.device_state.as_ref()?;
            state
                .fails_run(config.one_way)
                .then(|| format!("{}: {state}", k.address))
        })
        .collect();
    if !failed.is_empty() {
        return Err(DemoError::Devices(failed));
    }
    Ok(DemoReport {
        summary,
        out: out.to_path_buf(),
        frames: n,
    })
}

/// The files besides the pictures the demo leaves in its output directory, each with what
/// it is.
fn other_files() -> Vec<(&'static str, &'static str)> {
    let mut files = vec![(
        stream::RECORDING,
        "the programme as streamed, an MPEG-4 .fap file (Xface's profile: FAP 1 kept)",
    )];
    #[cfg(unix)]
    files.extend(super::boards::FILES);
    files
}

/// The frame with the most FAPs.
fn largest(prog: &Programme) -> fapstream_protocol::FapValues {
    (prog.frames.iter())
        .max_by_key(|v| v.mask.count())
        .copied()
        .unwrap_or_default()
}

/// The model's lines: the dataset, the fit and the training error.
fn model_lines(t: &Trained, e: &synth::TrainingError) -> Vec<String> {
    vec![
        format!("model: {}", synth::dataset_line(t)),
        format!(
            "  GRBF ({} centres, thin-plate) + bilinear styles fitted in {:.2} s; training error (vRMSE of every training frame re-synthesised) {:.3} mm over {} frames, against {:.2} mm RMS of motion",
            t.model.config().centres,
            t.fit_s,
            e.vrmse_mm,
            e.frames,
            e.motion_mm
        ),
    ]
}

/// The programme's lines: its length and each part.
fn programme_lines(p: &Programme, how: &str, rate: u16) -> Vec<String> {
    let mut lines = vec![format!(
        "programme: {} frames ({:.1} s at {rate} frames/s), {} FAPs per expression frame, {:.1} µs per frame to synthesise and extract:",
        p.frames.len(),
        p.frames.len() as f64 / f64::from(rate),
        p.faps_per_frame,
        p.per_frame.as_secs_f64() * 1e6
    )];
    for (i, s) in p.segments.iter().enumerate() {
        lines.push(format!(
            "  {}. {}: frames {}..{}",
            i + 1,
            s.label,
            s.start,
            s.start + s.len
        ));
    }
    lines.push(format!("  speech: {how}"));
    lines
}

/// Writes the pictures and returns the page's entries.
fn draw(
    t: &Trained,
    prog: &Programme,
    streamed: &Streamed,
    config: &DemoConfig,
    rate: u16,
    observer: &mut dyn Observer,
) -> Result<Vec<Entry>, DemoError> {
    let out = config.out.as_path();
    let model = &t.model;
    // Fig. 1 shows the two people furthest from the mean face: a caricature exaggerates them
    // the most.
    let chosen = figures::furthest_from_mean(&t.data, 2);
    let people: Vec<&str> = chosen.iter().map(|(p, _)| *p).collect();
    let originals: Vec<&[f64]> = chosen.iter().map(|(_, f)| *f).collect();
    let mut entries = Vec::new();
    let f1 = figures::fig1(model, &originals, &people, &out.join("fig1-caricature.png"))?;
    entries.push(entry(&f1, out, "Fig. 1: geometry caricature",
        &format!("Rows {}, the two people furthest from the mean face; columns: the person's training face, then the model's geometry at gamma = 0 (the mean face), 0.7, 1.0 (the person) and 1.3 (a caricature).", people.join(" and "))));
    observer.advance(1);
    let f2 = figures::fig2(model, "smile", &out.join("fig2-intensity.png"))?;
    entries.push(entry(&f2, out, "Fig. 2: motion intensity",
        "A smile in the mean style from neutral (left) to its peak (right); rows tau = 0.5, 1.0, 1.25 and 1.75, milder to stronger than learned."));
    observer.advance(2);
    let style = config
        .programme
        .first()
        .map(|c| c.style(model))
        .transpose()?;
    let style = style.unwrap_or_else(|| crate::model::Style::mean(model.people().len()));
    let (f3, r) = figures::fig3b(model, &style, &out.join("fig3b-resynthesis.png"))?;
    entries.push(entry(&f3, out, "Fig. 3(b): FAP-driven re-synthesis",
        &format!("Top: the neutral face with its MPEG-4 feature points marked in yellow (the ones the face does not hide), then smile, surprise and anger at their peak as the model synthesises them (the programme's first style); bottom: the neutral face moved by the FAPs extracted from each (vRMSE {:.2} mm against {:.2} mm RMS of motion).", r.vrmse_mm, r.motion_mm)));
    observer.advance(3);
    draw_plots(prog, streamed, out, rate, &mut entries)?;
    observer.advance(5);
    Ok(entries)
}

/// The FAP curves and the head's positions (with the `plot` feature).
#[cfg(feature = "plot")]
fn draw_plots(
    prog: &Programme,
    streamed: &Streamed,
    out: &Path,
    rate: u16,
    entries: &mut Vec<Entry>,
) -> Result<(), DemoError> {
    let path = out.join("fap-curves.png");
    let size = super::curves::write_curves(&prog.frames, &prog.segments, rate, &path)?;
    entries.push(entry(&Figure { path, size }, out, "FAP curves of the programme",
        "The FAPs that move most, in FAPU, frame by frame as streamed; shaded bands are the programme's parts (smile, surprise, the spoken sentence)."));
    let path = out.join("head-channels.png");
    crate::sim::plot::write_png(&streamed.trace, &path, crate::sim::plot::has_font())?;
    let size = png_size(&path)?;
    entries.push(entry(&Figure { path, size }, out, "The head: commanded and actual position",
        "Every channel of the 12-channel example head on the simulator, in µs of servo pulse: commanded (the wide light band) from the frames that crossed the 115,200 baud link with light loss, actual (the thin dark line) as the simulated servos followed."));
    Ok(())
}

/// Without the `plot` feature there are no plots.
#[cfg(not(feature = "plot"))]
fn draw_plots(
    _: &Programme,
    _: &Streamed,
    _: &Path,
    _: u16,
    _: &mut Vec<Entry>,
) -> Result<(), DemoError> {
    Ok(())
}

/// A PNG's size from its header.
#[cfg(feature = "plot")]
fn png_size(path: &Path) -> Result<(u32, u32), DemoError> {
    let file =
        std::fs::File::open(path).map_err(DemoError::io(format!("reading {}", path.display())))?;
    let reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .map_err(|e| DemoError::Check(format!("{}: {e}", path.display())))?;
    let info = reader.info();
    Ok((info.width, info.height))
}

/// The page's entry for `f` (its file relative to `out`).
fn entry(f: &Figure, out: &Path, title: &str, explanation: &str) -> Entry {
    let file = f
        .path
        .strip_prefix(out)
        .unwrap_or(&f.path)
        .display()
        .to_string();
    Entry {
        title: title.into(),
        file,
        explanation: format!("{explanation} ({} x {} px)", f.size.0, f.size.1),
    }
}
