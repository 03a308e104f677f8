//! `fapstream dataset info DIR [--json]`: people, expressions, vertices, frames, units,
//! feature points.

use std::path::PathBuf;

use anyhow::Context;
use fapstream::face::Dataset;

/// Arguments of `dataset info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The dataset directory.
    pub dir: PathBuf,
    /// Prints one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// The JSON description of a dataset.
pub fn describe(d: &Dataset) -> serde_json::Value {
    let sequences: Vec<serde_json::Value> = d
        .sequences
        .iter()
        .map(|s| {
            serde_json::json!({
                "person": s.person,
                "expression": s.expression,
                "frames": s.frames.n_frames(),
                "head_pose": s.frames.head_pose.is_some(),
            })
        })
        .collect();
    let points: Vec<serde_json::Value> = d
        .features
        .iter()
        .map(|(p, v)| {
            serde_json::json!({"point": p.to_string(), "vertex": v.vertex, "estimated": v.estimated})
        })
        .collect();
    serde_json::json!({
        "people": d.people(),
        "expressions": d.expressions(),
        "vertices": d.n_vertices(),
        "sequences": sequences,
        "features": d.features.len(),
        "feature_points": points,
        "units": d.units.as_str(),
        "fps": d.fps,
        "polygons": d.topology.len(),
    })
}

/// Runs `dataset info`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let spinner =
        indicatif::ProgressBar::new_spinner().with_message(format!("loading {}", a.dir.display()));
    spinner.enable_steady_tick(std::time::Duration::from_millis(120));
    let loaded = Dataset::load(&a.dir);
    spinner.finish_and_clear();
    let d = loaded.with_context(|| format!("loading {}", a.dir.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&describe(&d))?);
        return Ok(());
    }
    let people = d.people();
    let exprs = d.expressions();
    println!("dataset {}", a.dir.display());
    println!(
        "  units: {} (loaded as mm), fps: {}",
        d.units.as_str(),
        d.fps
    );
    println!(
        "  vertices: {}, polygons: {}",
        d.n_vertices(),
        d.topology.len()
    );
    println!("  people ({}): {}", people.len(), people.join(", "));
    println!("  expressions ({}): {}", exprs.len(), exprs.join(", "));
    println!("  sequences ({}):", d.sequences.len());
    for s in &d.sequences {
        let pose = if s.frames.head_pose.is_some() {
            ", head pose"
        } else {
            ""
        };
        println!(
            "    {} / {}: {} frames{pose}",
            s.person,
            s.expression,
            s.frames.n_frames()
        );
    }
    let est = d.features.iter().filter(|(_, v)| v.estimated).count();
    let names: Vec<String> = d.features.iter().map(|(p, _)| p.to_string()).collect();
    println!(
        "  feature points ({}, {} estimated): {}",
        d.features.len(),
        est,
        names.join(" ")
    );
    Ok(())
}
