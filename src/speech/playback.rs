//! The utterance's audio through the system's output device (cargo feature `audio`, cpal:
//! ALSA on Linux), its sample 0 played at a given instant on the engine's clock
//! ([`crate::engine::now_ns`]).
//!
//! Alignment: in each of the device's callbacks, the first frame of the buffer will be
//! heard at `now + (playback - callback)`, the device's own announced delay
//! ([`cpal::OutputStreamTimestamp`]); each output frame then takes the sample of the
//! utterance that is due at that instant (silence before sample 0 and after the end), so
//! a late start, a changing delay or another device rate never shifts the audio against
//! the stream. The stream (and cpal's callback thread) lives as long as the [`Playback`].

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use cpal::traits::{DeviceTrait, HostTrait, StreamTrait};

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
    /// Frames of the utterance written so far.
    frames: AtomicU64,
}

/// Audio being played; stops when dropped.
pub struct Playback {
    _stream: cpal::Stream,
    shared: Arc<Shared>,
    device_rate: u32,
}

impl Playback {
    /// Plays `audio` on the default output device, its sample 0 heard at `due_ns` on the
    /// engine's clock.
    pub fn start(audio: &Audio, due_ns: u64) -> Result<Playback, PlaybackError> {
        let device = cpal::default_host()
            .default_output_device()
            .ok_or(PlaybackError::NoDevice)?;
        let err = |e: cpal::Error| PlaybackError::Device(e.to_string());
        let supported = device.default_output_config().map_err(err)?;
        let config = supported.config();
        let shared = Arc::new(Shared::default());
        let src = Arc::new(audio.clone());
        let build = |format| -> Result<cpal::Stream, PlaybackError> {
            let mut fill = Filler::new(src.clone(), shared.clone(), &config, due_ns);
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
        })
    }

    /// The device's announced playout delay in its last callback, ms.
    pub fn device_delay_ms(&self) -> f64 {
        self.shared.delay_ns.load(Relaxed) as f64 / 1e6
    }

    /// Frames of the utterance written to the device so far.
    pub fn frames_written(&self) -> u64 {
        self.shared.frames.load(Relaxed)
    }

    /// The device's rate, Hz.
    pub fn device_rate(&self) -> u32 {
        self.device_rate
    }
}

/// The callback's state: which sample is due when.
struct Filler {
    audio: Arc<Audio>,
    shared: Arc<Shared>,
    channels: usize,
    device_rate: f64,
    due_ns: u64,
}

impl Filler {
    fn new(audio: Arc<Audio>, shared: Arc<Shared>, c: &cpal::StreamConfig, due_ns: u64) -> Self {
        Filler {
            audio,
            shared,
            channels: usize::from(c.channels.max(1)),
            device_rate: f64::from(c.sample_rate.max(1)),
            due_ns,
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
        let rate = f64::from(self.audio.rate.max(1));
        let mut written = 0;
        for (k, frame) in data.chunks_mut(self.channels).enumerate() {
            let t_ns = heard_ns as f64 + k as f64 * 1e9 / self.device_rate - self.due_ns as f64;
            let i = (t_ns * rate / 1e9).floor();
            let s = if i >= 0.0 && (i as usize) < self.audio.samples.len() {
                written += 1;
                self.audio.samples[i as usize]
            } else {
                0
            };
            frame.fill(conv(s));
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
        // Due 3 ms after the buffer is heard: 6 frames of silence at 2 kHz, then each
        // 1 kHz sample twice, on both channels.
        let mut f = Filler::new(audio, shared.clone(), &config, 1_003_000_000);
        let mut data = [0i16; 2 * 12];
        f.fill_heard_at(&mut data, 1_000_000_000, |s| s);
        let left: Vec<i16> = data.iter().step_by(2).copied().collect();
        assert_eq!(left, [0, 0, 0, 0, 0, 0, 1, 1, 2, 2, 3, 3]);
        assert_eq!(data[12], data[13]);
        assert_eq!(shared.frames.load(Relaxed), 6);
        // Heard after the end: silence.
        f.fill_heard_at(&mut data, 2_000_000_000, |s| s);
        assert!(data.iter().all(|&s| s == 0));
    }
}
