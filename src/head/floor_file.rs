//! [`FileFloor`]: the simulated head's non-volatile replay floor (`PROTOCOL.md` §10.4 P4),
//! one decimal number in a file, replaced atomically (write a sibling, then rename), so a
//! restarted head rejects messages recorded before the restart.

use std::io::{self, ErrorKind};
use std::path::{Path, PathBuf};

use fapstream_protocol::signing::FloorStore;

/// A replay floor kept in the file at `path` (created on the first store).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileFloor {
    path: PathBuf,
}

impl FileFloor {
    /// The floor in `path`.
    pub fn new(path: impl Into<PathBuf>) -> FileFloor {
        FileFloor { path: path.into() }
    }

    /// Where a keyed head keeps its floor by default: the key file's path with `.floor`
    /// appended.
    pub fn beside_key(keyfile: &Path) -> PathBuf {
        let mut p = keyfile.as_os_str().to_os_string();
        p.push(".floor");
        PathBuf::from(p)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn error(&self, e: impl std::fmt::Display) -> io::Error {
        io::Error::new(
            ErrorKind::InvalidData,
            format!("replay floor file {}: {e}", self.path.display()),
        )
    }
}

impl FloorStore for FileFloor {
    type Error = io::Error;

    /// The stored floor; `None` if the file does not exist. A file that does not hold one
    /// decimal number is an error naming the file (a head must not start from floor 0 by
    /// mistake).
    fn load(&mut self) -> io::Result<Option<u64>> {
        match std::fs::read_to_string(&self.path) {
            Ok(text) => text.trim().parse().map(Some).map_err(|e| self.error(e)),
            Err(e) if e.kind() == ErrorKind::NotFound => Ok(None),
            Err(e) => Err(self.error(e)),
        }
    }

    /// Writes `floor` to a sibling file, syncs it and renames it over the file.
    fn store(&mut self, floor: u64) -> io::Result<()> {
        let mut tmp = self.path.clone().into_os_string();
        tmp.push(".new");
        let tmp = PathBuf::from(tmp);
        let write = || -> io::Result<()> {
            let file = std::fs::File::create(&tmp)?;
            io::Write::write_all(&mut &file, format!("{floor}\n").as_bytes())?;
            file.sync_all()?;
            std::fs::rename(&tmp, &self.path)
        };
        write().map_err(|e| self.error(e))
    }
}
