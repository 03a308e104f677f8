//! `model::eval::run` on a small built-in dataset: deterministic output and every key of the
//! JSON object.

use crate::eval_common;

use fapstream::model::eval::{self, EvalOptions};

#[test]
fn eval_is_deterministic_and_complete() {
    let data = eval_common::small_builtin(4, 2, 16, 16);
    let opts = EvalOptions::default();
    let mut steps = Vec::new();
    let a = eval::run(&data, &opts, &mut |done, total, _| {
        steps.push((done, total))
    })
    .unwrap()
    .to_json();
    let b = eval::run(&data, &opts, &mut |_, _, _| {})
        .unwrap()
        .to_json();
    assert_eq!(a, b, "two runs must give byte-identical JSON");
    assert_eq!(steps.len(), eval::steps(&data));
    assert_eq!(steps.last(), Some(&(steps.len(), steps.len())));

    let v: serde_json::Value = serde_json::from_str(&a).unwrap();
    let num = |path: &[&str]| -> f64 {
        let mut x = &v;
        for p in path {
            x = x.get(p).unwrap_or_else(|| panic!("missing key {path:?}"));
        }
        x.as_f64()
            .unwrap_or_else(|| panic!("{path:?} is not a number: {x}"))
    };
    for k in [
        "train_vrmse_mm",
        "heldout_vrmse_mm",
        "new_person_even_odd_vrmse_mm",
        "new_person_half_vrmse_mm",
    ] {
        assert!(num(&[k]) >= 0.0);
    }
    for k in [
        "pca_matched_train_vrmse_mm",
        "neighbour_interp_heldout_vrmse_mm",
        "mean_style_even_odd_vrmse_mm",
        "mean_style_half_vrmse_mm",
    ] {
        assert!(num(&["baselines", k]) >= 0.0);
    }
    for k in ["new_person_even_odd_vrmse_mm", "new_person_half_vrmse_mm"] {
        assert!(num(&["improved", k]) >= 0.0);
    }
    assert_eq!(num(&["config", "centres"]), 10.0);
    assert_eq!(num(&["config", "lambda"]), 0.0);
    assert_eq!(num(&["config", "people"]), 4.0);
    assert_eq!(num(&["config", "expressions"]), 2.0);
    assert_eq!(num(&["config", "vertices"]), data.n_vertices() as f64);
    assert_eq!(num(&["config", "frames"]), 4.0 * 2.0 * 16.0);
    assert_eq!(v["config"]["kernel"], "tps");
    assert_eq!(v["config"]["side"], "soft");

    // Sanity of the figures: the exact-rank model reconstructs its training frames far
    // better than it predicts a new person, and the regions were found.
    assert!(num(&["train_vrmse_mm"]) < num(&["new_person_even_odd_vrmse_mm"]));
    assert!(num(&["config", "region_vertices", "mouth"]) > 0.0);
    assert!(num(&["config", "region_vertices", "eyes"]) > 0.0);
    // K matched to J_g + E J (N_c + 3) - 1 = 4 + 2*4*13 - 1 = 107, capped at frames - 1 = 127.
    assert_eq!(num(&["baselines", "pca_matched_k"]), 107.0);
    let table = eval::run(&data, &opts, &mut |_, _, _| {})
        .unwrap()
        .to_table();
    for row in ["train", "heldout", "even_odd", "half", "improved", "mouth"] {
        assert!(table.contains(row), "table lacks {row}:\n{table}");
    }
}
