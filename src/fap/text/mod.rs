//! ASCII `.fap` files (MPEG-4 FAP text streams): a tolerant reader, a strict checker, a
//! writer with player profiles and a crash-safe recorder.
//!
//! The format (reference §6.1): a header `<version> <name> <fps> <frames>`, then per frame a
//! mask line of 68 tokens 0/1 (FAP 1..68) and a value line: the frame number, then the
//! values of the masked FAPs in increasing FAP number (FAP 1 as 4 fields, FAP 2 as 6, the
//! others one integer each, in FAPU).

mod deviation;
mod error;
mod lex;
mod read;
mod record;
mod write;

use fapstream_protocol::FapValues;

pub use deviation::{Deviation, Located, Warning, fold as fold_deviations};
pub use read::{FapReadError, ReadOutcome, read_fap, read_fap_file, read_fap_strict};
pub use record::{COUNT_WIDTH, FapRecorder};
pub use write::{
    Profile, WriteOptions, WriteReport, resample, visage_limit, write_fap, write_fap_file,
};

/// The header line of a `.fap` file.
#[derive(Clone, Debug, PartialEq)]
pub struct FapHeader {
    /// The version token as written (`2.1`, `2.0`, `2.2`).
    pub version: String,
    /// The name field (may contain spaces in Greta files; empty when absent).
    pub name: String,
    /// Frames per second.
    pub fps: f64,
    /// The frame count the header declares, if it has a readable one (it can be wrong).
    pub declared_frames: Option<u64>,
}

impl Default for FapHeader {
    fn default() -> Self {
        FapHeader {
            version: "2.1".to_string(),
            name: String::new(),
            fps: 25.0,
            declared_frames: None,
        }
    }
}

/// One frame: its number in the file and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct FapFileFrame {
    /// The frame number written in the file (0-based in most files; some count from 1).
    pub number: i64,
    /// Mask, FAP 1 and 2, and the low-level values.
    pub values: FapValues,
}

/// A whole `.fap` file in memory.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FapFile {
    /// The header.
    pub header: FapHeader,
    /// The complete frames, in file order.
    pub frames: Vec<FapFileFrame>,
}

impl FapFile {
    /// A file named `name` at `fps` with the given frames numbered 0, 1, 2, ...
    pub fn from_values(
        name: &str,
        fps: f64,
        frames: impl IntoIterator<Item = FapValues>,
    ) -> FapFile {
        let frames: Vec<FapFileFrame> = frames
            .into_iter()
            .enumerate()
            .map(|(i, values)| FapFileFrame {
                number: i as i64,
                values,
            })
            .collect();
        FapFile {
            header: FapHeader {
                version: "2.1".to_string(),
                name: name.to_string(),
                fps,
                declared_frames: Some(frames.len() as u64),
            },
            frames,
        }
    }

    /// The frame values without their numbers.
    pub fn values(&self) -> impl Iterator<Item = &FapValues> + '_ {
        self.frames.iter().map(|f| &f.values)
    }

    /// The frames with masked-off FAPs holding their last sent value (what Greta and the
    /// visage decoder do); the mask of each output frame is the union of all masks so far.
    /// Xface instead treats a masked-off FAP as 0, which is what the plain frames mean when
    /// their values are read as-is.
    pub fn held(&self) -> Vec<FapValues> {
        let mut state = FapValues::default();
        self.values()
            .map(|v| {
                state.hold(v);
                state
            })
            .collect()
    }
}
