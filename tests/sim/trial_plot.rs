//! The trial plot: ticks at any duration, both lines visible where they overlap, and image
//! paths that are not PNG refused.

use fapstream::sim::plot::{self, PlotError, columns, plot_size, render_rgb, time_ticks};
use fapstream::sim::trial::Trace;

use crate::cli_support::{fapstream, stderr};
use crate::common::head_path;

fn labels(t_end_ms: f64) -> Vec<String> {
    time_ticks(t_end_ms, 6)
        .into_iter()
        .map(|t| t.label)
        .collect()
}

#[test]
fn time_ticks_are_round_distinct_and_fit_any_duration() {
    assert_eq!(labels(2000.0), ["0 s", "0.5 s", "1 s", "1.5 s", "2 s"]);
    assert_eq!(
        labels(500.0),
        ["0 s", "0.1 s", "0.2 s", "0.3 s", "0.4 s", "0.5 s"]
    );
    assert_eq!(
        labels(10_000.0),
        ["0 s", "2 s", "4 s", "6 s", "8 s", "10 s"]
    );
    assert_eq!(
        labels(300_000.0),
        ["0 min", "1 min", "2 min", "3 min", "4 min", "5 min"]
    );
    for t_end in [
        1.0,
        37.0,
        480.0,
        999.0,
        1250.0,
        3300.0,
        61_000.0,
        7_200_000.0,
        4e7,
    ] {
        let ticks = time_ticks(t_end, 6);
        let names: Vec<&String> = ticks.iter().map(|t| &t.label).collect();
        assert!((2..=6).contains(&ticks.len()), "{t_end} ms: {names:?}");
        assert_eq!(ticks[0].at_ms, 0.0);
        assert!(
            ticks.last().unwrap().at_ms <= t_end + 1e-9,
            "{t_end}: {names:?}"
        );
        // The ticks span most of the axis, and no two labels are the same.
        assert!(
            ticks.last().unwrap().at_ms >= t_end / 3.0,
            "{t_end}: {names:?}"
        );
        let mut unique = names.clone();
        unique.dedup();
        assert_eq!(unique, names, "{t_end} ms");
    }
}

/// A two-channel trace in which actual follows commanded exactly on channel 0.
fn trace() -> Trace {
    let t_ms: Vec<f64> = (0..=200).map(|k| k as f64 * 10.0).collect();
    let wave: Vec<f32> = t_ms
        .iter()
        .map(|t| 1500.0 + 200.0 * (t / 300.0).sin() as f32)
        .collect();
    Trace {
        names: vec!["jaw".into(), "neck".into()],
        ranges: vec![(1200.0, 1500.0, 1800.0); 2],
        commanded: vec![wave.clone(), wave.clone()],
        actual: vec![wave.clone(), vec![1500.0; t_ms.len()]],
        t_ms,
        outages: vec![(800.0, 1100.0)],
        units: "us".into(),
    }
}

#[test]
fn commanded_and_actual_both_show_where_they_overlap() {
    let t = trace();
    let (w, h) = (800, 300);
    let rgb = render_rgb(&t, w, h, false).unwrap();
    let count = |c: [u8; 3]| rgb.chunks(3).filter(|p| *p == c).count();
    // The actual line is drawn over the commanded band: channel 0 (on top of each other)
    // still shows the band beside the line.
    let (band, line) = (count([110, 160, 235]), count([205, 85, 0]));
    assert!(band > 500 && line > 500, "band {band} px, line {line} px");
    let top_half = &rgb[..(w * h / 2 * 3) as usize];
    let band_top = top_half.chunks(3).filter(|p| *p == [110, 160, 235]).count();
    assert!(
        band_top > 200,
        "the band is hidden under the line where they overlap: {band_top}"
    );
    assert_eq!(columns(12), 3);
    assert!(
        plot_size(&Trace {
            names: vec![String::new(); 12],
            ..t
        })
        .1 >= 4 * 170
    );
}

#[test]
fn plots_refuse_paths_that_are_not_png() {
    let dir = tempfile::tempdir().unwrap();
    let jpg = dir.path().join("trial.jpg");
    let err = plot::write_png(&trace(), &jpg, false).unwrap_err();
    assert!(matches!(err, PlotError::Image(_)), "{err}");
    assert!(
        err.to_string().contains("cannot write .jpg images"),
        "{err}"
    );
    assert!(!jpg.exists());
    plot::write_png(&trace(), &dir.path().join("trial.png"), false).unwrap();
    // The command refuses it before fitting anything.
    let profile = head_path("head3.toml");
    let out = fapstream(&[
        "trial",
        "--profile",
        profile.to_str().unwrap(),
        "--plot",
        jpg.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("--plot") && stderr(&out).contains(".jpg"),
        "{}",
        stderr(&out)
    );
    assert!(!jpg.exists());
}
