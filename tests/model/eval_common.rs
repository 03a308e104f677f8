//! Small datasets shared by the eval tests.

#![allow(dead_code)]

use fapstream::face::builtin::{BuiltinOptions, dataset};
use fapstream::face::{Dataset, FeatureMap, MeshSequence, Sequence};

/// The built-in face reduced for debug-build tests: `people` x the first `expressions`
/// built-in expressions x `frames` frames, keeping every `step`-th vertex plus every feature
/// vertex (features remapped, topology dropped).
pub fn small_builtin(people: usize, expressions: usize, frames: usize, step: usize) -> Dataset {
    let full = dataset(&BuiltinOptions {
        people,
        frames,
        expressions: ["smile", "surprise", "anger", "sadness"][..expressions]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        ..BuiltinOptions::default()
    });
    subsample(&full, step)
}

/// Keeps every `step`-th vertex and every feature vertex of `data`.
pub fn subsample(data: &Dataset, step: usize) -> Dataset {
    let n = data.n_vertices();
    let mut keep: Vec<bool> = (0..n).map(|i| i % step == 0).collect();
    for (_, v) in data.features.iter() {
        keep[v.vertex] = true;
    }
    let mut new_index = vec![usize::MAX; n];
    let mut kept = Vec::new();
    for (i, &k) in keep.iter().enumerate() {
        if k {
            new_index[i] = kept.len();
            kept.push(i);
        }
    }
    let mut features = FeatureMap::new();
    for (p, v) in data.features.iter() {
        features.insert(p, new_index[v.vertex], v.estimated);
    }
    let sequences = data
        .sequences
        .iter()
        .map(|s| {
            let frames = s
                .frames
                .frames()
                .iter()
                .map(|f| {
                    kept.iter()
                        .flat_map(|&i| f[3 * i..3 * i + 3].to_vec())
                        .collect()
                })
                .collect();
            Sequence {
                person: s.person.clone(),
                expression: s.expression.clone(),
                frames: MeshSequence::new(kept.len(), frames).expect("consistent frames"),
            }
        })
        .collect();
    Dataset {
        units: data.units,
        fps: data.fps,
        topology: Vec::new(),
        features,
        sequences,
    }
}
