//! The motions a default trial lays over the model's expressions so that every channel of a
//! head is exercised: the expressions move the mouth and brows, and a head also looks about,
//! blinks and turns. [`add_gaze_blinks_and_neck`] adds those, smooth and deterministic, in
//! the FAPs a profile maps eyes, eyelids and neck to (MPEG-4 FAPs 19-20, 23-26, 48-50).

use std::f64::consts::{PI, TAU};

use fapstream_protocol::FapValues;

use crate::engine::ClipSpec;

/// FAP numbers of the upper eyelids (`close_t_l_eyelid`, `close_t_r_eyelid`), IRISD units.
pub const EYELID_FAPS: [usize; 2] = [19, 20];
/// FAP numbers of eyeball yaw (left, right), 1e-5 rad.
pub const EYE_YAW_FAPS: [usize; 2] = [23, 24];
/// FAP numbers of eyeball pitch (left, right), 1e-5 rad.
pub const EYE_PITCH_FAPS: [usize; 2] = [25, 26];
/// FAP numbers of head pitch, yaw and roll, 1e-5 rad.
pub const HEAD_FAPS: [usize; 3] = [48, 49, 50];

/// A blink every this many µs.
pub const BLINK_PERIOD_US: u64 = 2_700_000;
/// How long a blink lasts (closing and opening), µs.
pub const BLINK_US: u64 = 240_000;

/// Adds, to what `values` already holds for them, the gaze (eyeball yaw about ±0.25 rad,
/// pitch ±0.15 rad), a blink every [`BLINK_PERIOD_US`] (the lids closed fully at its middle)
/// and slow neck turns (yaw ±0.3 rad, pitch ±0.15 rad, roll ±0.08 rad) at `t_us`. Every
/// motion starts from zero at t = 0, so a trial starts from the neutral face; the periods
/// differ so the channels do not move in lockstep.
pub fn add_gaze_blinks_and_neck(t_us: u64, values: &mut FapValues) {
    let t = t_us as f64 / 1e6;
    let wave = |amplitude: f64, period_s: f64| amplitude * (TAU * t / period_s).sin();
    let blink = {
        let into = t_us % BLINK_PERIOD_US;
        // The first blink comes a second in, not at the start.
        let phase = (into as f64 - 1e6).rem_euclid(BLINK_PERIOD_US as f64);
        if phase < BLINK_US as f64 {
            (PI * phase / BLINK_US as f64).sin()
        } else {
            0.0
        }
    };
    let add = |values: &mut FapValues, faps: &[usize], amount: f64| {
        for &fap in faps {
            let was = values.get(fap).unwrap_or(0);
            values.set(fap, was.saturating_add(amount.round() as i32));
        }
    };
    add(values, &EYELID_FAPS, 1024.0 * blink);
    add(values, &EYE_YAW_FAPS, wave(25_000.0, 3.1));
    add(values, &EYE_PITCH_FAPS, wave(15_000.0, 4.3));
    add(values, &HEAD_FAPS[1..2], wave(30_000.0, 5.0));
    add(values, &HEAD_FAPS[0..1], wave(15_000.0, 6.5));
    add(values, &HEAD_FAPS[2..3], wave(8_000.0, 7.3));
}

/// The default programme's clips: every expression of `expressions` once, in turn, starting
/// with `first` (when it is one of them), each with [`ClipSpec::new`]'s timing.
pub fn every_expression(expressions: &[String], first: &str) -> Vec<ClipSpec> {
    let start = expressions.iter().position(|e| e == first).unwrap_or(0);
    let mut order: Vec<&String> = expressions.iter().collect();
    order.rotate_left(start);
    order.into_iter().map(|e| ClipSpec::new(e)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_neutral_then_moves_every_group() {
        let mut v = FapValues::default();
        add_gaze_blinks_and_neck(0, &mut v);
        for fap in [19, 23, 25, 48, 49, 50] {
            assert_eq!(v.get(fap), Some(0), "FAP {fap} at t = 0");
        }
        let mut peak = [0i32; 69];
        for t in (0..8_000_000).step_by(10_000) {
            let mut v = FapValues::default();
            add_gaze_blinks_and_neck(t, &mut v);
            for fap in [19, 20, 23, 24, 25, 26, 48, 49, 50] {
                peak[fap] = peak[fap].max(v.get(fap).unwrap().abs());
            }
        }
        assert!(peak[19] > 1000 && peak[20] > 1000, "blinks close the lids");
        assert!(peak[23] > 24_000 && peak[25] > 14_000, "{peak:?}");
        assert!(peak[49] > 29_000 && peak[48] > 14_000 && peak[50] > 7_000);
    }

    #[test]
    fn every_expression_starts_with_the_first() {
        let names: Vec<String> = ["smile", "surprise", "anger"].map(String::from).to_vec();
        let order = |first| -> Vec<String> {
            every_expression(&names, first)
                .into_iter()
                .map(|c| c.expression)
                .collect()
        };
        assert_eq!(order("surprise"), ["surprise", "anger", "smile"]);
        assert_eq!(order("smile"), names);
        assert_eq!(order("unknown"), names);
    }

    #[test]
    fn adds_to_what_the_expression_set() {
        let mut v = FapValues::default();
        v.set(19, 100);
        v.set(3, 250);
        add_gaze_blinks_and_neck(1_120_000, &mut v);
        // Mid-blink: the lid closes on top of the expression's value.
        assert_eq!(v.get(19), Some(100 + 1024));
        assert_eq!(v.get(3), Some(250), "a FAP it does not drive is left alone");
    }
}
