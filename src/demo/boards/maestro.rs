//! The emulated Maestro's record: written as CSV, checked against its profile, said in one
//! line.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::{BoardProfile, frames_sent, write_text};
use crate::demo::DemoError;
use crate::engine::EngineStatus;
use crate::sim::emulators::maestro::{Board, ERR_TIMEOUT};

/// The Maestro's record.
pub(super) struct MaestroRecord {
    pub(super) address: String,
    pub(super) pty: String,
    pub(super) profile: BoardProfile,
    pub(super) channels: Vec<usize>,
    pub(super) board: Board,
    pub(super) file: PathBuf,
}

impl MaestroRecord {
    /// `ms,channel,target_us,by`: every target the board took, the host's and its own.
    pub(super) fn write(&self) -> Result<(), DemoError> {
        let mut text = String::from("ms,channel,target_us,by\n");
        for e in &self.board.history {
            let by = if e.by_board { "board" } else { "host" };
            let _ = writeln!(
                text,
                "{:.1},{},{:.2},{by}",
                e.at.as_secs_f64() * 1e3,
                e.channel,
                f64::from(e.target) / 4.0
            );
        }
        write_text(&self.file, &text)
    }

    /// Checks the board's record against the profile and says what it did.
    pub(super) fn line(&self, status: &EngineStatus) -> Result<String, DemoError> {
        let b = &self.board;
        let fail = |what: String| DemoError::Check(format!("Maestro on {}: {what}", self.pty));
        let taken = b.history.iter().filter(|e| !e.by_board).count();
        if taken == 0 {
            return Err(fail("the board took no targets".into()));
        }
        let mut moved = 0;
        for (c, &ch) in self.profile.profile.channels.iter().zip(&self.channels) {
            let r = c.config.range;
            let us: Vec<f32> = b
                .host_targets(ch)
                .map(|e| f32::from(e.target) / 4.0)
                .collect();
            // 0 is "pulses off", the release.
            let live: Vec<f32> = us.iter().copied().filter(|&u| u != 0.0).collect();
            if let Some(u) = live.iter().find(|&&u| u < r.min - 0.5 || u > r.max + 0.5) {
                return Err(fail(format!(
                    "channel {ch} ({}) took {u} µs, outside the profile's {}..{} µs",
                    c.name, r.min, r.max
                )));
            }
            moved += usize::from(live.iter().any(|u| (u - r.neutral).abs() > 2.0));
            match (live.last(), us.last()) {
                (Some(last), Some(&0.0)) if (last - r.neutral).abs() <= 1.0 => {}
                (last, end) => {
                    return Err(fail(format!(
                        "channel {ch} ({}) did not end at neutral {} µs, then released: last target {last:?} µs, then {end:?}",
                        c.name, r.neutral
                    )));
                }
            }
        }
        let spoke = b.first_host_target().unwrap_or_default();
        let raised = b.errors_ever & !ERR_TIMEOUT;
        if raised != 0 {
            return Err(fail(format!("the board raised error bits 0x{raised:04X}")));
        }
        if let Some(t) = b.timeouts.iter().find(|&&t| t >= spoke) {
            return Err(fail(format!(
                "the board's serial timeout fired at {:.2} s, while the host streamed",
                t.as_secs_f64()
            )));
        }
        let early = match b.timeouts.len() {
            0 => String::new(),
            n => format!(" (its serial timeout fired {n} time(s) before the host spoke)"),
        };
        Ok(format!(
            "  Maestro (an emulated {}-channel Mini Maestro on {}, profile {}): {} frames sent; the board took {taken} targets, {moved} of {} channels moved, all within the profile's limits; error word 0 while the host spoke{early} (Get Errors asked {} times); every channel at neutral, then released (target 0); record {}",
            b.targets.len(),
            self.pty,
            self.profile,
            frames_sent(status, &self.address),
            self.channels.len(),
            b.commands.get(&0xA1).copied().unwrap_or(0),
            self.file.display()
        ))
    }
}
