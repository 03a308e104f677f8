//! Visemes to FAPs: each viseme is a mouth shape ([`MouthShape`]: jaw, inner lips, lip
//! width, protrusion, tongue tip) expanded to the low-level FAPs in [`MOUTH_FAPS`], and the
//! time course between them is a coarticulation blend ([`Mouth::at`]).
//!
//! **Coarticulation** (after Cohen and Massaro's dominance functions): every phone has a
//! dominance `α · exp(-gap / τ)`, where `gap` is the time between the phone and the frame's
//! instant `t` (0 while it lasts), `τ` is [`MouthParams::anticipation_ms`] for a phone still
//! ahead and [`MouthParams::tau_ms`] for one behind (as Cohen and Massaro, separate
//! anticipatory and carry-over rates), and `α` is 1 for speech,
//! [`MouthParams::silence_dominance`] for pauses. The shape is the dominance-weighted mean of
//! the phones' shapes, so it is continuous in time (never a step) and each shape leans
//! towards its neighbours.
//!
//! **No shape is lost at low rates**: a phone shorter than the frame period `T` counts as
//! lasting `T`, centred on its own middle, so some frame falls inside it and gives it full
//! dominance, however short it is. A phone at least a frame long is sampled at the frame's
//! instant, so the mouth moves when the audio does, not half a frame early (a frame that
//! stood for `[t - T/2, t + T/2]` opened the mouth for a vowel 20 ms before it at 25 frames/s).
//!
//! **Bilabials close the lips**: a closure weight `c` is 1 while a p, b or m lasts (widened
//! as above) and falls linearly to 0 over [`MouthParams::closure_ramp_ms`] around it; the
//! inner lips then move towards a closed pair pressed [`MouthParams::press`] MNS together at
//! the blended jaw opening (`c = 1`: lips closed, whatever the jaw does).
//!
//! **FAP 1**: `viseme_select1`/`viseme_select2` are the two visemes of most summed
//! dominance, `viseme_blend = 63 · d1 / (d1 + d2)`; during a closure (`c ≥ 0.5`) PP is
//! `select1`.

use fapstream_protocol::Viseme;

use super::timeline::Utterance;
use super::viseme::{PP, SILENCE, VisemeId};

/// The low-level FAPs the speech layer drives, in [`MouthFrame::values`] order: jaw (3),
/// inner lips (4–11), protrusion (16, 17), tongue tip (44, 45), outer lips (51–58).
pub const MOUTH_FAPS: [usize; 21] = [
    3, 4, 5, 6, 7, 8, 9, 10, 11, 16, 17, 44, 45, 51, 52, 53, 54, 55, 56, 57, 58,
];

/// One viseme's mouth, in FAPU (MNS for vertical motion and protrusion, MW for width), as
/// FAP values relative to the neutral face.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MouthShape {
    /// FAP 3 open_jaw (MNS, down).
    pub jaw: f64,
    /// FAP 4 lower_t_midlip (MNS, the upper lip down).
    pub upper: f64,
    /// FAP 5 raise_b_midlip (MNS, the lower lip up, relative to the jaw's motion).
    pub lower: f64,
    /// FAPs 6/7 stretch corner lips (MW, outwards; negative rounds the lips).
    pub stretch: f64,
    /// FAPs 16/17 push lips (MNS, forwards).
    pub push: f64,
    /// FAP 44 raise_tongue_tip (MNS).
    pub tongue_raise: f64,
    /// FAP 45 thrust_tongue_tip (MW).
    pub tongue_thrust: f64,
}

impl MouthShape {
    const fn new(jaw: f64, upper: f64, lower: f64, stretch: f64, push: f64) -> MouthShape {
        MouthShape {
            jaw,
            upper,
            lower,
            stretch,
            push,
            tongue_raise: 0.0,
            tongue_thrust: 0.0,
        }
    }

    const fn tongue(mut self, raise: f64, thrust: f64) -> MouthShape {
        self.tongue_raise = raise;
        self.tongue_thrust = thrust;
        self
    }

    /// The inner lips' gap in MNS (`jaw - upper - lower`); at or below 0 they touch.
    pub fn aperture(&self) -> f64 {
        self.jaw - self.upper - self.lower
    }

    fn add_scaled(&mut self, o: &MouthShape, w: f64) {
        self.jaw += w * o.jaw;
        self.upper += w * o.upper;
        self.lower += w * o.lower;
        self.stretch += w * o.stretch;
        self.push += w * o.push;
        self.tongue_raise += w * o.tongue_raise;
        self.tongue_thrust += w * o.tongue_thrust;
    }

    /// The shape's FAP values in [`MOUTH_FAPS`] order (half-way points at 0.8 of the
    /// middle, outer lips as the inner ones).
    pub fn expand(&self, out: &mut [f64; MOUTH_FAPS.len()]) {
        let (u, l, s) = (self.upper, self.lower, self.stretch);
        *out = [
            self.jaw,
            u,
            l,
            s,
            s,
            0.8 * u,
            0.8 * u,
            0.8 * l,
            0.8 * l,
            self.push,
            self.push,
            self.tongue_raise,
            self.tongue_thrust,
            u,
            l,
            s,
            s,
            0.8 * u,
            0.8 * u,
            0.8 * l,
            0.8 * l,
        ];
    }
}

/// The mouth shape of each viseme, indexed by viseme id.
#[derive(Clone, Debug, PartialEq)]
pub struct MouthTable {
    /// Shapes of visemes 0..=14.
    pub shapes: [MouthShape; 15],
}

impl Default for MouthTable {
    /// The built-in table, in the built-in face's FAPU: its jaw opens about 300 MNS wide
    /// open (`examples/heads/head12.toml`), the lips close at `aperture() <= 0`.
    fn default() -> Self {
        let s = MouthShape::new;
        MouthTable {
            shapes: [
                s(0.0, 0.0, 0.0, 0.0, 0.0),                          // 0 none
                s(50.0, 20.0, 45.0, 0.0, 10.0),                      // 1 PP: lips pressed
                s(80.0, -10.0, 60.0, 0.0, -10.0),                    // 2 FF: lip to teeth
                s(110.0, -5.0, 20.0, 10.0, 0.0).tongue(60.0, 250.0), // 3 TH
                s(100.0, 0.0, 20.0, 15.0, 0.0).tongue(200.0, 0.0),   // 4 DD
                s(140.0, 0.0, 15.0, 10.0, 0.0),                      // 5 kk
                s(90.0, -20.0, 10.0, -60.0, 60.0),                   // 6 CH
                s(60.0, 0.0, 15.0, 30.0, 0.0).tongue(120.0, 0.0),    // 7 SS
                s(110.0, 0.0, 15.0, 15.0, 0.0).tongue(200.0, 0.0),   // 8 nn
                s(100.0, -10.0, 10.0, -50.0, 40.0),                  // 9 RR
                s(300.0, -20.0, 0.0, 20.0, 0.0),                     // 10 AA
                s(190.0, -15.0, 0.0, 50.0, 0.0),                     // 11 E
                s(130.0, -10.0, 5.0, 70.0, 0.0),                     // 12 ih
                s(230.0, -15.0, 0.0, -60.0, 40.0),                   // 13 oh
                s(120.0, -10.0, 5.0, -110.0, 80.0),                  // 14 ou
            ],
        }
    }
}

/// Coarticulation settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MouthParams {
    /// Carry-over dominance decay, ms: how far a phone reaches into the phones after it.
    pub tau_ms: f64,
    /// Anticipatory dominance decay, ms: how far a phone reaches back into the phones
    /// before it. Shorter than the carry-over, so the mouth does not open long before the
    /// sound out of a pause (the lip-sync figure: mouth opening against audio onset).
    pub anticipation_ms: f64,
    /// Dominance of pauses relative to speech (< 1: the mouth leans into speech around them).
    pub silence_dominance: f64,
    /// Around a bilabial the lips close over this long (ms) before and after it (the lips
    /// part fast at a release: a longer ramp held them shut well after a b was heard).
    pub closure_ramp_ms: f64,
    /// How far (MNS) closed lips press together.
    pub press: f64,
}

impl Default for MouthParams {
    fn default() -> Self {
        MouthParams {
            tau_ms: 30.0,
            anticipation_ms: 20.0,
            silence_dominance: 0.6,
            closure_ramp_ms: 15.0,
            press: 10.0,
        }
    }
}

/// What the mouth does at one frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MouthFrame {
    /// The blended shape (after the bilabial closure).
    pub shape: MouthShape,
    /// FAP values in [`MOUTH_FAPS`] order.
    pub values: [f64; MOUTH_FAPS.len()],
    /// FAP 1.
    pub viseme: Viseme,
    /// How much speech (not pause) dominates, 0..=1.
    pub activity: f64,
    /// The bilabial closure weight, 0..=1.
    pub closure: f64,
}

#[derive(Clone, Copy, Debug)]
struct Span {
    start: f64,
    end: f64,
    viseme: VisemeId,
}

/// A timed utterance ready to be sampled on the clock thread (no allocation in [`Mouth::at`]).
#[derive(Clone, Debug)]
pub struct Mouth {
    spans: Vec<Span>,
    table: MouthTable,
    params: MouthParams,
    duration_ms: f64,
    audio: Option<std::sync::Arc<super::wav::Audio>>,
}

impl Mouth {
    /// The mouth of `utterance` with `table` and `params` (and its audio). The time before
    /// the utterance and after its end is silence.
    pub fn new(utterance: &Utterance, table: MouthTable, params: MouthParams) -> Mouth {
        let duration_ms = utterance.duration_ms();
        let mut spans = Vec::with_capacity(utterance.phones.len() + 2);
        let first = utterance.phones.first().map_or(0.0, |p| p.start_ms);
        spans.push(Span {
            start: f64::MIN,
            end: first,
            viseme: SILENCE,
        });
        for p in &utterance.phones {
            spans.push(Span {
                start: p.start_ms,
                end: p.end_ms,
                viseme: p.viseme.min(14),
            });
        }
        let last = spans.last().map_or(0.0, |s| s.end);
        spans.push(Span {
            start: last,
            end: f64::MAX,
            viseme: SILENCE,
        });
        Mouth {
            spans,
            table,
            params,
            duration_ms,
            audio: utterance.audio.clone().map(std::sync::Arc::new),
        }
    }

    /// The utterance's audio, when it has one (played when the mouth starts).
    pub fn audio(&self) -> Option<&std::sync::Arc<super::wav::Audio>> {
        self.audio.as_ref()
    }

    /// The utterance's length, ms.
    pub fn duration_ms(&self) -> f64 {
        self.duration_ms
    }

    /// The mouth at `t_ms` in frames of `frame_ms` (the frame period: phones shorter than it
    /// count as lasting it; 0 samples the phones as they are).
    pub fn at(&self, t_ms: f64, frame_ms: f64, out: &mut MouthFrame) {
        let p = &self.params;
        let lo = t_ms - 0.5 * frame_ms;
        let hi = t_ms + 0.5 * frame_ms;
        let reach = 8.0 * p.tau_ms.max(p.anticipation_ms).max(p.closure_ramp_ms);
        let first = self.spans.partition_point(|s| s.end < lo - reach);
        let mut shape = MouthShape::default();
        let mut total = 0.0;
        let mut speech = 0.0;
        let mut closure: f64 = 0.0;
        let mut per_viseme = [0.0f64; 15];
        for s in self.spans[first..]
            .iter()
            .take_while(|s| s.start <= hi + reach)
        {
            let widen = 0.5 * (frame_ms - (s.end - s.start)).max(0.0);
            let (start, end) = (s.start - widen, s.end + widen);
            let gap = (start - t_ms).max(t_ms - end).max(0.0);
            let alpha = if s.viseme == SILENCE {
                p.silence_dominance
            } else {
                1.0
            };
            let tau = if start > t_ms {
                p.anticipation_ms
            } else {
                p.tau_ms
            };
            let d = alpha * (-gap / tau.max(1e-3)).exp();
            shape.add_scaled(&self.table.shapes[usize::from(s.viseme)], d);
            total += d;
            per_viseme[usize::from(s.viseme)] += d;
            if s.viseme != SILENCE {
                speech += d;
            }
            if s.viseme == PP {
                let c = if p.closure_ramp_ms > 0.0 {
                    1.0 - gap / p.closure_ramp_ms
                } else if gap == 0.0 {
                    1.0
                } else {
                    0.0
                };
                closure = closure.max(c.clamp(0.0, 1.0));
            }
        }
        if total > 0.0 {
            let inv = 1.0 / total;
            let mut avg = MouthShape::default();
            avg.add_scaled(&shape, inv);
            shape = avg;
        }
        if closure > 0.0 {
            let closed_upper = 0.3 * shape.jaw;
            let closed_lower = 0.7 * shape.jaw + p.press;
            shape.upper += closure * (closed_upper - shape.upper);
            shape.lower += closure * (closed_lower - shape.lower);
        }
        out.shape = shape;
        shape.expand(&mut out.values);
        out.activity = if total > 0.0 { speech / total } else { 0.0 };
        out.closure = closure;
        out.viseme = fap1(&per_viseme, closure >= 0.5);
    }
}

/// FAP 1 from the summed dominance of each viseme.
fn fap1(per_viseme: &[f64; 15], closing: bool) -> Viseme {
    // The strongest speech viseme (PP during a closure), else none.
    let mut a = usize::from(PP);
    if !closing {
        a = 0;
        for (i, &d) in per_viseme.iter().enumerate().skip(1) {
            if d > per_viseme[a] {
                a = i;
            }
        }
    }
    // The strongest of the others.
    let mut b = if a == 0 { 1 } else { 0 };
    for (i, &d) in per_viseme.iter().enumerate() {
        if i != a && d > per_viseme[b] {
            b = i;
        }
    }
    let (da, db) = (per_viseme[a], per_viseme[b]);
    let blend = if da + db > 0.0 {
        (63.0 * da / (da + db)).round().clamp(0.0, 63.0) as u8
    } else {
        63
    };
    Viseme {
        select1: a as u8,
        select2: b as u8,
        blend: if closing { blend.max(32) } else { blend },
        def: false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn utterance(phones: &[(VisemeId, f64, f64)]) -> Utterance {
        let mut u = Utterance::default();
        for &(v, s, e) in phones {
            u.push(v, "x", s, e);
        }
        u
    }

    #[test]
    fn blends_closes_and_keeps_short_shapes() {
        let u = utterance(&[
            (0, 0.0, 100.0),
            (10, 100.0, 300.0),
            (1, 300.0, 320.0),
            (10, 320.0, 500.0),
        ]);
        let m = Mouth::new(&u, MouthTable::default(), MouthParams::default());
        let mut f = MouthFrame::default();
        // No step: 1 ms apart, the jaw moves little.
        let mut prev: Option<f64> = None;
        for t in 0..600 {
            m.at(f64::from(t), 0.0, &mut f);
            if let Some(p) = prev {
                assert!((f.shape.jaw - p).abs() < 15.0, "step at {t} ms");
            }
            prev = Some(f.shape.jaw);
        }
        m.at(200.0, 40.0, &mut f);
        assert!(f.shape.jaw > 250.0, "open vowel: {}", f.shape.jaw);
        assert_eq!(f.viseme.select1, 10);
        // The 20 ms bilabial is between two frames at 10 fps (t = 250, 350), both see it...
        m.at(350.0, 100.0, &mut f);
        assert!(f.shape.aperture() <= 0.0, "{:?}", f.shape);
        assert_eq!(f.viseme.select1, PP);
        // ...and a frame whose window misses it still leans closed.
        m.at(450.0, 100.0, &mut f);
        assert!(f.shape.aperture() > 0.0);
    }
}
