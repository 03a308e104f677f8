//! `file://PATH.fap` and `file://PATH.fba`: recordings of the stream through the FAP layer's
//! writers, crash-safe and closed complete on shutdown.
//!
//! - `.fap`: [`FapRecorder`] writes and flushes every frame as it comes and keeps the
//!   header's frame count current, so a killed process leaves a file the tolerant reader
//!   reads up to the last frame.
//! - `.fba`: [`FbaEncoder`] codes each frame; the bytes that are final are appended to the
//!   file after every frame, followed by the partial last byte, which the next frame
//!   overwrites. A killed recording therefore holds every frame's bits and reads back up to
//!   its last frame (without the end code); shutdown writes the end code and syncs.
//!
//! Frames are recorded back to back at the stream's rate. Ticks the clock skipped are
//! filled by repeating the previous frame (at most [`MAX_GAP_FILL`] at once), so a
//! recording keeps the stream's timing.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::address::{FileFormat, LinkAddress, in_range};
use crate::fap::fba::{FbaEncoder, FbaOptions};
use crate::fap::masked::{MaskedPolicy, MaskedPolicyError};
use crate::fap::text::Profile;
use crate::fap::text::{FapRecorder, WriteOptions};
use crate::protocol::FapValues;
use crate::sink::AddressError;
use crate::sink::{
    Address, OutFrame, Sink, SinkBase, SinkError, SinkFactory, SinkFigures, SinkIo, StatsRecorder,
    StreamInfo,
};

/// Most repeated frames written for one gap in the ticks.
pub const MAX_GAP_FILL: u64 = 1000;

/// An `.fba` file written frame by frame, crash-safe.
struct FbaRecorder {
    file: File,
    path: PathBuf,
    encoder: Option<FbaEncoder>,
    /// Length of the final part of the file (the partial byte, if any, follows it).
    written: u64,
}

fn with_path(path: &Path, e: io::Error) -> io::Error {
    io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

#[cfg(unix)]
fn write_at(file: &File, bytes: &[u8], offset: u64) -> io::Result<()> {
    use std::os::unix::fs::FileExt;
    file.write_all_at(bytes, offset)
}

#[cfg(not(unix))]
fn write_at(mut file: &File, bytes: &[u8], offset: u64) -> io::Result<()> {
    use std::io::{Seek, SeekFrom, Write};
    file.seek(SeekFrom::Start(offset))?;
    file.write_all(bytes)
}

impl FbaRecorder {
    fn create(path: &Path, fps: f64, opts: &FbaOptions) -> io::Result<Self> {
        let file = File::create(path).map_err(|e| with_path(path, e))?;
        let mut r = FbaRecorder {
            file,
            path: path.to_path_buf(),
            encoder: Some(FbaEncoder::new(fps, opts)),
            written: 0,
        };
        r.append()?;
        Ok(r)
    }

    fn record(&mut self, values: &FapValues) -> io::Result<()> {
        if let Some(enc) = self.encoder.as_mut() {
            enc.encode_frame(values, 0);
        }
        self.append()
    }

    /// Writes the newly final bytes and the partial byte after them.
    fn append(&mut self) -> io::Result<()> {
        let Some(enc) = self.encoder.as_mut() else {
            return Ok(());
        };
        let (mut bytes, partial) = enc.take_bytes();
        let done = bytes.len() as u64;
        bytes.extend(partial);
        write_at(&self.file, &bytes, self.written).map_err(|e| with_path(&self.path, e))?;
        self.written += done;
        Ok(())
    }

    fn finish(&mut self) -> io::Result<u64> {
        let Some(enc) = self.encoder.take() else {
            return Ok(self.written);
        };
        let (rest, _) = enc.finish();
        write_at(&self.file, &rest, self.written).map_err(|e| with_path(&self.path, e))?;
        self.written += rest.len() as u64;
        self.file
            .set_len(self.written)
            .and_then(|()| self.file.sync_all())
            .map_err(|e| with_path(&self.path, e))?;
        Ok(self.written)
    }
}

impl Drop for FbaRecorder {
    fn drop(&mut self) {
        // Best effort, like FapRecorder: a recorder dropped without finishing is completed.
        let _ = self.finish();
    }
}

enum Recorder {
    Fap(FapRecorder),
    Fba(Box<FbaRecorder>),
}

/// A recording of the stream into a `.fap` or `.fba` file.
pub struct FileSink {
    address: String,
    path: PathBuf,
    format: FileFormat,
    recorder: Option<Recorder>,
    last: Option<(u64, FapValues)>,
    /// The counters, from [`SinkIo::open`] on.
    stats: Option<StatsRecorder>,
    /// The recording's own figures, published every [`FIGURES_PERIOD`] and at the end.
    figures: RecordingFigures,
    publish_at: Option<Instant>,
}

/// How often a recording publishes its [`RecordingFigures`].
const FIGURES_PERIOD: Duration = Duration::from_secs(1);

/// A recording's own figures (a [`SinkFigures`] under the key `recording`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RecordingFigures {
    /// The file written.
    pub path: String,
    /// `fap` or `fba`.
    pub format: &'static str,
    /// Frames written, the repeated ones included.
    pub frames_written: u64,
    /// Of them, repeats of the previous frame written for ticks the clock skipped.
    pub frames_filled: u64,
    /// Whether the file was closed complete.
    pub closed: bool,
}

impl SinkFigures for RecordingFigures {
    const KEY: &'static str = "recording";

    fn summary(&self) -> String {
        format!(
            "{} {} frames ({} filled){}",
            self.path,
            self.frames_written,
            self.frames_filled,
            if self.closed { ", closed" } else { "" }
        )
    }
}

impl std::fmt::Debug for FileSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FileSink")
            .field("address", &self.address)
            .field("format", &self.format)
            .finish()
    }
}

impl FileSink {
    /// A recording of `format` into `path`.
    pub fn new(address: &str, path: PathBuf, format: FileFormat) -> Self {
        let path_text = path.display().to_string();
        FileSink {
            address: address.to_string(),
            path,
            format,
            recorder: None,
            last: None,
            stats: None,
            figures: RecordingFigures {
                path: path_text,
                format: match format {
                    FileFormat::Fap { .. } => "fap",
                    FileFormat::Fba { .. } => "fba",
                },
                ..RecordingFigures::default()
            },
            publish_at: None,
        }
    }

    fn write(&mut self, values: &FapValues) -> io::Result<()> {
        match self.recorder.as_mut() {
            Some(Recorder::Fap(r)) => r.record(values),
            Some(Recorder::Fba(r)) => r.record(values),
            None => Err(io::Error::other("recording not open")),
        }
    }

    fn record(&mut self, frame: &OutFrame, stats: &StatsRecorder) {
        if let Some((tick, prev)) = self.last
            && frame.tick > tick + 1
        {
            let gap = (frame.tick - tick - 1).min(MAX_GAP_FILL);
            for _ in 0..gap {
                if let Err(e) = self.write(&prev) {
                    stats.error(crate::error_text::chain(&e));
                    break;
                }
                stats.wrote(0);
                self.figures.frames_written += 1;
                self.figures.frames_filled += 1;
            }
        }
        match self.write(&frame.values) {
            Ok(()) => {
                stats.frame_sent(false);
                stats.wrote(0);
                self.figures.frames_written += 1;
            }
            Err(e) => {
                stats.frame_dropped();
                stats.error(crate::error_text::chain(&e));
            }
        }
        self.last = Some((frame.tick, frame.values));
    }

    fn close(&mut self, stats: &StatsRecorder) {
        let result = match self.recorder.take() {
            Some(Recorder::Fap(r)) => r.finish().map(|_| ()),
            Some(Recorder::Fba(mut r)) => r.finish().map(|_| ()),
            None => Ok(()),
        };
        match result {
            Ok(()) => self.figures.closed = true,
            Err(e) => stats.error(crate::error_text::chain(&e)),
        }
        if let Ok(m) = std::fs::metadata(&self.path) {
            stats.add_bytes(m.len());
        }
    }
}

impl SinkIo for FileSink {
    type Event = ();

    fn address(&self) -> &str {
        &self.address
    }

    async fn open(&mut self, stream: &StreamInfo, stats: &StatsRecorder) -> Result<(), SinkError> {
        let opened = match self.format {
            FileFormat::Fap { profile, masked } => FapRecorder::create(
                &self.path,
                &stream.name,
                stream.rate_hz,
                &WriteOptions {
                    profile,
                    xface_fapu: None,
                },
            )
            .map(|r| Recorder::Fap(r.with_masked(masked))),
            FileFormat::Fba { quant, intra } => FbaRecorder::create(
                &self.path,
                stream.rate_hz,
                &FbaOptions {
                    fap_quant: quant,
                    intra_period: intra,
                },
            )
            .map(|r| Recorder::Fba(Box::new(r))),
        };
        match opened {
            Ok(r) => {
                self.recorder = Some(r);
                self.stats = Some(stats.clone());
                stats.publish(&self.figures);
                self.publish_at = Some(Instant::now() + FIGURES_PERIOD);
                stats.set_connected(true);
                Ok(())
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Err(SinkError::NotFound(format!(
                "{}: cannot create the recording (does its directory exist?): {e}",
                self.address
            ))),
            Err(e) => Err(SinkError::Io {
                context: format!("{}: creating the recording", self.address),
                source: e,
            }),
        }
    }

    async fn frame(&mut self, frame: &OutFrame) {
        if let Some(stats) = self.stats.clone() {
            self.record(frame, &stats);
        }
    }

    fn next_tick(&self) -> Option<Instant> {
        self.publish_at
    }

    async fn tick(&mut self, now: Instant) {
        if let Some(stats) = &self.stats {
            stats.publish(&self.figures);
        }
        self.publish_at = Some(now + FIGURES_PERIOD);
    }

    async fn finish(&mut self) {
        if let Some(stats) = self.stats.clone() {
            self.close(&stats);
            stats.publish(&self.figures);
        }
    }
}

/// Parses a `file://PATH.fap` or `file://PATH.fba` address and its format's parameters.
pub(super) fn parse(a: &Address) -> Result<LinkAddress, AddressError> {
    a.expect_no_credentials()?;
    let path = PathBuf::from(a.target());
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let format = match ext.as_deref() {
        Some("fap") => {
            a.expect_keys(&["profile", "masked"])?;
            let profile = match a.raw_param("profile") {
                None => Profile::Safe,
                Some(p) => <Profile as clap::ValueEnum>::from_str(p, true).map_err(|_| {
                    a.bad_value(
                        "profile",
                        p,
                        "expected safe, xface, greta, greta69 or visage",
                    )
                })?,
            };
            let masked = match a.raw_param("masked") {
                None => MaskedPolicy::default(),
                Some(p) => p
                    .parse()
                    .map_err(|e: MaskedPolicyError| a.bad_value("masked", p, &e.reason))?,
            };
            FileFormat::Fap { profile, masked }
        }
        Some("fba") => {
            a.expect_keys(&["quant", "intra"])?;
            let quant = match a.param::<u32>("quant")? {
                None => 1,
                Some(q) => in_range(a, "quant", q, 1, 31)? as u8,
            };
            let intra = a.param::<u32>("intra")?.unwrap_or(25);
            FileFormat::Fba { quant, intra }
        }
        _ => {
            return Err(a.bad_value(
                "target",
                a.target(),
                "expected a path ending in .fap or .fba",
            ));
        }
    };
    Ok(LinkAddress::File { path, format })
}

/// The `file` scheme.
#[derive(Debug, Clone, Copy, Default)]
pub struct FileFactory;

impl SinkFactory for FileFactory {
    fn scheme(&self) -> &'static str {
        "file"
    }

    fn usage(&self) -> &'static str {
        "file://PATH.fap[?profile=safe|xface|greta|greta69|visage&masked=none|hold|zero|mirror|lip] or file://PATH.fba[?quant=1..31&intra=N]"
    }

    fn create(&self, address: &Address) -> Result<Box<dyn Sink>, SinkError> {
        match parse(address)? {
            LinkAddress::File { path, format } => Ok(SinkBase::boxed(FileSink::new(
                address.as_str(),
                path,
                format,
            ))),
            _ => Err(super::wrong_scheme(address, "file")),
        }
    }
}
