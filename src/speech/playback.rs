//! The utterances' audio through the system's output device (cargo feature `audio`, cpal:
//! ALSA on Linux), each one's sample 0 played at the instant it is due on the engine's clock
//! ([`crate::engine::now_ns`]). The stream opens once, plays silence, and takes each
//! utterance's [`DueAudio`] from a channel as its utterance starts (a new one replaces the
//! one playing: a `say` that interrupts is heard at once).
//!
//! Alignment: when an utterance's audio arrives, the callback places its sample 0 at the
//! device frame heard at the due instant, from the buffer's first frame heard at
//! `now + (playback - callback)` (the device's own announced delay,
//! [`cpal::OutputStreamTimestamp`]); from there on the device's frames are the clock (each
//! frame one sample period), so a callback that runs late or early never skips or repeats a
//! sample. Another device rate takes the sample due at each frame. The stream (and cpal's
//! callback thread) lives as long as the [`Playback`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

use crossbeam_channel::Receiver;

use super::talking::DueAudio;
use super::wav::Audio;
use crate::engine::now_ns;

/// Why the audio is not played.
#[derive(Debug, thiserror::Error)]
pub enum PlaybackError {
    /// The system has no default output device.
    #[error("no audio output device")]
    NoDevice,
    /// The device refused a configuration or a stream.
    #[error("the audio device refused: {0}")]
    Device(String),
}

/// What the device reported while playing.
#[derive(Debug, Default)]
struct Shared {
    /// The device's announced delay in the last callback, ns.
    delay_ns: AtomicU64,
    /// Frames of utterances written so far.
    frames: AtomicU64,
    /// Utterances begun.
    clips: AtomicU64,
    /// The last utterance's sample 0 placed this far (ns) after its due instant, + 2^63
    /// (0: none yet): under a device frame (audio that arrives late starts part-way, in
    /// step).
    start_error: AtomicU64,
}

const ERROR_BIAS: u64 = 1 << 63;

/// Audio being played; stops when dropped.
pub struct Playback {
    _stream: cpal::Stream,
    shared: Arc<Shared>,
    device_rate: u32,
    device_channels: u16,
    device_format: String,
}

impl Playback {
    /// Opens the default output device and plays each [`DueAudio`] that `clips` brings.
    pub fn start(clips: Receiver<DueAudio>) -> Result<Playback, PlaybackError> {
        let device = cpal::default_host()
            .default_output_device()
            .ok_or(PlaybackError::NoDevice)?;
        let err = |e: cpal::Error| PlaybackError::Device(e.to_string());
        let supported = device.default_output_config().map_err(err)?;
        let config = supported.config();
        let shared = Arc::new(Shared::default());
        let build = |format| -> Result<cpal::Stream, PlaybackError> {
            let mut fill = Filler::new(clips.clone(), shared.clone(), &config);
            let on_error = |e| eprintln!("audio: {e}");
            match format {
                cpal::SampleFormat::F32 => device.build_output_stream(
                    config,
                    move |data: &mut [f32], info: &cpal::OutputCallbackInfo| {
                        fill.fill(data, info, |s| f32::from(s) / 32768.0)
                    },
                    on_error,
                    None,
                ),
                cpal::SampleFormat::I16 => device.build_output_stream(
                    config,
                    move |data: &mut [i16], info: &cpal::OutputCallbackInfo| {
                        fill.fill(data, info, |s| s)
                    },
                    on_error,
                    None,
                ),
                other => {
                    return Err(PlaybackError::Device(format!(
                        "sample format {other} (f32 or i16 only)"
                    )));
                }
            }
            .map_err(err)
        };
        let stream = build(supported.sample_format())?;
        stream.play().map_err(err)?;
        Ok(Playback {
            _stream: stream,
            shared,
            device_rate: config.sample_rate,
            device_channels: config.channels,
            device_format: supported.sample_format().to_string(),
        })
    }

    /// The device's announced playout delay in its last callback, ms.
    pub fn device_delay_ms(&self) -> f64 {
        self.shared.delay_ns.load(Relaxed) as f64 / 1e6
    }

    /// Frames of utterances written to the device so far.
    pub fn frames_written(&self) -> u64 {
        self.shared.frames.load(Relaxed)
    }

    /// Utterances whose audio has begun.
    pub fn clips(&self) -> u64 {
        self.shared.clips.load(Relaxed)
    }

    /// How far (ms) the last utterance's sample 0 was placed after its due instant, on the
    /// device's announced clock (under one device frame).
    pub fn start_error_ms(&self) -> Option<f64> {
        match self.shared.start_error.load(Relaxed) {
            0 => None,
            e => Some((e as i128 - ERROR_BIAS as i128) as f64 / 1e6),
        }
    }

    /// The device's channels (each frame plays the sample on all of them).
    pub fn device_channels(&self) -> u16 {
        self.device_channels
    }

    /// The device's sample format (`f32` or `i16`).
    pub fn device_format(&self) -> &str {
        &self.device_format
    }

    /// The device's rate, Hz.
    pub fn device_rate(&self) -> u32 {
        self.device_rate
    }
}

/// The callback's state: the utterance playing and the device frame of its sample 0.
struct Filler {
    clips: Receiver<DueAudio>,
    audio: Option<Arc<Audio>>,
    shared: Arc<Shared>,
    channels: usize,
    device_rate: f64,
    /// Device frames written so far (the device's clock).
    frame: u64,
    /// The device frame at which the current audio's sample 0 plays.
    start_frame: f64,
}

impl Filler {
    fn new(clips: Receiver<DueAudio>, shared: Arc<Shared>, c: &cpal::StreamConfig) -> Self {
        Filler {
            clips,
            audio: None,
            shared,
            channels: usize::from(c.channels.max(1)),
            device_rate: f64::from(c.sample_rate.max(1)),
            frame: 0,
            start_frame: 0.0,
        }
    }

    fn fill<T: Copy>(
        &mut self,
        data: &mut [T],
        info: &cpal::OutputCallbackInfo,
        conv: impl Fn(i16) -> T,
    ) {
        let ts = info.timestamp();
        let delay = ts.playback.duration_since(ts.callback).as_nanos() as u64;
        self.shared.delay_ns.store(delay, Relaxed);
        self.fill_heard_at(data, now_ns() + delay, conv);
    }

    /// Fills `data` whose first frame is heard at `heard_ns` (engine clock).
    fn fill_heard_at<T: Copy>(&mut self, data: &mut [T], heard_ns: u64, conv: impl Fn(i16) -> T) {
        while let Ok(c) = self.clips.try_recv() {
            let ahead_ns = c.due_ns as f64 - heard_ns as f64;
            let offset = (ahead_ns * self.device_rate / 1e9).ceil();
            self.start_frame = self.frame as f64 + offset;
            let error_ns = (offset * 1e9 / self.device_rate - ahead_ns) as i64;
            self.shared
                .start_error
                .store((error_ns as i128 + ERROR_BIAS as i128) as u64, Relaxed);
            self.shared.clips.fetch_add(1, Relaxed);
            self.audio = Some(c.audio);
        }
        let mut written = 0;
        for frame in data.chunks_mut(self.channels) {
            let s = match &self.audio {
                Some(a) => {
                    let k = self.frame as f64 - self.start_frame;
                    let i = (k * f64::from(a.rate.max(1)) / self.device_rate).floor();
                    if i >= 0.0 && (i as usize) < a.samples.len() {
                        written += 1;
                        a.samples[i as usize]
                    } else {
                        0
                    }
                }
                None => 0,
            };
            frame.fill(conv(s));
            self.frame += 1;
        }
        self.shared.frames.fetch_add(written, Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_zero_is_heard_when_due_at_any_device_rate() {
        let audio = Arc::new(Audio {
            rate: 1000,
            samples: (1..=10).collect(),
        });
        let config = cpal::StreamConfig {
            channels: 2,
            sample_rate: 2000,
            buffer_size: cpal::BufferSize::Default,
        };
        let shared = Arc::new(Shared::default());
        let (tx, rx) = crossbeam_channel::bounded(4);
        let mut f = Filler::new(rx, shared.clone(), &config);
        // Nothing to play: silence.
        let mut data = [7i16; 2 * 12];
        f.fill_heard_at(&mut data, 999_000_000, |s| s);
        assert!(data.iter().all(|&s| s == 0));
        // Due 3 ms after the next buffer is heard: 6 frames of silence at 2 kHz, then each
        // 1 kHz sample twice, on both channels.
        tx.send(DueAudio {
            audio: audio.clone(),
            due_ns: 1_009_000_000,
        })
        .unwrap();
        f.fill_heard_at(&mut data, 1_006_000_000, |s| s);
        let left: Vec<i16> = data.iter().step_by(2).copied().collect();
        assert_eq!(left, [0, 0, 0, 0, 0, 0, 1, 1, 2, 2, 3, 3]);
        assert_eq!(data[12], data[13]);
        assert_eq!(shared.frames.load(Relaxed), 6);
        assert_eq!(shared.clips.load(Relaxed), 1);
        // The device's frames are the clock: a late callback neither skips nor repeats.
        f.fill_heard_at(&mut data, 1_500_000_000, |s| s);
        let left: Vec<i16> = data.iter().step_by(2).copied().collect();
        assert_eq!(left, [4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9]);
        // A new utterance replaces the one playing, from its own due instant.
        tx.send(DueAudio {
            audio,
            due_ns: 1_501_000_000,
        })
        .unwrap();
        f.fill_heard_at(&mut data, 1_500_000_000, |s| s);
        let left: Vec<i16> = data.iter().step_by(2).copied().collect();
        assert_eq!(left, [0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]);
    }
}
