//! [`Talking`]: speech as a [`FrameSource`] combinator over the performer (or any source).
//! The inner source plays the expression; the mouth of the current utterance is laid over
//! it by one rule, [`blend_speech`]:
//!
//! | FAPs | who drives them while speaking |
//! |---|---|
//! | 3 jaw, 4/5 and 8–11 inner lips, 16/17 protrusion, 44/45 tongue tip, 51/52 and 55–58 outer lips | speech: `speech + (1 - a)(1 - c) · expression`, `a` the mouth's activity (1 in speech, towards 0 in pauses), `c` the bilabial closure (so p, b, m close the lips whatever the expression) |
//! | 6/7, 53/54 lip corners, horizontal | both: `expression + speech` (a smile's stretch stays, rounding narrows it) |
//! | 12/13, 59/60 lip corners, vertical, and everything above the mouth | the expression alone |
//! | 1 viseme | speech (added to the mask while an utterance plays) |
//!
//! So a smile stays a smile while it speaks: its raised corners, cheeks and eyes are the
//! expression's, only the opening of the mouth follows the words.
//!
//! Utterances queue: [`Talking::say`] plays after the current one ends, [`Talking::say_now`]
//! replaces it (the mouth blends from where it was, through the coarticulation's rest). As
//! each starts, its audio goes to the player ([`Talking::with_audio_out`]) with the instant
//! its sample 0 is due, so a queued or interrupting `say` is heard with its mouth.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};

use crossbeam_channel::{Receiver, Sender, TrySendError};

use fapstream_protocol::FapValues;

use super::mouth::{MOUTH_FAPS, Mouth, MouthFrame};
use super::wav::Audio;
use crate::engine::{FrameSource, PerformerCommand};

/// FAPs whose opening speech drives (see the module's table).
const OPENING: [usize; 17] = [
    3, 4, 5, 8, 9, 10, 11, 16, 17, 44, 45, 51, 52, 55, 56, 57, 58,
];

/// Lays the mouth `m` over the expression frame `out` by the module's rule.
pub fn blend_speech(out: &mut FapValues, m: &MouthFrame) {
    // The expression's own opening returns as speech pauses, never through a closure.
    let keep = (1.0 - m.activity.clamp(0.0, 1.0)) * (1.0 - m.closure.clamp(0.0, 1.0));
    for (i, &fap) in MOUTH_FAPS.iter().enumerate() {
        let expr = if out.mask.contains(fap) {
            f64::from(out.values[fap - 1])
        } else {
            0.0
        };
        let v = if OPENING.contains(&fap) {
            m.values[i] + keep * expr
        } else {
            expr + m.values[i]
        };
        out.values[fap - 1] = crate::fap::quantise(v);
        out.mask.set(fap, true);
    }
    out.viseme = m.viseme;
    out.mask.set(1, true);
}

/// What a talking source reports while it runs (shared with other threads).
#[derive(Debug, Default)]
pub struct TalkingState {
    utterances_started: AtomicU64,
    utterances_queued: AtomicU64,
    /// Stream time (ns) at which the current utterance's audio sample 0 is due, + 1 (0: none).
    current_start: AtomicU64,
    /// The same instant on the engine's clock ([`crate::engine::now_ns`]), + 1.
    current_due: AtomicU64,
}

impl TalkingState {
    /// Utterances begun so far.
    pub fn started(&self) -> u64 {
        self.utterances_started.load(Relaxed)
    }

    /// Utterances waiting behind the current one.
    pub fn queued(&self) -> u64 {
        self.utterances_queued.load(Relaxed)
    }

    /// The stream time (ns) of the current utterance's start, if one plays.
    pub fn current_start_ns(&self) -> Option<u64> {
        self.current_start.load(Relaxed).checked_sub(1)
    }

    /// When the current utterance's audio sample 0 is due on the engine's clock
    /// ([`crate::engine::now_ns`], ns), if one plays: where its audio starts.
    pub fn current_due_ns(&self) -> Option<u64> {
        self.current_due.load(Relaxed).checked_sub(1)
    }
}

/// One mouth sample taken on the clock thread: stream time (ns), jaw and lip gap (MNS).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MouthSample {
    /// The frame's stream time, ns.
    pub t_ns: u64,
    /// Time in the utterance's audio, ms.
    pub audio_ms: f64,
    /// FAP 3 as sent.
    pub jaw: i32,
    /// The inner lips' gap as sent (FAP 3 - FAP 4 - FAP 5), MNS.
    pub aperture: f64,
    /// The speech layer's own share of that gap (the mouth's shape before the expression's
    /// opening is added in pauses), MNS.
    pub speech_aperture: f64,
}

/// An utterance's audio and the instant its sample 0 is due on the engine's clock
/// ([`crate::engine::now_ns`]), as a [`Talking`] hands it to the audio player when the
/// utterance starts.
#[derive(Clone, Debug)]
pub struct DueAudio {
    /// The samples.
    pub audio: Arc<Audio>,
    /// When sample 0 is to be heard, engine clock ns.
    pub due_ns: u64,
}

/// Utterances a [`Speaker`] may have waiting for the clock thread.
pub const SPEAKER_QUEUE: usize = 8;

/// Why a [`Speaker`] could not hand an utterance over.
#[derive(Debug, thiserror::Error)]
pub enum SpeakError {
    /// [`SPEAKER_QUEUE`] utterances already wait for the clock thread.
    #[error("busy: {SPEAKER_QUEUE} utterances already wait for the clock")]
    Busy,
    /// The talking source is gone (the stream ended).
    #[error("the stream has ended")]
    Stopped,
}

/// Hands utterances to a running [`Talking`] from any thread (the control port's `say`);
/// the clock thread takes them at its next frame.
#[derive(Clone, Debug)]
pub struct Speaker {
    tx: Sender<(Mouth, bool)>,
}

impl Speaker {
    /// Queues `mouth` after the current utterance, or, with `interrupt`, replaces it.
    pub fn say(&self, mouth: Mouth, interrupt: bool) -> Result<(), SpeakError> {
        self.tx.try_send((mouth, interrupt)).map_err(|e| match e {
            TrySendError::Full(_) => SpeakError::Busy,
            TrySendError::Disconnected(_) => SpeakError::Stopped,
        })
    }
}

/// The performer (or any source) with a speaking mouth.
pub struct Talking<S> {
    inner: S,
    inbox: Receiver<(Mouth, bool)>,
    outbox: Sender<(Mouth, bool)>,
    current: Option<(Mouth, u64)>,
    queue: VecDeque<Mouth>,
    frame_ms: f64,
    lead_ns: u64,
    scratch: MouthFrame,
    trace: Arc<Mutex<Vec<MouthSample>>>,
    state: Arc<TalkingState>,
    audio_out: Option<Sender<DueAudio>>,
}

impl<S: FrameSource> Talking<S> {
    /// `inner` with a mouth sampled for frames of `frame_ms` (the stream's period).
    pub fn new(inner: S, frame_ms: f64) -> Self {
        let (outbox, inbox) = crossbeam_channel::bounded(SPEAKER_QUEUE);
        Talking {
            inner,
            inbox,
            outbox,
            current: None,
            queue: VecDeque::with_capacity(16),
            frame_ms,
            lead_ns: 0,
            scratch: MouthFrame::default(),
            trace: Arc::new(Mutex::new(Vec::new())),
            state: Arc::new(TalkingState::default()),
            audio_out: None,
        }
    }

    /// Hands each utterance's audio to `player` as it starts, with the instant its sample 0
    /// is due (the clock thread only `try_send`s: a full channel drops the audio, never the
    /// frame).
    pub fn with_audio_out(mut self, player: Sender<DueAudio>) -> Self {
        self.audio_out = Some(player);
        self
    }

    /// Starts each utterance `lead` ns after the frame that takes it (time for the audio
    /// player to start; the mouth rests meanwhile).
    pub fn with_lead(mut self, lead_ns: u64) -> Self {
        self.lead_ns = lead_ns;
        self
    }

    /// Keeps up to `frames` mouth samples (allocated now, none on the clock thread; the
    /// clock only `try_lock`s, so a reader never delays it: a sample it would wait for is
    /// skipped).
    pub fn with_trace(mut self, frames: usize) -> Self {
        self.trace = Arc::new(Mutex::new(Vec::with_capacity(frames)));
        self
    }

    /// A handle that gives this source utterances from another thread.
    pub fn speaker(&self) -> Speaker {
        Speaker {
            tx: self.outbox.clone(),
        }
    }

    /// The shared counters.
    pub fn state(&self) -> Arc<TalkingState> {
        self.state.clone()
    }

    /// The mouth samples kept (see [`Talking::with_trace`]), shared: read it after the
    /// stream ends.
    pub fn trace(&self) -> Arc<Mutex<Vec<MouthSample>>> {
        self.trace.clone()
    }

    /// Queues `mouth` after the current utterance.
    pub fn say(&mut self, mouth: Mouth) {
        self.queue.push_back(mouth);
        self.state
            .utterances_queued
            .store(self.queue.len() as u64, Relaxed);
    }

    /// Drops the current utterance and what is queued; `mouth` starts at the next frame.
    pub fn say_now(&mut self, mouth: Mouth) {
        self.queue.clear();
        self.current = None;
        self.say(mouth);
    }

    /// Whether an utterance plays or waits.
    pub fn is_speaking(&self) -> bool {
        self.current.is_some() || !self.queue.is_empty()
    }

    /// The inner source.
    pub fn inner(&self) -> &S {
        &self.inner
    }
}

impl<S: FrameSource> FrameSource for Talking<S> {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        let alive = self.inner.frame(now_ns, out);
        while let Ok((mouth, interrupt)) = self.inbox.try_recv() {
            if interrupt {
                self.say_now(mouth);
            } else {
                self.say(mouth);
            }
        }
        if let Some((m, start)) = &self.current
            && now_ns as f64 > *start as f64 + m.duration_ms() * 1e6 + 0.5 * self.frame_ms * 1e6
        {
            self.current = None;
            self.state.current_start.store(0, Relaxed);
            self.state.current_due.store(0, Relaxed);
        }
        if self.current.is_none()
            && let Some(m) = self.queue.pop_front()
        {
            let start = now_ns + self.lead_ns;
            self.current = Some((m, start));
            self.state.utterances_started.fetch_add(1, Relaxed);
            self.state.current_start.store(start + 1, Relaxed);
            // The frame is made at its tick: the engine's clock now is the stream's `now_ns`.
            let due = crate::engine::now_ns() + self.lead_ns;
            self.state.current_due.store(due + 1, Relaxed);
            if let (Some(tx), Some((m, _))) = (&self.audio_out, &self.current)
                && let Some(audio) = m.audio()
            {
                let _ = tx.try_send(DueAudio {
                    audio: audio.clone(),
                    due_ns: due,
                });
            }
            self.state
                .utterances_queued
                .store(self.queue.len() as u64, Relaxed);
        }
        if let Some((m, start)) = &self.current {
            let t_ms = (now_ns as f64 - *start as f64) / 1e6;
            m.at(t_ms, self.frame_ms, &mut self.scratch);
            blend_speech(out, &self.scratch);
            if let Ok(mut trace) = self.trace.try_lock()
                && trace.len() < trace.capacity()
            {
                trace.push(MouthSample {
                    t_ns: now_ns,
                    audio_ms: t_ms,
                    jaw: out.values[2],
                    aperture: f64::from(out.values[2])
                        - f64::from(out.values[3])
                        - f64::from(out.values[4]),
                    speech_aperture: self.scratch.shape.aperture(),
                });
            }
        }
        alive
    }

    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        self.inner.command(cmd, now_ns);
    }

    fn is_idle(&self) -> bool {
        self.inner.is_idle() && !self.is_speaking()
    }
}
