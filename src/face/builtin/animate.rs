//! Expressions as recipes of the rig's muscle actions, each with its own envelope in time,
//! and the animation of a person's rig through a sequence.

use super::identity::MotionStyle;
use super::motion::{Group, Rig};
use super::util::{rotate, smoothstep};

/// The names of the built-in expressions.
pub(crate) const EXPRESSIONS: [&str; 6] =
    ["smile", "surprise", "anger", "sadness", "disgust", "fear"];

/// The recipe of an expression: (action name, gain). Unknown names give `None`.
fn recipe(expression: &str) -> Option<&'static [(&'static str, f64)]> {
    Some(match expression {
        "smile" => &[
            ("jaw", 0.12),
            ("smile", 1.0),
            ("cheek_raise", 1.0),
            ("lower_lid", 0.7),
            ("upper_lip_raise", 0.35),
        ],
        "surprise" => &[
            ("jaw", 1.0),
            ("brow_raise", 1.0),
            ("inner_brow_raise", 0.3),
            ("upper_lid", 1.0),
            ("corner_narrow", 0.5),
        ],
        "anger" => &[
            ("brow_squeeze", 1.0),
            ("upper_lid", -0.4),
            ("lower_lid", 0.6),
            ("lip_press", 1.0),
            ("corner_narrow", 0.7),
            ("chin_raise", 0.6),
            ("nostril_flare", 1.0),
            ("nose_wrinkle", 0.3),
        ],
        "sadness" => &[
            ("inner_brow_raise", 1.0),
            ("brow_squeeze", 0.35),
            ("upper_lid", -0.45),
            ("corner_down", 1.0),
            ("chin_raise", 1.0),
            ("jaw", 0.05),
        ],
        "disgust" => &[
            ("upper_lip_raise", 1.0),
            ("nose_wrinkle", 1.0),
            ("brow_squeeze", 0.6),
            ("corner_down", 0.4),
            ("lower_lid", 0.5),
            ("nostril_flare", 0.6),
        ],
        "fear" => &[
            ("brow_raise", 0.6),
            ("inner_brow_raise", 0.9),
            ("brow_squeeze", 0.3),
            ("upper_lid", 1.0),
            ("corner_stretch", 1.0),
            ("jaw", 0.35),
        ],
        _ => return None,
    })
}

/// Whether `expression` is a built-in expression.
pub(crate) fn is_known(expression: &str) -> bool {
    recipe(expression).is_some()
}

/// The envelope of an action in `[0, 1]` at normalised time `tau` in `[0, 1]`.
fn envelope(style: &MotionStyle, attack: f64, lag: f64, tau: f64) -> f64 {
    let on = (style.onset + lag).clamp(0.02, 0.3);
    let pk = (style.peak + lag).clamp(on + 0.1, 0.7);
    let hold_end = (pk + style.hold).min(0.8);
    let off = (style.offset + lag * 0.5).clamp(hold_end + 0.1, 0.97);
    if tau <= on || tau >= off {
        0.0
    } else if tau < pk {
        smoothstep(on, pk, tau).powf(attack)
    } else if tau <= hold_end {
        1.0
    } else {
        let u = smoothstep(hold_end, off, tau);
        // Slower release than attack: an eased decay.
        1.0 - u.powf(0.8)
    }
}

impl Rig {
    /// Frames of `expression` for a person with motion `style`, starting from `neutral`.
    /// `gain` scales the overall intensity. Returns `None` for an unknown expression.
    pub(crate) fn animate(
        &self,
        neutral: &[[f64; 3]],
        expression: &str,
        style: &MotionStyle,
        gain: f64,
        n_frames: usize,
    ) -> Option<Vec<Vec<[f64; 3]>>> {
        let recipe = recipe(expression)?;
        let attack = style.attack
            * match expression {
                "surprise" | "fear" => 0.6,
                "sadness" => 1.4,
                _ => 1.0,
            };
        let mut frames = Vec::with_capacity(n_frames);
        for t in 0..n_frames {
            let tau = if n_frames > 1 {
                t as f64 / (n_frames - 1) as f64
            } else {
                0.0
            };
            let mut f = neutral.to_vec();
            for (name, action) in &self.actions {
                let Some(&(_, g)) = recipe.iter().find(|(n, _)| n == name) else {
                    continue;
                };
                let lag = match action.group {
                    Group::Brow => 0.0,
                    Group::Lid => style.lid_lag,
                    Group::Mouth => style.mouth_lag,
                };
                let env = envelope(style, attack, lag, tau);
                if env == 0.0 {
                    continue;
                }
                let asym = 1.0 + style.asymmetry * action.side;
                let a = action.angle * g * env * style.intensity * gain * asym;
                for &(i, w) in &action.weights {
                    let i = i as usize;
                    f[i] = rotate(f[i], action.pivot, action.axis, a * w);
                }
            }
            frames.push(f);
        }
        Some(frames)
    }
}

impl Rig {
    /// A static pose: `neutral` with each named action held at its gain (1 is the action's
    /// full angle, as an expression's recipe uses it), in the given order. `None` names an
    /// unknown action.
    pub(crate) fn pose(
        &self,
        neutral: &[[f64; 3]],
        actions: &[(&str, f64)],
    ) -> Option<Vec<[f64; 3]>> {
        let mut f = neutral.to_vec();
        for &(name, gain) in actions {
            let mut known = false;
            for (_, action) in self.actions.iter().filter(|(n, _)| *n == name) {
                known = true;
                for &(i, w) in &action.weights {
                    let i = i as usize;
                    f[i] = rotate(f[i], action.pivot, action.axis, action.angle * gain * w);
                }
            }
            if !known {
                return None;
            }
        }
        Some(f)
    }
}
