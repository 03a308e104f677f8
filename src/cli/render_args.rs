//! `fapstream render`'s arguments.

use std::path::PathBuf;

/// Which views to draw.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewArg {
    /// From the front.
    Front,
    /// Turned 35 degrees, showing the face's left side.
    ThreeQuarter,
    /// Both, one block of rows each.
    Both,
}

/// Arguments of `fapstream render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Dataset directory to draw from.
    #[arg(long, conflicts_with_all = ["mesh", "builtin"])]
    pub data: Option<PathBuf>,
    /// A single OBJ mesh to draw.
    #[arg(long, conflicts_with = "builtin")]
    pub mesh: Option<PathBuf>,
    /// Draw the built-in face (a dataset made with the default options).
    #[arg(long)]
    pub builtin: bool,
    /// Person to draw (default: every person).
    #[arg(long)]
    pub person: Option<String>,
    /// Expression to draw. Without it: with --person, that person's neutral face and each
    /// expression's peak; without --person, each person's neutral face.
    #[arg(long)]
    pub expression: Option<String>,
    /// Frames of the sequence to draw, e.g. 0,10,20 (needs --person and --expression).
    #[arg(long, value_delimiter = ',', conflicts_with = "every")]
    pub frames: Option<Vec<usize>>,
    /// Draw every K-th frame of the sequence (needs --person and --expression).
    #[arg(long)]
    pub every: Option<usize>,
    /// Views to draw.
    #[arg(long, value_enum, default_value = "front")]
    pub view: ViewArg,
    /// Cell size in pixels (square).
    #[arg(long, default_value_t = 320)]
    pub size: u32,
    /// Cells per row (default: all in one row, at most 8).
    #[arg(long)]
    pub cols: Option<usize>,
    /// Caption each cell with what it shows (person/expression#frame or the file).
    #[arg(long)]
    pub labels: bool,
    /// A title above the grid.
    #[arg(long)]
    pub title: Option<String>,
    /// Output PNG file (only .png is written; other extensions are refused).
    #[arg(long)]
    pub out: PathBuf,
}
