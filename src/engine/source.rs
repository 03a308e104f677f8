//! [`FrameSource`]: what the clock thread asks for a frame every tick; [`FileSource`]
//! relays recorded frames (a `.fap` or `.fba` file read into memory) at a fixed rate.

use fapstream_protocol::FapValues;

use super::performer::{Performer, PerformerCommand};

/// Produces one FAP frame per tick on the clock thread. Implementations must not block,
/// do I/O or allocate in [`FrameSource::frame`].
pub trait FrameSource: Send {
    /// Writes the frame due at `now_ns` (the tick's deadline, ns since the stream started)
    /// into `out`; returns false when the source has ended (nothing is written then).
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool;

    /// Applies a performer command at `now_ns`. Sources that do not perform ignore it.
    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        let _ = (cmd, now_ns);
    }

    /// Whether the face is at rest (nothing plays): stopping needs no fade to neutral.
    fn is_idle(&self) -> bool {
        true
    }
}

impl FrameSource for Performer {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        Performer::frame(self, now_ns, out);
        true
    }

    fn command(&mut self, cmd: PerformerCommand, now_ns: u64) {
        self.apply(cmd, now_ns);
    }

    fn is_idle(&self) -> bool {
        Performer::is_idle(self)
    }
}

/// A recording's frame rate that is not a positive number.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("frame rate {fps}: expected a positive number")]
pub struct FrameRateError {
    /// The rate given.
    pub fps: f64,
}

impl FrameRateError {
    /// `Ok` when `fps` is finite and above 0.
    pub fn check(fps: f64) -> Result<(), FrameRateError> {
        if fps.is_finite() && fps > 0.0 {
            Ok(())
        } else {
            Err(FrameRateError { fps })
        }
    }
}

/// Recorded frames played at the file's rate: the frame shown at time `t` is
/// `frames[floor(t * fps)]`, so a clock at another rate resamples (holds or skips frames).
#[derive(Clone, Debug)]
pub struct FileSource {
    frames: Vec<FapValues>,
    fps: f64,
}

impl FileSource {
    /// A source of `frames` recorded at `fps` frames per second (> 0).
    pub fn new(frames: Vec<FapValues>, fps: f64) -> Result<Self, FrameRateError> {
        FrameRateError::check(fps)?;
        Ok(FileSource { frames, fps })
    }

    /// Frames in the recording.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether the recording is empty.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The recording's length in ns.
    pub fn duration_ns(&self) -> u64 {
        (self.frames.len() as f64 / self.fps * 1e9) as u64
    }
}

impl FrameSource for FileSource {
    fn frame(&mut self, now_ns: u64, out: &mut FapValues) -> bool {
        // Exact for integer rates; a tiny epsilon keeps t = k / fps on frame k.
        let i = (now_ns as f64 * self.fps / 1e9 + 1e-6) as usize;
        match self.frames.get(i) {
            Some(v) => {
                *out = *v;
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_source_resamples_and_ends() {
        let frames: Vec<FapValues> = (0..25)
            .map(|i| {
                let mut v = FapValues::default();
                v.mask.set(3, true);
                v.values[2] = i;
                v
            })
            .collect();
        let mut s = FileSource::new(frames, 25.0).unwrap();
        let mut out = FapValues::default();
        // At 100 Hz each frame is held for 4 ticks.
        let got: Vec<i32> = (0..100)
            .map(|k| {
                assert!(s.frame(k * 10_000_000, &mut out));
                out.values[2]
            })
            .collect();
        assert_eq!(&got[..9], &[0, 0, 0, 0, 1, 1, 1, 1, 2]);
        assert_eq!(got[99], 24);
        assert!(!s.frame(1_000_000_000, &mut out));
        assert!(FileSource::new(Vec::new(), 0.0).is_err());
    }
}
