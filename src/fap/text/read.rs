//! The tolerant `.fap` reader and its strict mode.
//!
//! Tolerant: accepts every dialect of reference §6 (versions 2.0/2.1/2.2, names with
//! spaces, 68 or 69 mask tokens, mask and values joined on one line, frame numbers from 0
//! or 1, tabs, CRLF, decimal values, comment and blank lines anywhere, FAP 1/2 as multi-field
//! or single tokens, wrong or placeholder frame counts) and recovers every complete frame of
//! a cut file; each tolerated deviation is reported as a [`Warning`] with its first line and
//! column. Only input whose first line is neither a header nor a mask line is rejected.
//!
//! Strict ([`read_fap_strict`]): the same parse, but any deviation from the safe subset
//! (reference §6.1) fails, listing the line and column of every one.

use std::path::Path;

use fapstream_protocol::{FAP_COUNT, FapMask, FapValues};

use super::deviation::{Deviation, Located, Warning};
pub use super::error::FapReadError;
use super::lex::{Num, Tok, mask_bit, parse_num, tokenize};
use super::{FapFile, FapFileFrame, FapHeader};

/// What the tolerant reader returns: the frames and what it had to tolerate.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadOutcome {
    /// The header and every complete frame.
    pub file: FapFile,
    /// Tolerated deviations, one per kind, with the first place and the count.
    pub warnings: Vec<Warning>,
}

impl ReadOutcome {
    /// The stable code of each kind of deviation tolerated, in the order first met.
    pub fn warning_codes(&self) -> Vec<&'static str> {
        self.warnings
            .iter()
            .map(|w| w.first.deviation.code())
            .collect()
    }
}

/// Most deviations strict mode lists before it only counts the rest.
const STRICT_LIST_CAP: usize = 10_000;

/// Reads `.fap` text tolerantly.
pub fn read_fap(text: &[u8]) -> Result<ReadOutcome, FapReadError> {
    let mut p = Parser::new(Sink::Fold(Vec::new()));
    p.run(text)?;
    let warnings = match p.sink {
        Sink::Fold(w) => w,
        Sink::All(..) => Vec::new(),
    };
    Ok(ReadOutcome {
        file: FapFile {
            header: p.header.unwrap_or_default(),
            frames: p.frames,
        },
        warnings,
    })
}

/// Reads `.fap` text in strict mode: any deviation from the safe subset is an error that
/// lists the line and column of every deviation.
pub fn read_fap_strict(text: &[u8]) -> Result<FapFile, FapReadError> {
    let mut p = Parser::new(Sink::All(Vec::new(), 0));
    p.run(text)?;
    match p.sink {
        Sink::All(d, more) if !d.is_empty() => Err(FapReadError::Strict {
            path: None,
            deviations: d,
            more,
        }),
        _ => Ok(FapFile {
            header: p.header.unwrap_or_default(),
            frames: p.frames,
        }),
    }
}

/// Reads a `.fap` file tolerantly; errors name the file.
pub fn read_fap_file(path: &Path) -> Result<ReadOutcome, FapReadError> {
    let bytes = std::fs::read(path).map_err(|source| FapReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_fap(&bytes).map_err(|e| e.with_path(path))
}

/// Where deviations go: folded per kind (tolerant) or all listed (strict).
enum Sink {
    Fold(Vec<Warning>),
    All(Vec<Located>, usize),
}

impl Sink {
    fn push(&mut self, line: usize, column: usize, deviation: Deviation) {
        match self {
            Sink::Fold(w) => {
                let code = deviation.code();
                if let Some(x) = w.iter_mut().find(|x| x.first.deviation.code() == code) {
                    x.occurrences += 1;
                } else {
                    w.push(Warning {
                        first: Located {
                            line,
                            column,
                            deviation,
                        },
                        occurrences: 1,
                    });
                }
            }
            Sink::All(d, more) => {
                if d.len() < STRICT_LIST_CAP {
                    d.push(Located {
                        line,
                        column,
                        deviation,
                    });
                } else {
                    *more += 1;
                }
            }
        }
    }
}

/// A mask as read from a mask line.
#[derive(Clone, Copy)]
struct LineMask {
    mask: FapMask,
    /// Greta's 69th slot was set: one extra value to skip at the end.
    extra: bool,
}

impl LineMask {
    /// Value-line token counts: (multi-field FAP 1/2, single-token FAP 1/2).
    fn expected(&self) -> (usize, usize) {
        let low = (self.mask.bits() & !0b11).count_ones() as usize;
        let (h1, h2) = (
            usize::from(self.mask.contains(1)),
            usize::from(self.mask.contains(2)),
        );
        let e = usize::from(self.extra);
        (1 + 4 * h1 + 6 * h2 + low + e, 1 + h1 + h2 + low + e)
    }
}

enum State {
    Header,
    Mask,
    Values { mask: LineMask },
}

struct Parser {
    sink: Sink,
    header: Option<FapHeader>,
    count_pos: (usize, usize),
    frames: Vec<FapFileFrame>,
    state: State,
    toks: Vec<Tok>,
    nums: Vec<(i64, usize)>,
}

/// One line with its context.
struct Line<'a> {
    bytes: &'a [u8],
    no: usize,
    /// The line has no line end (last line of the input).
    unterminated: bool,
}

impl Parser {
    fn new(sink: Sink) -> Self {
        Parser {
            sink,
            header: None,
            count_pos: (1, 1),
            frames: Vec::new(),
            state: State::Header,
            toks: Vec::with_capacity(80),
            nums: Vec::with_capacity(80),
        }
    }

    fn dev(&mut self, line: usize, column: usize, d: Deviation) {
        self.sink.push(line, column, d);
    }

    fn run(&mut self, text: &[u8]) -> Result<(), FapReadError> {
        let mut rest = text;
        let mut no = 0;
        while !rest.is_empty() {
            no += 1;
            let (mut bytes, unterminated) = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => {
                    let l = &rest[..i];
                    rest = &rest[i + 1..];
                    (l, false)
                }
                None => {
                    let l = rest;
                    rest = &[];
                    (l, true)
                }
            };
            if let Some(stripped) = bytes.strip_suffix(b"\r") {
                if !unterminated {
                    self.dev(no, stripped.len() + 1, Deviation::CrLf);
                }
                bytes = stripped;
            }
            self.line(&Line {
                bytes,
                no,
                unterminated,
            })?;
        }
        if let State::Values { .. } = self.state {
            self.dev(no.max(1), 1, Deviation::TruncatedFrame);
        }
        if text.is_empty() {
            return Err(FapReadError::NotFap {
                path: None,
                line: 1,
                column: 1,
                reason: "the input is empty".to_string(),
            });
        }
        if let Some(declared) = self.header.as_ref().and_then(|h| h.declared_frames) {
            let found = self.frames.len() as u64;
            if declared != found {
                let (l, c) = self.count_pos;
                self.dev(l, c, Deviation::FrameCountMismatch { declared, found });
            }
        }
        Ok(())
    }

    fn line(&mut self, line: &Line<'_>) -> Result<(), FapReadError> {
        let first = line.bytes.iter().position(|b| !b.is_ascii_whitespace());
        let Some(first) = first else {
            self.dev(line.no, 1, Deviation::BlankLine);
            return Ok(());
        };
        if line.bytes[first] == b'#' {
            self.dev(line.no, first + 1, Deviation::Comment);
            return Ok(());
        }
        let mut toks = std::mem::take(&mut self.toks);
        if let Some(col) = tokenize(line.bytes, &mut toks) {
            self.dev(line.no, col, Deviation::Tab);
        }
        // Separators `is_ascii_whitespace` does not know (vertical tab) leave no tokens.
        let r = if toks.is_empty() {
            self.dev(line.no, 1, Deviation::BlankLine);
            Ok(())
        } else {
            self.content_line(line, &toks)
        };
        self.toks = toks;
        r
    }

    fn content_line(&mut self, line: &Line<'_>, toks: &[Tok]) -> Result<(), FapReadError> {
        match std::mem::replace(&mut self.state, State::Mask) {
            State::Header => {
                if self.header_line(line, toks)? {
                    return Ok(());
                }
                self.dev(line.no, 1, Deviation::NoHeader);
                self.header = Some(FapHeader::default());
                self.mask_line(line, toks);
            }
            State::Mask => self.mask_line(line, toks),
            State::Values { mask } => self.value_line(line, toks, mask),
        }
        Ok(())
    }

    /// Parses the header; Ok(false) when the line is a mask line instead (no header).
    /// Long (about 100 lines): the header's fields in order, each with its own tolerated
    /// deviation.
    fn header_line(&mut self, line: &Line<'_>, t: &[Tok]) -> Result<bool, FapReadError> {
        let b = line.bytes;
        let no = line.no;
        if t.len() >= 68 && t[..68].iter().all(|x| mask_bit(x.text(b)).is_some()) {
            return Ok(false);
        }
        let v = t[0].text(b);
        let version = String::from_utf8_lossy(v).into_owned();
        let vnum = std::str::from_utf8(v)
            .ok()
            .and_then(|s| s.parse::<f64>().ok());
        let Some(vnum) = vnum.filter(|x| x.is_finite()) else {
            return Err(FapReadError::NotFap {
                path: None,
                line: no,
                column: t[0].column(),
                reason: format!(
                    "first line starts with {version:?}, not a version number \
                     (expected `<version> <name> <fps> <frames>`)"
                ),
            });
        };
        let known = [2.0, 2.1, 2.2].iter().any(|k| (vnum - k).abs() < 1e-9);
        if !known {
            self.dev(no, 1, Deviation::UnknownVersion(version.clone()));
        } else if version != "2.1" {
            self.dev(no, 1, Deviation::Version(version.clone()));
        }
        let numeric = |x: &Tok| parse_num(x.text(b)).is_some();
        // Split into name / fps / count by how many tokens there are.
        let (name, fps_tok, count_tok) = match t.len() {
            1 => (None, None, None),
            2 if numeric(&t[1]) => (None, Some(t[1]), None),
            2 => (Some((t[1], t[1])), None, None),
            3 if numeric(&t[1]) => (None, Some(t[1]), Some(t[2])),
            3 => (Some((t[1], t[1])), Some(t[2]), None),
            n => (Some((t[1], t[n - 3])), Some(t[n - 2]), Some(t[n - 1])),
        };
        let name = match name {
            Some((a, z)) => {
                let s = String::from_utf8_lossy(&b[a.start as usize..z.end as usize]).into_owned();
                if a.start != z.start {
                    self.dev(no, a.column(), Deviation::NameWithSpaces(s.clone()));
                }
                s
            }
            None => {
                self.dev(no, v.len() + 1, Deviation::NoName);
                String::new()
            }
        };
        let fps = match fps_tok {
            Some(x) => {
                let s = String::from_utf8_lossy(x.text(b)).into_owned();
                match s.parse::<f64>() {
                    Ok(f) if f.is_finite() && f > 0.0 => {
                        if f.fract() != 0.0 {
                            self.dev(no, x.column(), Deviation::FractionalFps(s));
                        }
                        f
                    }
                    _ => {
                        self.dev(no, x.column(), Deviation::BadFps(s));
                        25.0
                    }
                }
            }
            None => {
                self.dev(no, b.len() + 1, Deviation::BadFps(String::new()));
                25.0
            }
        };
        let declared_frames = match count_tok {
            Some(x) => {
                self.count_pos = (no, x.column());
                let s = String::from_utf8_lossy(x.text(b)).into_owned();
                match s.parse::<u64>() {
                    Ok(n) => Some(n),
                    Err(_) => {
                        self.dev(no, x.column(), Deviation::BadFrameCount(s));
                        None
                    }
                }
            }
            None => {
                self.dev(no, b.len() + 1, Deviation::BadFrameCount(String::new()));
                None
            }
        };
        if line.unterminated {
            self.dev(no, b.len() + 1, Deviation::NoFinalNewline);
        }
        self.header = Some(FapHeader {
            version,
            name,
            fps,
            declared_frames,
        });
        self.state = State::Mask;
        Ok(true)
    }

    /// Reads `n` mask tokens; `None` if any is not 0/1.
    fn read_mask(b: &[u8], t: &[Tok]) -> Option<LineMask> {
        let mut bits: u128 = 0;
        for (i, x) in t.iter().enumerate() {
            if mask_bit(x.text(b))? {
                bits |= 1 << i;
            }
        }
        let extra = t.len() > FAP_COUNT && bits & (1 << FAP_COUNT) != 0;
        let mask = FapMask::from_bits(bits & FapMask::all().bits())?;
        Some(LineMask { mask, extra })
    }

    fn mask_line(&mut self, line: &Line<'_>, t: &[Tok]) {
        let b = line.bytes;
        let no = line.no;
        let bits69 = t.len() == 69 && mask_bit(t[68].text(b)).is_some();
        if let Some(bad) = t.iter().take(68).find(|x| mask_bit(x.text(b)).is_none()) {
            if line.unterminated {
                self.dev(no, bad.column(), Deviation::TruncatedFrame);
            } else {
                let s = String::from_utf8_lossy(bad.text(b)).into_owned();
                self.dev(no, bad.column(), Deviation::NotAMaskLine(s));
            }
            return;
        }
        match t.len() {
            68 | 69 if t.len() == 68 || bits69 => {
                let Some(mask) = Self::read_mask(b, t) else {
                    return;
                };
                if t.len() == 69 {
                    self.dev(no, t[68].column(), Deviation::MaskTokens69);
                }
                self.check_high_level(no, t, mask.mask);
                if line.unterminated {
                    self.dev(no, 1, Deviation::TruncatedFrame);
                    return;
                }
                self.state = State::Values { mask };
            }
            n if n < 68 => {
                let d = if line.unterminated {
                    Deviation::TruncatedFrame
                } else {
                    Deviation::MaskTokenCount(n)
                };
                self.dev(no, 1, d);
            }
            n => {
                // Mask and values on one line: try 68 mask tokens, then 69.
                for width in [68, 69] {
                    let Some(mask) = Self::read_mask(b, &t[..width]) else {
                        continue;
                    };
                    let (full, single) = mask.expected();
                    if n - width == full || n - width == single {
                        self.dev(no, t[width].column(), Deviation::JoinedMaskAndValues);
                        if width == 69 {
                            self.dev(no, t[68].column(), Deviation::MaskTokens69);
                        }
                        self.check_high_level(no, t, mask.mask);
                        self.value_line(line, &t[width..], mask);
                        return;
                    }
                }
                let d = if line.unterminated {
                    Deviation::TruncatedFrame
                } else {
                    Deviation::MaskTokenCount(n)
                };
                self.dev(no, 1, d);
            }
        }
    }

    fn check_high_level(&mut self, no: usize, t: &[Tok], mask: FapMask) {
        if mask.contains(1) || mask.contains(2) {
            let col = if mask.contains(1) { t[0] } else { t[1] }.column();
            self.dev(no, col, Deviation::HighLevelFaps);
        }
    }

    fn value_line(&mut self, line: &Line<'_>, t: &[Tok], mask: LineMask) {
        let b = line.bytes;
        let no = line.no;
        let (full, single) = mask.expected();
        let n = t.len();
        if n != full && n != single {
            if line.unterminated && n < full.max(single) {
                self.dev(no, 1, Deviation::TruncatedFrame);
                return;
            }
            let is_mask = (n == 68 || n == 69) && t.iter().all(|x| mask_bit(x.text(b)).is_some());
            if is_mask {
                self.dev(no, 1, Deviation::MissingValueLine);
                self.mask_line(line, t);
            } else {
                let expected = full;
                self.dev(no, 1, Deviation::ValueCount { found: n, expected });
            }
            return;
        }
        let multi = n == full;
        let mut nums = std::mem::take(&mut self.nums);
        nums.clear();
        for x in t {
            match parse_num(x.text(b)) {
                Some(num) => {
                    if let Num::Decimal(_) = num {
                        let s = String::from_utf8_lossy(x.text(b)).into_owned();
                        self.dev(no, x.column(), Deviation::DecimalValue(s));
                    }
                    nums.push((num.value(), x.column()));
                }
                None => {
                    let d = if line.unterminated {
                        Deviation::TruncatedFrame
                    } else {
                        Deviation::BadNumber(String::from_utf8_lossy(x.text(b)).into_owned())
                    };
                    self.dev(no, x.column(), d);
                    self.nums = nums;
                    return;
                }
            }
        }
        if !multi && (mask.mask.contains(1) || mask.mask.contains(2)) {
            self.dev(no, t[1].column(), Deviation::SingleTokenHighLevel);
        }
        if line.unterminated {
            self.dev(no, b.len() + 1, Deviation::NoFinalNewline);
        }
        let values = self.build_frame(no, &nums[1..], mask.mask, multi);
        let number = nums[0].0;
        self.check_number(no, nums[0].1, number);
        self.frames.push(FapFileFrame { number, values });
        self.nums = nums;
    }

    /// Clamps `v` to `lo..=hi`, reporting a clamp.
    fn clamp(&mut self, no: usize, (v, col): (i64, usize), lo: i64, hi: i64) -> i64 {
        if v < lo || v > hi {
            self.dev(no, col, Deviation::OutOfRange(v.to_string()));
        }
        v.clamp(lo, hi)
    }

    fn small(&mut self, no: usize, v: (i64, usize), hi: u8) -> u8 {
        self.clamp(no, v, 0, i64::from(hi)) as u8
    }

    fn build_frame(
        &mut self,
        no: usize,
        nums: &[(i64, usize)],
        mask: FapMask,
        multi: bool,
    ) -> FapValues {
        let mut out = FapValues {
            mask,
            ..FapValues::default()
        };
        let mut it = nums.iter().copied();
        let mut next = || it.next().unwrap_or((0, 1));
        if mask.contains(1) {
            let v = &mut out.viseme;
            if multi {
                let f = [next(), next(), next(), next()];
                v.select1 = self.small(no, f[0], 14);
                v.select2 = self.small(no, f[1], 14);
                v.blend = self.small(no, f[2], 63);
                v.def = self.small(no, f[3], 1) == 1;
            } else {
                v.select1 = self.small(no, next(), 14);
                v.blend = 63;
            }
        }
        if mask.contains(2) {
            let e = &mut out.expression;
            if multi {
                let f = [next(), next(), next(), next(), next(), next()];
                e.select1 = self.small(no, f[0], 6);
                e.intensity1 = self.small(no, f[1], 63);
                e.select2 = self.small(no, f[2], 6);
                e.intensity2 = self.small(no, f[3], 63);
                e.init_face = self.small(no, f[4], 1) == 1;
                e.def = self.small(no, f[5], 1) == 1;
            } else {
                e.select1 = self.small(no, next(), 6);
                e.intensity1 = 63;
            }
        }
        for fap in 3..=FAP_COUNT {
            if mask.contains(fap) {
                let v = next();
                out.values[fap - 1] =
                    self.clamp(no, v, i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
            }
        }
        out
    }

    fn check_number(&mut self, no: usize, col: usize, number: i64) {
        let expected = match self.frames.last() {
            Some(prev) => Some(prev.number.saturating_add(1)),
            None if number == 1 => {
                self.dev(no, col, Deviation::FramesFromOne);
                None
            }
            None => Some(0),
        };
        if let Some(expected) = expected.filter(|&e| e != number) {
            self.dev(
                no,
                col,
                Deviation::FrameNumberGap {
                    expected,
                    found: number,
                },
            );
        }
        let declared = self.header.as_ref().and_then(|h| h.declared_frames);
        if let Some(d) = declared
            && (number < 0 || number as u64 >= d)
        {
            self.dev(no, col, Deviation::FrameNumberBeyondCount(number));
        }
    }
}
