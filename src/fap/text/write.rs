//! The `.fap` writer: the safe subset of reference §6.1 by default, and profiles for the
//! quirks of Xface, Greta and the visage encoder.
//!
//! | profile | version | mask tokens | FAP 1/2 | frame rate | other |
//! |---|---|---|---|---|---|
//! | `safe` | 2.1 | 68 | dropped (Greta cannot read them) | integer (a non-integer rate is resampled) | name without spaces, frames 0.., integers, LF, no comments |
//! | `xface` | 2.1 | 68 | 4 / 6 fields | integer (resampled) | optional FAP 19 fix for Xface's MNS-for-IRISD scaling bug |
//! | `greta` | 2.1 | 68 (Greta's reader takes them with the same values) | dropped (never multi-field) | resampled to 25 fps (Greta ignores the header) | |
//! | `greta69` | 2.1 | 69 (what Greta's own writer emits) | dropped | resampled to 25 fps | **breaks other readers**: Xface's crashes, VREng's takes the 69th token as the frame number |
//! | `visage` | 2.2 (the encoder warns otherwise) | 68 | 4 / 6 fields | as given | values clamped to the codec's default intra ranges |
//!
//! Which readers take each profile (reference `mpeg4-fap.md` §6.2), and what they do with
//! the rest:
//! - `safe`: Xface, Greta, VREng and the visage encoder, with identical values. Xface plays
//!   a masked-off FAP as 0 and copies between paired inner and outer lip FAPs when one of
//!   a pair is 0; Greta and VREng hold it; Greta plays at 25 fps whatever the header says.
//! - `xface`: Xface and the visage encoder. Greta and VREng read FAP 1/2 as one token each,
//!   so a frame with FAP 1/2 shifts every later value there.
//! - `greta`: every reader (it is `safe` at 25 fps).
//! - `greta69`: Greta only.
//! - `visage`: the visage encoder and Xface (which ignores the version); Greta and VREng as
//!   for `xface`.
//!
//! A non-integer frame rate is never rounded silently: the frames are resampled to the
//! nearest integer rate (Xface truncates the header's rate, VREng paces by it), and the
//! report says so. The recorder ([`super::FapRecorder`]) cannot resample a live stream and
//! refuses a non-integer rate instead. What masked-off FAPs are written as is the output's
//! [`crate::fap::masked::MaskedPolicy`], applied to the frames before they are written.

use std::io::Write as _;
use std::path::Path;

use fapstream_protocol::{FAP_COUNT, FapValues};

use super::{FapFile, FapFileFrame};
use crate::fap::fapu::FapuDistances;
use crate::fap::table::FAPS;

/// A target player's dialect.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Profile {
    /// The subset every known reader accepts (reference §6.1): Xface, Greta, VREng and the visage encoder read it with identical values (Greta at 25 fps whatever the header says).
    #[default]
    Safe,
    /// Xface (FBK), FAP 1/2 multi-field: read by Xface and the visage encoder; Greta and VREng read FAP 1/2 as one token each and shift every later value.
    Xface,
    /// Greta, read by every reader: 68 mask tokens, resampled to 25 fps, never FAP 1/2 (the safe subset at Greta's rate).
    Greta,
    /// Greta only: the 69 mask tokens of Greta's own writer, 25 fps, no FAP 1/2; breaks other readers (Xface's crashes, VREng's takes the 69th token as the frame number).
    #[value(name = "greta69")]
    Greta69,
    /// visage|SDK encoder input, version 2.2, values within the default coding ranges: read by the visage encoder and Xface; Greta and VREng as for xface.
    Visage,
}

impl Profile {
    /// The profile's name as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Safe => "safe",
            Profile::Xface => "xface",
            Profile::Greta => "greta",
            Profile::Greta69 => "greta69",
            Profile::Visage => "visage",
        }
    }

    /// The version token written.
    pub(crate) fn version(self) -> &'static str {
        match self {
            Profile::Visage => "2.2",
            _ => "2.1",
        }
    }

    /// Whether the profile is one of Greta's (25 fps, no FAP 1/2).
    pub fn is_greta(self) -> bool {
        matches!(self, Profile::Greta | Profile::Greta69)
    }

    /// Whether a frame rate of `fps` is written as it is (integer rates; any rate for
    /// `visage`; only 25 for Greta's profiles).
    pub fn takes_rate(self, fps: f64) -> bool {
        match self {
            _ if !(fps.is_finite() && fps > 0.0) => false,
            Profile::Greta | Profile::Greta69 => (fps - 25.0).abs() < 1e-9,
            Profile::Visage => true,
            _ => fps.fract() == 0.0,
        }
    }

    /// Whether FAP 1 and 2 are written.
    pub(crate) fn keeps_high_level(self) -> bool {
        matches!(self, Profile::Xface | Profile::Visage)
    }

    /// Mask tokens per mask line.
    pub(crate) fn mask_tokens(self) -> usize {
        match self {
            Profile::Greta69 => 69,
            _ => 68,
        }
    }
}

/// Writer settings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WriteOptions {
    /// The target dialect.
    pub profile: Profile,
    /// Xface only: the FAPU of the Xface model (its `.fdp` `<fapu>`); when given, FAP 19 is
    /// written as value × IRISD0 / MNS0 so that Xface's MNS scaling of FAP 19 shows the
    /// intended eyelid motion. The file then no longer reads back to the same value.
    pub xface_fapu: Option<FapuDistances>,
}

/// What the writer had to change to fit the profile.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct WriteReport {
    /// Frames written.
    pub frames: usize,
    /// One line per kind of change (empty when the frames were written as given).
    pub notes: Vec<String>,
}

/// Per-frame formatting shared by the writer and the recorder.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LineStyle {
    pub profile: Profile,
    /// Factor applied to FAP 19 (Xface fix), if any.
    pub fap19_factor: Option<f64>,
}

/// Counts of changes made while formatting.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Changes {
    pub dropped_high_level: usize,
    pub clamped: usize,
}

impl LineStyle {
    pub(crate) fn new(opts: &WriteOptions) -> LineStyle {
        let fap19_factor = match (opts.profile, opts.xface_fapu) {
            (Profile::Xface, Some(d)) if d.mns0 > 0.0 => Some(d.irisd0 / d.mns0),
            _ => None,
        };
        LineStyle {
            profile: opts.profile,
            fap19_factor,
        }
    }

    /// Appends the mask line and the value line of one frame.
    pub(crate) fn frame(&self, out: &mut Vec<u8>, number: u64, v: &FapValues, ch: &mut Changes) {
        let mut mask = v.mask;
        if !self.profile.keeps_high_level() && (mask.contains(1) || mask.contains(2)) {
            ch.dropped_high_level += 1;
            mask.set(1, false);
            mask.set(2, false);
        }
        for n in 1..=self.profile.mask_tokens() {
            if n > 1 {
                out.push(b' ');
            }
            out.push(if mask.contains(n) { b'1' } else { b'0' });
        }
        out.push(b'\n');
        let _ = write!(out, "{number}");
        if mask.contains(1) {
            let s = &v.viseme;
            let f = [s.select1.min(14), s.select2.min(14), s.blend.min(63)];
            if f != [s.select1, s.select2, s.blend] {
                ch.clamped += 1;
            }
            let _ = write!(out, " {} {} {} {}", f[0], f[1], f[2], u8::from(s.def));
        }
        if mask.contains(2) {
            let e = &v.expression;
            let f = [
                e.select1.min(6),
                e.intensity1.min(63),
                e.select2.min(6),
                e.intensity2.min(63),
            ];
            if f != [e.select1, e.intensity1, e.select2, e.intensity2] {
                ch.clamped += 1;
            }
            let bits = (u8::from(e.init_face), u8::from(e.def));
            let _ = write!(
                out,
                " {} {} {} {} {} {}",
                f[0], f[1], f[2], f[3], bits.0, bits.1
            );
        }
        for n in 3..=FAP_COUNT {
            if mask.contains(n) {
                let value = self.value(n, v.values[n - 1], ch);
                let _ = write!(out, " {value}");
            }
        }
        out.push(b'\n');
    }

    fn value(&self, n: usize, v: i32, ch: &mut Changes) -> i64 {
        let mut v = i64::from(v);
        if n == 19
            && let Some(f) = self.fap19_factor
        {
            v = (v as f64 * f).round() as i64;
        }
        if self.profile == Profile::Visage {
            let limit = visage_limit(n);
            if v.abs() > limit {
                ch.clamped += 1;
                v = v.clamp(-limit, limit);
            }
        }
        v
    }

    /// The header line (without line end) for `frames` frames.
    pub(crate) fn header(&self, name: &str, fps: f64, frames: u64) -> String {
        format!(
            "{} {} {} {frames}",
            self.profile.version(),
            safe_name(name),
            fmt_fps(self.fps(fps))
        )
    }

    /// The frame rate the profile writes (a non-integer rate: the nearest integer one, to
    /// which the writer resamples).
    pub(crate) fn fps(&self, fps: f64) -> f64 {
        match self.profile {
            Profile::Greta | Profile::Greta69 => 25.0,
            Profile::Visage if fps.is_finite() && fps > 0.0 => fps,
            _ if fps.is_finite() && fps > 0.0 => fps.round().max(1.0),
            _ => 25.0,
        }
    }
}

/// The largest magnitude the visage codec codes by default for FAP `n`: the intra range
/// rounded up to a multiple of 60, times the quantiser step.
pub fn visage_limit(n: usize) -> i64 {
    let info = &FAPS[n - 1];
    let range = i64::from(info.i_range.div_ceil(60) * 60);
    range * i64::from(info.quant_step)
}

/// The name as one token: whitespace becomes `_`, an empty name becomes `fapstream`.
pub(crate) fn safe_name(name: &str) -> String {
    let s: String = name
        .trim()
        .chars()
        .map(|c| if c.is_whitespace() { '_' } else { c })
        .collect();
    if s.is_empty() {
        "fapstream".to_string()
    } else {
        s
    }
}

fn fmt_fps(fps: f64) -> String {
    if fps.fract() == 0.0 && fps.abs() < 1e15 {
        format!("{}", fps as i64)
    } else {
        format!("{fps}")
    }
}

/// Linear resampling of a frame sequence from `from` to `to` fps. Values interpolate when
/// the two neighbouring frames have the same mask; otherwise the nearer frame is taken.
pub fn resample(frames: &[FapValues], from: f64, to: f64) -> Vec<FapValues> {
    if frames.is_empty() || !(from > 0.0 && to > 0.0) || (from - to).abs() < 1e-9 {
        return frames.to_vec();
    }
    // From the first sample to the last, both ends included.
    let duration = (frames.len() - 1) as f64 / from;
    let n = (duration * to + 1e-9).floor() as usize + 1;
    (0..n)
        .map(|k| {
            let pos = k as f64 / to * from;
            let i = (pos.floor() as usize).min(frames.len() - 1);
            let j = (i + 1).min(frames.len() - 1);
            let t = pos - i as f64;
            let (a, b) = (&frames[i], &frames[j]);
            if a.mask != b.mask || t < 1e-9 {
                return if t <= 0.5 { *a } else { *b };
            }
            let mut out = if t <= 0.5 { *a } else { *b };
            for m in a.mask.iter().filter(|&m| m >= 3) {
                let (x, y) = (f64::from(a.values[m - 1]), f64::from(b.values[m - 1]));
                out.values[m - 1] = (x + (y - x) * t).round() as i32;
            }
            out
        })
        .collect()
}

/// Formats `file` for `opts.profile`; the report says what had to change.
pub fn write_fap(file: &FapFile, opts: &WriteOptions) -> (Vec<u8>, WriteReport) {
    let style = LineStyle::new(opts);
    let mut notes = Vec::new();
    let fps_in = file.header.fps;
    let fps_out = style.fps(fps_in);
    let values: Vec<FapValues> = file.values().copied().collect();
    let frames = if opts.profile.is_greta() && (fps_in - 25.0).abs() > 1e-9 {
        let r = resample(&values, fps_in, 25.0);
        notes.push(format!(
            "resampled {} frames at {fps_in} fps to {} frames at 25 fps (Greta plays every file at 25 fps)",
            values.len(),
            r.len()
        ));
        r
    } else if fps_in.is_finite() && fps_in > 0.0 && (fps_out - fps_in).abs() > 1e-9 {
        let r = resample(&values, fps_in, fps_out);
        notes.push(format!(
            "resampled {} frames at {fps_in} fps to {} frames at {fps_out} fps (the profile writes an integer rate; Xface truncates the header's rate)",
            values.len(),
            r.len()
        ));
        r
    } else {
        if fps_out != fps_in {
            notes.push(format!("frame rate {fps_in} written as {fps_out}"));
        }
        values
    };
    let name = safe_name(&file.header.name);
    if name != file.header.name {
        notes.push(format!("name {:?} written as {name:?}", file.header.name));
    }
    let renumbered = file
        .frames
        .iter()
        .enumerate()
        .any(|(i, f): (usize, &FapFileFrame)| f.number != i as i64);
    if renumbered {
        notes.push("frames renumbered 0, 1, 2, ...".to_string());
    }
    let mut out = style
        .header(&file.header.name, fps_in, frames.len() as u64)
        .into_bytes();
    out.push(b'\n');
    out.reserve(frames.len() * 400);
    let mut ch = Changes::default();
    for (i, f) in frames.iter().enumerate() {
        style.frame(&mut out, i as u64, f, &mut ch);
    }
    if ch.dropped_high_level > 0 {
        notes.push(format!(
            "FAP 1/2 dropped from {} frames (profile {} does not carry them; use xface or visage)",
            ch.dropped_high_level,
            opts.profile.name()
        ));
    }
    if ch.clamped > 0 {
        notes.push(format!("{} values clamped to their range", ch.clamped));
    }
    if style.fap19_factor.is_some() {
        notes.push("FAP 19 rescaled by IRISD0/MNS0 for Xface".to_string());
    }
    let report = WriteReport {
        frames: frames.len(),
        notes,
    };
    (out, report)
}

/// Writes `file` to `path` for `opts.profile`.
pub fn write_fap_file(
    path: &Path,
    file: &FapFile,
    opts: &WriteOptions,
) -> std::io::Result<WriteReport> {
    let (bytes, report) = write_fap(file, opts);
    std::fs::write(path, bytes)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    Ok(report)
}
