//! 16-bit PCM mono WAV, written and read by hand (RIFF header, `fmt ` and `data` chunks):
//! the audio espeak-ng synthesises is written beside the stream, and a recorded WAV given
//! with `--audio` is read for its length and its loudness envelope.

use std::io::Write as _;
use std::path::Path;

/// Mono 16-bit audio.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Audio {
    /// Samples per second.
    pub rate: u32,
    /// The samples.
    pub samples: Vec<i16>,
}

/// Why a WAV file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum WavError {
    /// Reading or writing the file.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error.
        source: std::io::Error,
    },
    /// Not a RIFF/WAVE file, or a chunk runs past the end.
    #[error("not a WAV file: {0}")]
    Format(&'static str),
    /// A WAV this reader does not take (only 16-bit PCM; stereo is mixed to mono).
    #[error("unsupported WAV: {0}")]
    Unsupported(String),
}

impl Audio {
    /// Its length in ms.
    pub fn duration_ms(&self) -> f64 {
        if self.rate == 0 {
            0.0
        } else {
            self.samples.len() as f64 * 1000.0 / f64::from(self.rate)
        }
    }

    /// The WAV file's bytes.
    pub fn to_wav_bytes(&self) -> Vec<u8> {
        let data_len = (self.samples.len() * 2) as u32;
        let mut b = Vec::with_capacity(44 + data_len as usize);
        b.extend_from_slice(b"RIFF");
        b.extend_from_slice(&(36 + data_len).to_le_bytes());
        b.extend_from_slice(b"WAVEfmt ");
        b.extend_from_slice(&16u32.to_le_bytes());
        b.extend_from_slice(&1u16.to_le_bytes()); // PCM
        b.extend_from_slice(&1u16.to_le_bytes()); // mono
        b.extend_from_slice(&self.rate.to_le_bytes());
        b.extend_from_slice(&(self.rate * 2).to_le_bytes()); // bytes per second
        b.extend_from_slice(&2u16.to_le_bytes()); // block align
        b.extend_from_slice(&16u16.to_le_bytes()); // bits per sample
        b.extend_from_slice(b"data");
        b.extend_from_slice(&data_len.to_le_bytes());
        for s in &self.samples {
            b.extend_from_slice(&s.to_le_bytes());
        }
        b
    }

    /// Writes it to `path` as a WAV file.
    pub fn write_wav(&self, path: &Path) -> Result<(), WavError> {
        let io = |source| WavError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut f = std::fs::File::create(path).map_err(io)?;
        f.write_all(&self.to_wav_bytes()).map_err(io)?;
        f.sync_all().map_err(io)
    }

    /// Reads a WAV file.
    pub fn read_wav(path: &Path) -> Result<Audio, WavError> {
        let bytes = std::fs::read(path).map_err(|source| WavError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Audio::from_wav_bytes(&bytes)
    }

    /// Parses WAV bytes (16-bit PCM, mono or several channels mixed to mono).
    pub fn from_wav_bytes(b: &[u8]) -> Result<Audio, WavError> {
        if b.len() < 12 || &b[0..4] != b"RIFF" || &b[8..12] != b"WAVE" {
            return Err(WavError::Format("no RIFF/WAVE header"));
        }
        let u16_at = |i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
        let u32_at = |i: usize| u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let mut pos = 12;
        let mut fmt: Option<(u16, u16, u32, u16)> = None;
        while pos + 8 <= b.len() {
            let id = &b[pos..pos + 4];
            let len = u32_at(pos + 4) as usize;
            let body = pos + 8;
            // espeak-ng writes 0x7fffffff as the length of a streamed data chunk.
            let end = body.saturating_add(len).min(b.len());
            if id == b"fmt " {
                if len < 16 || body + 16 > b.len() {
                    return Err(WavError::Format("short fmt chunk"));
                }
                fmt = Some((
                    u16_at(body),
                    u16_at(body + 2),
                    u32_at(body + 4),
                    u16_at(body + 14),
                ));
            } else if id == b"data" {
                let (format, channels, rate, bits) =
                    fmt.ok_or(WavError::Format("data before fmt"))?;
                if format != 1 || bits != 16 || channels == 0 {
                    return Err(WavError::Unsupported(format!(
                        "format {format}, {bits} bits, {channels} channels (16-bit PCM only)"
                    )));
                }
                let ch = usize::from(channels);
                let samples = b[body..end]
                    .chunks_exact(2 * ch)
                    .map(|frame| {
                        let sum: i32 = frame
                            .chunks_exact(2)
                            .map(|s| i32::from(i16::from_le_bytes([s[0], s[1]])))
                            .sum();
                        (sum / channels as i32) as i16
                    })
                    .collect();
                return Ok(Audio { rate, samples });
            }
            pos = body.saturating_add(len + (len & 1));
        }
        Err(WavError::Format("no data chunk"))
    }

    /// The RMS loudness over windows of `window_ms`, one value per window (from sample 0).
    pub fn envelope(&self, window_ms: f64) -> Vec<f64> {
        let n = ((window_ms * f64::from(self.rate) / 1000.0) as usize).max(1);
        self.samples
            .chunks(n)
            .map(|c| {
                let s: f64 = c.iter().map(|&x| f64::from(x) * f64::from(x)).sum();
                (s / c.len() as f64).sqrt()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let a = Audio {
            rate: 22050,
            samples: (0..1000).map(|i| (i * 37 % 2000 - 1000) as i16).collect(),
        };
        let b = Audio::from_wav_bytes(&a.to_wav_bytes()).unwrap();
        assert_eq!(a, b);
        assert!(Audio::from_wav_bytes(b"RIFF....WAVX").is_err());
        assert!((a.duration_ms() - 1000.0 * 1000.0 / 22050.0).abs() < 1e-9);
    }

    proptest::proptest! {
        #[test]
        fn never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200)) {
            let mut b = b"RIFF\0\0\0\0WAVEfmt ".to_vec();
            b.extend_from_slice(&bytes);
            let _ = Audio::from_wav_bytes(&b);
            let _ = Audio::from_wav_bytes(&bytes);
        }
    }
}
