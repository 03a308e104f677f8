//! A crash-safe `.fap` recorder.
//!
//! Each frame's mask and value lines go to the file in one `write` and are flushed before
//! [`FapRecorder::record`] returns, so a process killed at any moment leaves a file whose
//! complete frames the tolerant reader recovers (an interrupted last frame is dropped). The
//! header's frame count is a fixed-width field (the count, then spaces to
//! [`COUNT_WIDTH`] characters) that is rewritten in place after every frame and on
//! [`FapRecorder::finish`]: a killed recording's count is at most one frame short, and the
//! reader tolerates that.

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use fapstream_protocol::FapValues;

use super::write::{Changes, LineStyle, WriteOptions};
use crate::fap::masked::{MaskedFill, MaskedPolicy};

/// Width of the header's frame-count field (digits plus trailing spaces).
pub const COUNT_WIDTH: usize = 10;

/// Writes frames to a `.fap` file as they come, safely against being killed.
#[derive(Debug)]
pub struct FapRecorder {
    file: File,
    path: PathBuf,
    style: LineStyle,
    count_offset: u64,
    frames: u64,
    buf: Vec<u8>,
    changes: Changes,
    finished: bool,
    /// Boxed: the hold state is two frames' worth.
    masked: Box<MaskedFill>,
}

fn with_path(path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

impl FapRecorder {
    /// Creates (truncates) `path` and writes the header with a frame count of 0. A live
    /// recording cannot be resampled, so a rate the profile would not write as it is is
    /// refused: Greta's profiles need `fps` = 25 (Greta ignores the header and plays at
    /// 25 fps), the others an integer rate (Xface truncates 12.5 to 12, VREng paces by it);
    /// `visage` takes any rate.
    pub fn create(path: &Path, name: &str, fps: f64, opts: &WriteOptions) -> io::Result<Self> {
        if !opts.profile.takes_rate(fps) {
            let want = if opts.profile.is_greta() {
                "25 fps only (Greta plays every file at 25 fps)".to_string()
            } else {
                format!(
                    "an integer frame rate (readers take a .fap header's rate as an integer: Xface truncates {fps} to {}); stream at {} or {} fps, or record with profile=visage (any rate) and resample it with `fap convert`",
                    fps.trunc(),
                    fps.floor(),
                    fps.ceil()
                )
            };
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "the {} profile records at {want} (got {fps})",
                    opts.profile.name()
                ),
            ));
        }
        let style = LineStyle::new(opts);
        let mut file = File::create(path).map_err(|e| with_path(path, e))?;
        let head = style.header(name, fps, 0);
        // `head` ends with the count "0": pad it to the fixed width.
        let count_offset = (head.len() - 1) as u64;
        let line = format!("{head:<width$}\n", width = head.len() - 1 + COUNT_WIDTH);
        file.write_all(line.as_bytes())
            .and_then(|()| file.flush())
            .map_err(|e| with_path(path, e))?;
        Ok(FapRecorder {
            file,
            path: path.to_path_buf(),
            style,
            count_offset,
            frames: 0,
            buf: Vec::with_capacity(512),
            changes: Changes::default(),
            finished: false,
            masked: Box::default(),
        })
    }

    /// Fills masked-off FAPs of every recorded frame by `policy` (default: none).
    pub fn with_masked(mut self, policy: MaskedPolicy) -> Self {
        self.masked = Box::new(MaskedFill::new(policy));
        self
    }

    /// Appends one frame (numbered from 0) and flushes it to the file.
    pub fn record(&mut self, values: &FapValues) -> io::Result<()> {
        if self.frames >= 10u64.pow(COUNT_WIDTH as u32) - 1 {
            return Err(io::Error::other("frame count exceeds the header field"));
        }
        self.buf.clear();
        let values = self.masked.apply(values);
        self.style
            .frame(&mut self.buf, self.frames, &values, &mut self.changes);
        self.file
            .write_all(&self.buf)
            .and_then(|()| self.file.flush())
            .map_err(|e| with_path(&self.path, e))?;
        self.frames += 1;
        self.write_count()
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// FAP 1/2 frames dropped by the profile and values clamped so far.
    pub fn changes(&self) -> (usize, usize) {
        (self.changes.dropped_high_level, self.changes.clamped)
    }

    /// Rewrites the frame count, syncs the file to disk and returns the frame count.
    pub fn finish(mut self) -> io::Result<u64> {
        self.close()?;
        Ok(self.frames)
    }

    fn close(&mut self) -> io::Result<()> {
        if self.finished {
            return Ok(());
        }
        self.finished = true;
        self.write_count()?;
        self.file.sync_all().map_err(|e| with_path(&self.path, e))
    }

    fn write_count(&mut self) -> io::Result<()> {
        let field = format!("{:<width$}", self.frames, width = COUNT_WIDTH);
        write_at(&mut self.file, field.as_bytes(), self.count_offset)
            .map_err(|e| with_path(&self.path, e))
    }
}

impl Drop for FapRecorder {
    fn drop(&mut self) {
        // Best effort: a recorder dropped without `finish` still fixes its count.
        let _ = self.close();
    }
}

#[cfg(unix)]
fn write_at(file: &mut File, bytes: &[u8], offset: u64) -> io::Result<()> {
    use std::os::unix::fs::FileExt;
    file.write_all_at(bytes, offset)
}

#[cfg(not(unix))]
fn write_at(file: &mut File, bytes: &[u8], offset: u64) -> io::Result<()> {
    use std::io::{Seek, SeekFrom};
    file.seek(SeekFrom::Start(offset))?;
    file.write_all(bytes)?;
    file.seek(SeekFrom::End(0)).map(|_| ())
}
