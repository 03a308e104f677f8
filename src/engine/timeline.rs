//! [`Timeline`]: which clips sound at an instant, with what phase and weight.
//!
//! One clip is current; the ones after it wait in a queue and start exactly when it ends.
//! Playing new clips interrupts: the current clip keeps running but fades out (smoothstep)
//! over the new first clip's `ease_in` (at least [`Timeline::min_crossfade_ns`]), while the
//! new clip's own weight rises from 0, so no value jumps. Up to [`MAX_FADING`] interrupted
//! clips fade at once; a further interruption drops the faintest of them. Generic over the
//! clip payload so that the scheduling is tested without a model. No allocation while playing:
//! the fading list has a fixed capacity and a new queue is moved in whole.

use std::collections::VecDeque;

use super::clip::ClipTiming;

/// Interrupted clips that may fade out at the same time.
pub const MAX_FADING: usize = 8;

#[derive(Debug)]
struct Voice<C> {
    clip: C,
    timing: ClipTiming,
    start_ns: u64,
    /// (start, length) of the fade-out after an interruption.
    fade: Option<(u64, u64)>,
}

impl<C> Voice<C> {
    fn weight(&self, now: u64) -> f64 {
        let own = self.timing.weight(now.saturating_sub(self.start_ns));
        match self.fade {
            None => own,
            Some((start, len)) => {
                let u = if len == 0 {
                    1.0
                } else {
                    (now.saturating_sub(start) as f64 / len as f64).clamp(0.0, 1.0)
                };
                own * (1.0 - u * u * (3.0 - 2.0 * u))
            }
        }
    }

    fn finished(&self, now: u64) -> bool {
        now >= self.start_ns + self.timing.duration_ns
            || self.fade.is_some_and(|(s, l)| now >= s + l)
    }
}

/// The clips playing and queued, and their cross-fades.
#[derive(Debug)]
pub struct Timeline<C> {
    current: Option<Voice<C>>,
    fading: Vec<Voice<C>>,
    queue: VecDeque<(C, ClipTiming)>,
    /// Shortest cross-fade when a clip interrupts another (ns).
    pub min_crossfade_ns: u64,
}

impl<C> Default for Timeline<C> {
    fn default() -> Self {
        Self::new()
    }
}

impl<C> Timeline<C> {
    /// An idle timeline with a 100 ms minimum cross-fade.
    pub fn new() -> Self {
        Timeline {
            current: None,
            fading: Vec::with_capacity(MAX_FADING),
            queue: VecDeque::new(),
            min_crossfade_ns: 100_000_000,
        }
    }

    /// Whether nothing plays, fades or waits.
    pub fn is_idle(&self) -> bool {
        self.current.is_none() && self.fading.is_empty() && self.queue.is_empty()
    }

    /// Clips waiting after the current one.
    pub fn queued(&self) -> usize {
        self.queue.len()
    }

    /// The current clip, if any.
    pub fn current(&self) -> Option<&C> {
        self.current.as_ref().map(|v| &v.clip)
    }

    fn interrupt(&mut self, now: u64, fade_ns: u64) {
        if let Some(mut v) = self.current.take() {
            v.fade = Some((now, fade_ns));
            if self.fading.len() == MAX_FADING {
                let faintest = (0..self.fading.len())
                    .min_by(|&a, &b| {
                        self.fading[a]
                            .weight(now)
                            .total_cmp(&self.fading[b].weight(now))
                    })
                    .unwrap_or(0);
                self.fading.swap_remove(faintest);
            }
            self.fading.push(v);
        }
    }

    /// Plays `clips` in order from `now`, interrupting (cross-fading) what plays and
    /// replacing the queue. An empty list is the same as [`Timeline::neutral`] with the
    /// minimum cross-fade.
    pub fn play(&mut self, clips: Vec<(C, ClipTiming)>, now: u64) {
        let mut queue = VecDeque::from(clips);
        let Some((clip, timing)) = queue.pop_front() else {
            self.neutral(now, self.min_crossfade_ns);
            return;
        };
        self.interrupt(now, timing.ease_in_ns.max(self.min_crossfade_ns));
        self.current = Some(Voice {
            clip,
            timing,
            start_ns: now,
            fade: None,
        });
        self.queue = queue;
    }

    /// Appends `clips` after the queue (they start when everything before them ended).
    pub fn enqueue(&mut self, clips: Vec<(C, ClipTiming)>, now: u64) {
        self.queue.extend(clips);
        if self.current.is_none() {
            self.advance(now);
        }
    }

    /// Fades everything to the neutral face over `fade_ns` and clears the queue.
    pub fn neutral(&mut self, now: u64, fade_ns: u64) {
        self.interrupt(now, fade_ns);
        self.queue.clear();
    }

    /// Retires finished clips and starts queued ones (each exactly when the one before
    /// it ended, so its phase does not depend on when the tick came).
    pub fn advance(&mut self, now: u64) {
        self.fading.retain(|v| !v.finished(now));
        loop {
            let next_start = match &self.current {
                Some(v) if v.finished(now) => v.start_ns + v.timing.duration_ns,
                Some(_) => return,
                None => now,
            };
            self.current = None;
            let Some((clip, timing)) = self.queue.pop_front() else {
                return;
            };
            self.current = Some(Voice {
                clip,
                timing,
                start_ns: next_start.min(now),
                fade: None,
            });
        }
    }

    /// Calls `f(clip, phase, weight)` for every clip sounding at `now` with a weight > 0.
    pub fn for_each_voice(&self, now: u64, mut f: impl FnMut(&C, f64, f64)) {
        for v in self.current.iter().chain(self.fading.iter()) {
            let w = v.weight(now);
            if w > 0.0 {
                f(&v.clip, v.timing.phase(now.saturating_sub(v.start_ns)), w);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::clip::ClipSpec;

    fn timing(ms: u64) -> ClipTiming {
        let mut s = ClipSpec::new("x");
        s.ms = ms;
        ClipTiming::of(&s)
    }

    fn total_weight(t: &Timeline<u32>, now: u64) -> f64 {
        let mut w = 0.0;
        t.for_each_voice(now, |_, _, x| w += x);
        w
    }

    #[test]
    fn queue_plays_back_to_back_then_idles() {
        let mut t = Timeline::new();
        t.play(vec![(1u32, timing(1000)), (2, timing(1000))], 0);
        t.advance(500_000_000);
        assert_eq!(t.current(), Some(&1));
        t.advance(1_500_000_000);
        assert_eq!(t.current(), Some(&2));
        t.advance(2_000_000_001);
        assert!(t.is_idle());
        assert_eq!(total_weight(&t, 2_000_000_001), 0.0);
    }

    #[test]
    fn interruption_fades_without_a_step() {
        let mut t = Timeline::new();
        t.play(vec![(1u32, timing(2000))], 0);
        let step = 10_000_000; // 100 Hz
        let mut now = 0;
        let mut last = 0.0;
        let mut max_step: f64 = 0.0;
        while now < 4_000_000_000 {
            if now == 900_000_000 {
                t.play(vec![(2, timing(1500))], now);
            }
            t.advance(now);
            let w = total_weight(&t, now);
            max_step = max_step.max((w - last).abs());
            last = w;
            now += step;
        }
        // 200 ms ramps at 100 Hz move the summed weight by well under 0.2 a tick.
        assert!(max_step < 0.2, "max step {max_step}");
    }
}
