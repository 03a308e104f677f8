//! The performer: a [`Timeline`] of expression clips mixed over the style's neutral face,
//! evaluated on the feature points only and turned into FAPs once per tick.
//!
//! Work is split by thread. A [`Repertoire`] (held by the [`Controller`](super::Controller),
//! never by the clock) knows the model and the current style; it folds a style into a
//! [`Stage`] (the neutral face's feature points, a [`FapExtractor`] measured on it, and one
//! [`Prepared`] per expression) and a clip's own style overrides into a [`PreparedClip`]. That
//! is where allocation and the style-dependent arithmetic happen, once per style change or
//! clip. The [`Performer`] lives on the clock thread and only evaluates:
//!
//! ```text
//! p(t) = n + sum_i w_i(t) * (f_i(theta_i(t)) - n)      (feature points, f32)
//! FAPs(t) = extract(p(t))
//! ```
//!
//! with `n` the stage's neutral feature points, `f_i` clip i's prepared fast path at its phase
//! and `w_i` its weight (ease ramps times any cross-fade). With no clip sounding, `p = n` and
//! every FAP is 0: neutral when idle. A style change (`set`) cross-fades the FAP values of the
//! old stage into those of the new one, so that no FAP jumps either.

use std::sync::Arc;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering::Relaxed};

use fapstream_protocol::{FapMask, FapValues};

use super::clip::{ClipSpec, ClipTiming};
use super::timeline::Timeline;
use crate::fap::{ExtractError, ExtractOptions, FapExtractor, eyeballs};
use crate::model::{FaceModel, ModelError, Prepared, Style};

/// Why a stage or a clip could not be prepared.
#[derive(Debug, thiserror::Error)]
pub enum PerformerError {
    /// The model refused the expression, a person or a weight.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// FAP extraction could not be set up on the style's face.
    #[error("FAP extraction on the style's face")]
    Extract(#[from] ExtractError),
    /// The clip's timing or values are invalid.
    #[error("{0}")]
    Clip(String),
}

/// A style folded into the model's fast path: what the performer evaluates every tick.
pub struct Stage {
    style: Style,
    extractor: FapExtractor,
    neutral: Vec<f32>,
    prepared: Vec<Prepared>,
}

impl std::fmt::Debug for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stage")
            .field("style", &self.style)
            .field("feature_values", &self.neutral.len())
            .finish()
    }
}

impl Stage {
    /// The style this stage was folded from.
    pub fn style(&self) -> &Style {
        &self.style
    }

    /// The extractor measured on the style's neutral face.
    pub fn extractor(&self) -> &FapExtractor {
        &self.extractor
    }

    /// The neutral face's feature points (xyz mm, in the extractor's vertex order).
    pub fn neutral(&self) -> &[f32] {
        &self.neutral
    }
}

/// A clip ready for the clock thread: its expression and, when it overrides the style, its
/// own prepared fast path.
#[derive(Debug)]
pub struct PreparedClip {
    /// Index into the model's expressions.
    pub expression: usize,
    own: Option<Box<Prepared>>,
}

/// Builds stages and clips for one model, off the clock thread.
pub struct Repertoire {
    /// The model restricted to the vertices streaming reads (see [`Repertoire::new`]).
    model: Arc<FaceModel>,
    opts: ExtractOptions,
    style: Style,
    vertices: Vec<usize>,
    /// Each eyeball's vertices in `model` (for the eye centres when `opts` gives none).
    eyes: Eyeballs,
}

/// A change of the performer's style: each given part replaces the current one.
#[derive(Clone, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct StyleChange {
    /// Geometry style as person weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geometry: Option<std::collections::BTreeMap<String, f64>>,
    /// Motion style as person weights.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<std::collections::BTreeMap<String, f64>>,
    /// Caricature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma: Option<f64>,
    /// Motion intensity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tau: Option<f64>,
}

impl StyleChange {
    /// Whether nothing is changed.
    pub fn is_empty(&self) -> bool {
        self.geometry.is_none()
            && self.motion.is_none()
            && self.gamma.is_none()
            && self.tau.is_none()
    }
}

fn listed(map: &std::collections::BTreeMap<String, f64>) -> Vec<(String, f64)> {
    map.iter().map(|(k, v)| (k.clone(), *v)).collect()
}

impl Repertoire {
    /// A repertoire over `model` starting in `style`, extracting with `opts`.
    ///
    /// It keeps only the model restricted ([`FaceModel::restrict_to_vertices`]) to the
    /// feature points' vertices and, when `opts` gives no eye centres, the eyeballs' (their
    /// centres are measured on each style's face): a small fraction of the full model. The
    /// given `model` is released unless the caller holds another reference to it.
    pub fn new(
        model: Arc<FaceModel>,
        style: Style,
        opts: ExtractOptions,
    ) -> Result<Self, PerformerError> {
        let (model, eyes) = restrict_for_streaming(&model, &style, &opts)?;
        let mut r = Repertoire {
            model: Arc::new(model),
            opts,
            style,
            vertices: Vec::new(),
            eyes,
        };
        let stage = r.stage_for(&r.style.clone())?;
        r.vertices = stage.extractor.vertices().to_vec();
        Ok(r)
    }

    /// The model, restricted to the vertices streaming reads (see [`Repertoire::new`]).
    pub fn model(&self) -> &FaceModel {
        &self.model
    }

    /// The current style.
    pub fn style(&self) -> &Style {
        &self.style
    }

    /// The stage of the current style.
    pub fn stage(&self) -> Result<Stage, PerformerError> {
        self.stage_for(&self.style)
    }

    fn stage_for(&self, style: &Style) -> Result<Stage, PerformerError> {
        let model = &self.model;
        let neutral = model.geometry(&style.alpha, style.gamma);
        let mut opts = self.opts;
        if opts.eye_centres == [None, None] {
            opts.eye_centres = self
                .eyes
                .each_ref()
                .map(|e| e.as_ref().map(|m| centre(&neutral, m)));
        }
        let extractor = FapExtractor::new(&neutral, model.features(), opts)?;
        let vertices = extractor.vertices();
        if !self.vertices.is_empty() && vertices != self.vertices.as_slice() {
            return Err(PerformerError::Clip(
                "the style's face reads other feature vertices than the performer's".into(),
            ));
        }
        let prepared = (0..model.expressions().len())
            .map(|e| model.try_prepare(e, style, Some(vertices)))
            .collect::<Result<Vec<_>, _>>()?;
        let neutral = vertices
            .iter()
            .flat_map(|&v| (0..3).map(move |k| (v, k)))
            .map(|(v, k)| neutral[3 * v + k] as f32)
            .collect();
        Ok(Stage {
            style: style.clone(),
            extractor,
            neutral,
            prepared,
        })
    }

    /// The current style with `change` applied (not yet adopted).
    pub fn changed_style(&self, change: &StyleChange) -> Result<Style, PerformerError> {
        let mut style = self.style.clone();
        let model = &self.model;
        if let Some(g) = &change.geometry {
            style.alpha = Style::from_weights(model, Some(&listed(g)), None, 1.0, 1.0)?.alpha;
        }
        if let Some(m) = &change.motion {
            style.beta = Style::from_weights(model, None, Some(&listed(m)), 1.0, 1.0)?.beta;
        }
        for (name, v) in [("gamma", change.gamma), ("tau", change.tau)] {
            if let Some(v) = v
                && !v.is_finite()
            {
                return Err(PerformerError::Clip(format!("{name} must be finite")));
            }
        }
        style.gamma = change.gamma.unwrap_or(style.gamma);
        style.tau = change.tau.unwrap_or(style.tau);
        Ok(style)
    }

    /// The style with `change` applied and its stage, without adopting it.
    pub fn stage_of(&self, change: &StyleChange) -> Result<(Style, Stage), PerformerError> {
        let style = self.changed_style(change)?;
        let stage = self.stage_for(&style)?;
        Ok((style, stage))
    }

    /// Makes `style` the current one (after its stage reached the performer).
    pub fn adopt(&mut self, style: Style) {
        self.style = style;
    }

    /// Prepares `spec` against the current style (checks its name, timing and weights).
    pub fn clip(&self, spec: &ClipSpec) -> Result<(PreparedClip, ClipTiming), PerformerError> {
        spec.validate()
            .map_err(|e| PerformerError::Clip(e.to_string()))?;
        let expression = self.model.require_expression(&spec.expression)?;
        let own = if spec.overrides_style() {
            let style = self.changed_style(&StyleChange {
                geometry: spec.geometry.clone(),
                motion: spec.motion.clone(),
                gamma: spec.gamma,
                tau: spec.tau,
            })?;
            Some(Box::new(self.model.try_prepare(
                expression,
                &style,
                Some(&self.vertices),
            )?))
        } else {
            None
        };
        Ok((PreparedClip { expression, own }, ClipTiming::of(spec)))
    }
}

/// The vertices of the left and right eyeball, where found.
type Eyeballs = [Option<Vec<usize>>; 2];

/// `model` restricted to every feature point's vertex and, unless `opts` gives the eye
/// centres, each eyeball's vertices; with those eyeballs' vertex lists in the restricted model.
/// Vertices keep their order, so the restricted face gives the same eye centres and FAPs.
/// A feature point at a vertex out of range is an error.
fn restrict_for_streaming(
    model: &FaceModel,
    style: &Style,
    opts: &ExtractOptions,
) -> Result<(FaceModel, Eyeballs), ModelError> {
    let eyes = if opts.eye_centres == [None, None] {
        let neutral = model.geometry(&style.alpha, style.gamma);
        eyeballs(&neutral, model.features(), model.topology()).map(|e| e.map(|(m, _)| m))
    } else {
        [None, None]
    };
    let mut keep: Vec<usize> = model
        .features()
        .iter()
        .map(|(_, fv)| fv.vertex)
        .chain(eyes.iter().flatten().flatten().copied())
        .collect();
    keep.sort_unstable();
    keep.dedup();
    let restricted = model.restrict_to_vertices(&keep)?;
    let renumber = |m: Vec<usize>| {
        m.iter()
            .filter_map(|v| keep.binary_search(v).ok())
            .collect::<Vec<_>>()
    };
    Ok((restricted, eyes.map(|e| e.map(renumber))))
}

/// Mean position of `members` in the flat face `neutral` (as [`eyeballs`] measures it).
fn centre(neutral: &[f64], members: &[usize]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for &u in members {
        for (k, c) in c.iter_mut().enumerate() {
            *c += neutral[3 * u + k];
        }
    }
    let m = members.len() as f64;
    c.map(|x| x / m)
}

/// What the performer is told to do, applied on the clock thread at the next tick.
#[derive(Debug)]
pub enum PerformerCommand {
    /// Interrupt (cross-fade) and play these clips in order.
    Play(Vec<(PreparedClip, ClipTiming)>),
    /// Play these clips after the ones queued.
    Enqueue(Vec<(PreparedClip, ClipTiming)>),
    /// Fade to the neutral face over this many ns and clear the queue.
    Neutral(u64),
    /// Switch to a new stage, cross-fading the FAPs over this many ns.
    SetStage(Box<Stage>, u64),
    /// The operator's stop (the engine's priority lane): every clip and the queue are dropped
    /// at once and the performer latches: `Play`, `Enqueue` and `Neutral` are dropped
    /// (counted) until [`PerformerCommand::Release`]. `Some(ns)` fades from the pose of the
    /// moment to the neutral face over that long and holds it; `None` freezes the pose.
    Halt(Option<u64>),
    /// Ends the latch: from the pose held, cross-fades over this many ns to what the
    /// performer plays (the neutral face, until the next `Play`).
    Release(u64),
}

/// The performer's output while the operator's stop holds it or while it is released.
#[derive(Debug)]
struct Hold {
    /// The pose at the moment of the halt (or of the release).
    pose: FapValues,
    /// When that was (ns).
    start: u64,
    /// Fade from `pose` to the live face over this long (ns); `None`: `pose` stays.
    fade: Option<u64>,
    /// Whether plays are refused (the stop holds); false while a release fades out.
    latched: bool,
}

/// What the performer is doing, readable from any thread.
#[derive(Debug)]
pub struct PerformerState {
    current: AtomicI64,
    queued: AtomicU64,
    clips_started: AtomicU64,
    latched: std::sync::atomic::AtomicBool,
    dropped_while_stopped: AtomicU64,
}

impl PerformerState {
    /// The expression index of the current clip, if one plays.
    pub fn current(&self) -> Option<usize> {
        usize::try_from(self.current.load(Relaxed)).ok()
    }

    /// Clips waiting after the current one.
    pub fn queued(&self) -> u64 {
        self.queued.load(Relaxed)
    }

    /// Play and enqueue commands applied so far.
    pub fn commands_applied(&self) -> u64 {
        self.clips_started.load(Relaxed)
    }

    /// Whether the operator's stop holds the performer (see [`PerformerCommand::Halt`]).
    pub fn latched(&self) -> bool {
        self.latched.load(Relaxed)
    }

    /// Play, enqueue and neutral commands that reached the performer while the operator's
    /// stop held it, dropped.
    pub fn dropped_while_stopped(&self) -> u64 {
        self.dropped_while_stopped.load(Relaxed)
    }
}

/// The clock thread's half: evaluates the timeline into FAP frames without allocating.
pub struct Performer {
    stage: Box<Stage>,
    previous: Option<(Box<Stage>, u64, u64)>,
    timeline: Timeline<PreparedClip>,
    acc: Vec<f32>,
    tmp: Vec<f32>,
    old: FapValues,
    /// The last frame produced (the pose a halt freezes).
    last: FapValues,
    hold: Option<Hold>,
    state: Arc<PerformerState>,
}

impl Performer {
    /// A performer on `stage`, idle.
    pub fn new(stage: Stage) -> Self {
        let len = stage.neutral.len();
        Performer {
            stage: Box::new(stage),
            previous: None,
            timeline: Timeline::new(),
            acc: vec![0.0; len],
            tmp: vec![0.0; len],
            old: FapValues::default(),
            last: FapValues::default(),
            hold: None,
            state: Arc::new(PerformerState {
                current: AtomicI64::new(-1),
                queued: AtomicU64::new(0),
                clips_started: AtomicU64::new(0),
                latched: std::sync::atomic::AtomicBool::new(false),
                dropped_while_stopped: AtomicU64::new(0),
            }),
        }
    }

    /// The shared view of what plays.
    pub fn state(&self) -> Arc<PerformerState> {
        self.state.clone()
    }

    /// The current stage.
    pub fn stage(&self) -> &Stage {
        &self.stage
    }

    /// Whether nothing plays and no style fade runs, or the operator's stop holds the face
    /// (then nothing moves until a release: a stop of the stream needs no fade).
    pub fn is_idle(&self) -> bool {
        self.is_latched()
            || (self.timeline.is_idle() && self.previous.is_none() && self.hold.is_none())
    }

    fn is_latched(&self) -> bool {
        self.hold.as_ref().is_some_and(|h| h.latched)
    }

    /// Applies `cmd` at `now` ns (the stream's time).
    pub fn apply(&mut self, cmd: PerformerCommand, now: u64) {
        if self.is_latched()
            && matches!(
                cmd,
                PerformerCommand::Play(_)
                    | PerformerCommand::Enqueue(_)
                    | PerformerCommand::Neutral(_)
            )
        {
            self.state.dropped_while_stopped.fetch_add(1, Relaxed);
            return;
        }
        match cmd {
            PerformerCommand::Halt(fade) => {
                self.timeline.neutral(now, 0);
                self.timeline.advance(now);
                self.hold = Some(Hold {
                    pose: self.last,
                    start: now,
                    fade,
                    latched: true,
                });
                self.state.latched.store(true, Relaxed);
            }
            PerformerCommand::Release(fade) => {
                if self.hold.is_some() {
                    self.hold = Some(Hold {
                        pose: self.last,
                        start: now,
                        fade: Some(fade),
                        latched: false,
                    });
                }
                self.state.latched.store(false, Relaxed);
            }
            PerformerCommand::Play(clips) => {
                self.timeline.play(clips, now);
                self.state.clips_started.fetch_add(1, Relaxed);
            }
            PerformerCommand::Enqueue(clips) => {
                self.timeline.enqueue(clips, now);
                self.state.clips_started.fetch_add(1, Relaxed);
            }
            PerformerCommand::Neutral(fade) => self.timeline.neutral(now, fade),
            PerformerCommand::SetStage(stage, fade) => {
                let old = std::mem::replace(&mut self.stage, stage);
                self.previous = (fade > 0).then_some((old, now, fade));
            }
        }
        self.publish();
    }

    fn publish(&self) {
        let current = self.timeline.current().map_or(-1, |c| c.expression as i64);
        self.state.current.store(current, Relaxed);
        self.state
            .queued
            .store(self.timeline.queued() as u64, Relaxed);
    }

    /// The FAPs at `now` ns into `out`.
    pub fn frame(&mut self, now: u64, out: &mut FapValues) {
        self.timeline.advance(now);
        render(
            &self.stage,
            &self.timeline,
            now,
            &mut self.acc,
            &mut self.tmp,
            out,
        );
        if let Some((old, start, len)) = &self.previous {
            let u = (now.saturating_sub(*start) as f64 / *len as f64).clamp(0.0, 1.0);
            if u >= 1.0 {
                self.previous = None;
            } else {
                render(
                    old,
                    &self.timeline,
                    now,
                    &mut self.acc,
                    &mut self.tmp,
                    &mut self.old,
                );
                blend(&self.old, out, u * u * (3.0 - 2.0 * u));
            }
        }
        if let Some(hold) = &self.hold {
            match hold.fade {
                None => *out = hold.pose,
                Some(len) => {
                    let u = if len == 0 {
                        1.0
                    } else {
                        (now.saturating_sub(hold.start) as f64 / len as f64).clamp(0.0, 1.0)
                    };
                    if u < 1.0 {
                        blend(&hold.pose, out, u * u * (3.0 - 2.0 * u));
                    } else if !hold.latched {
                        self.hold = None;
                    }
                }
            }
        }
        self.last = *out;
        self.publish();
    }
}

/// `new <- (1 - a) old + a new` on the union of the masks.
fn blend(old: &FapValues, new: &mut FapValues, a: f64) {
    let mask = FapMask::from_bits(old.mask.bits() | new.mask.bits()).unwrap_or(new.mask);
    for n in mask.iter().filter(|&n| n >= 3) {
        let o = if old.mask.contains(n) {
            f64::from(old.values[n - 1])
        } else {
            0.0
        };
        let v = if new.mask.contains(n) {
            f64::from(new.values[n - 1])
        } else {
            0.0
        };
        new.values[n - 1] = crate::fap::quantise(o + a * (v - o));
    }
    new.mask = mask;
}

fn render(
    stage: &Stage,
    timeline: &Timeline<PreparedClip>,
    now: u64,
    acc: &mut [f32],
    tmp: &mut [f32],
    out: &mut FapValues,
) {
    acc.copy_from_slice(&stage.neutral);
    timeline.for_each_voice(now, |clip, phase, w| {
        let p = clip
            .own
            .as_deref()
            .unwrap_or(&stage.prepared[clip.expression]);
        p.frame(phase, tmp);
        let w = w as f32;
        for ((a, t), n) in acc.iter_mut().zip(tmp.iter()).zip(&stage.neutral) {
            *a += w * (t - n);
        }
    });
    // The compact frame has the extractor's own length, so extraction cannot fail.
    let _ = stage.extractor.extract_compact(acc, out);
}
