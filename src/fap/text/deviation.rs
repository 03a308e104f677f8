//! What a `.fap` file can do differently from the safe subset (reference §6.1), and where.

use std::fmt;

/// One way a `.fap` file departs from the safe subset of the format. The tolerant reader
/// reports these as warnings; strict mode rejects the file with all of them.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Deviation {
    /// Version other than 2.1 (2.0 and 2.2 are known dialects).
    Version(String),
    /// A version that is none of 2.0, 2.1, 2.2.
    UnknownVersion(String),
    /// The header's name field contains spaces (Greta's writer does this).
    NameWithSpaces(String),
    /// The header has no name field.
    NoName,
    /// The frame rate is not an integer (Xface truncates it).
    FractionalFps(String),
    /// The frame rate is missing, zero, negative or not a number; 25 is assumed.
    BadFps(String),
    /// The frame count field is missing or not a number.
    BadFrameCount(String),
    /// The header's frame count differs from the frames found (a killed recording, or a
    /// hand-edited file).
    FrameCountMismatch {
        /// What the header says.
        declared: u64,
        /// Complete frames found.
        found: u64,
    },
    /// The file starts without a header line (a bare mask/value stream, as Greta sends).
    NoHeader,
    /// A `#` comment line (Xface and Greta do not skip these between frames).
    Comment,
    /// An empty or whitespace-only line (breaks Greta's line pairing).
    BlankLine,
    /// Carriage-return line end (CRLF).
    CrLf,
    /// Tab characters used as separators.
    Tab,
    /// The last line has no line end: the file may have been cut there.
    NoFinalNewline,
    /// A mask line with 69 tokens (Greta's writer); the 69th slot is ignored.
    MaskTokens69,
    /// A mask line followed by the value tokens on the same line (VRENG's transport).
    JoinedMaskAndValues,
    /// A mask token that is not 0 or 1 where a mask line was expected; the line is skipped.
    NotAMaskLine(String),
    /// A mask line with a number of tokens other than 68 or 69; the line is skipped.
    MaskTokenCount(usize),
    /// A value line whose token count does not fit its mask; the frame is skipped.
    ValueCount {
        /// Tokens found, frame number included.
        found: usize,
        /// Tokens the mask asks for (multi-field FAP 1 and 2), frame number included.
        expected: usize,
    },
    /// Two mask lines in a row: the first one's values are missing.
    MissingValueLine,
    /// The file ends inside a frame; the incomplete frame is dropped.
    TruncatedFrame,
    /// A value that is not a number; the frame is skipped.
    BadNumber(String),
    /// A decimal value, rounded to the nearest integer (Greta aborts on these).
    DecimalValue(String),
    /// A value outside the field's range, clamped.
    OutOfRange(String),
    /// FAP 1 or FAP 2 given as one token (the Greta/VRENG dialect) instead of 4 or 6 fields.
    SingleTokenHighLevel,
    /// FAP 1 or FAP 2 is set (Greta cannot read them).
    HighLevelFaps,
    /// The first frame is numbered 1, not 0.
    FramesFromOne,
    /// A frame number that does not follow the previous one.
    FrameNumberGap {
        /// The number that was expected.
        expected: i64,
        /// The number found.
        found: i64,
    },
    /// A frame number at or above the header's frame count (crashes Xface).
    FrameNumberBeyondCount(i64),
}

impl fmt::Display for Deviation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Deviation::*;
        match self {
            Version(v) => write!(f, "version {v} (the safe subset writes 2.1)"),
            UnknownVersion(v) => write!(f, "unknown version {v:?} (known: 2.0, 2.1, 2.2)"),
            NameWithSpaces(n) => write!(f, "header name {n:?} contains spaces"),
            NoName => write!(f, "header has no name field"),
            FractionalFps(v) => write!(f, "frame rate {v} is not an integer"),
            BadFps(v) => write!(f, "frame rate {v:?} is not a positive number; 25 assumed"),
            BadFrameCount(v) => write!(f, "frame count {v:?} is not a number"),
            FrameCountMismatch { declared, found } => write!(
                f,
                "header declares {declared} frames, the file holds {found} complete frames"
            ),
            NoHeader => write!(f, "no header line; version 2.1 and 25 fps assumed"),
            Comment => write!(f, "comment line"),
            BlankLine => write!(f, "blank line"),
            CrLf => write!(f, "CRLF line end"),
            Tab => write!(f, "tab used as separator"),
            NoFinalNewline => write!(f, "last line has no line end (file may be cut)"),
            MaskTokens69 => write!(f, "mask line has 69 tokens (the 69th is ignored)"),
            JoinedMaskAndValues => write!(f, "mask and values on one line"),
            NotAMaskLine(t) => write!(f, "expected a mask line, found token {t:?}; line skipped"),
            MaskTokenCount(n) => write!(f, "mask line has {n} tokens (68 expected); skipped"),
            ValueCount { found, expected } => write!(
                f,
                "value line has {found} tokens, its mask asks for {expected}; frame skipped"
            ),
            MissingValueLine => write!(f, "mask line without a value line; previous mask dropped"),
            TruncatedFrame => write!(f, "file ends inside a frame; incomplete frame dropped"),
            BadNumber(t) => write!(f, "{t:?} is not a number; frame skipped"),
            DecimalValue(t) => write!(f, "decimal value {t} rounded to an integer"),
            OutOfRange(t) => write!(f, "value {t} out of range; clamped"),
            SingleTokenHighLevel => write!(f, "FAP 1/2 given as a single token each"),
            HighLevelFaps => write!(f, "FAP 1 or 2 set (Greta cannot read them)"),
            FramesFromOne => write!(f, "frame numbers start at 1"),
            FrameNumberGap { expected, found } => {
                write!(f, "frame number {found} where {expected} was expected")
            }
            FrameNumberBeyondCount(n) => {
                write!(f, "frame number {n} is not below the header's frame count")
            }
        }
    }
}

impl Deviation {
    /// A short stable name for grouping (`"crlf"`, `"comment"`, ...).
    pub fn code(&self) -> &'static str {
        use Deviation::*;
        match self {
            Version(_) => "version",
            UnknownVersion(_) => "unknown_version",
            NameWithSpaces(_) => "name_with_spaces",
            NoName => "no_name",
            FractionalFps(_) => "fractional_fps",
            BadFps(_) => "bad_fps",
            BadFrameCount(_) => "bad_frame_count",
            FrameCountMismatch { .. } => "frame_count_mismatch",
            NoHeader => "no_header",
            Comment => "comment",
            BlankLine => "blank_line",
            CrLf => "crlf",
            Tab => "tab",
            NoFinalNewline => "no_final_newline",
            MaskTokens69 => "mask_69_tokens",
            JoinedMaskAndValues => "joined_mask_values",
            NotAMaskLine(_) => "not_a_mask_line",
            MaskTokenCount(_) => "mask_token_count",
            ValueCount { .. } => "value_count",
            MissingValueLine => "missing_value_line",
            TruncatedFrame => "truncated_frame",
            BadNumber(_) => "bad_number",
            DecimalValue(_) => "decimal_value",
            OutOfRange(_) => "out_of_range",
            SingleTokenHighLevel => "single_token_high_level",
            HighLevelFaps => "high_level_faps",
            FramesFromOne => "frames_from_one",
            FrameNumberGap { .. } => "frame_number_gap",
            FrameNumberBeyondCount(_) => "frame_number_beyond_count",
        }
    }
}

/// A deviation at a place in the file (1-based line and byte column).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Located {
    /// Line number, from 1.
    pub line: usize,
    /// Byte column, from 1.
    pub column: usize,
    /// What deviates.
    pub deviation: Deviation,
}

impl fmt::Display for Located {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "line {}, column {}: {}",
            self.line, self.column, self.deviation
        )
    }
}

/// A tolerated deviation as the tolerant reader reports it: the first place it occurred and
/// how many times it occurred in total (repeated kinds are folded into one warning).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning {
    /// The first occurrence.
    pub first: Located,
    /// Number of occurrences of this kind in the file.
    pub occurrences: usize,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.first)?;
        if self.occurrences > 1 {
            write!(f, " ({} times)", self.occurrences)?;
        }
        Ok(())
    }
}

/// Folds located deviations into warnings, one per kind code, in order of first occurrence.
pub fn fold(deviations: &[Located]) -> Vec<Warning> {
    let mut out: Vec<Warning> = Vec::new();
    for d in deviations {
        match out
            .iter_mut()
            .find(|w| w.first.deviation.code() == d.deviation.code())
        {
            Some(w) => w.occurrences += 1,
            None => out.push(Warning {
                first: d.clone(),
                occurrences: 1,
            }),
        }
    }
    out
}
