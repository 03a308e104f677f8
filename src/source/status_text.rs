//! [`SourceStatus`] as text: its part of `relay`'s status line and of its summary.

use super::status::{Rejections, SourceStatus};

impl Rejections {
    /// Every message rejected, whatever the reason.
    pub fn total(&self) -> u64 {
        self.malformed
            + self.unauthenticated
            + self.stale
            + self.duplicate
            + self.stopped
            + self.unsupported
            + self.ignored
    }
}

impl SourceStatus {
    /// The source's part of the status line.
    pub fn status_line(&self) -> String {
        format!(
            "from {}: in {} held {} late {} taken {} rejected {}",
            self.address,
            self.frames,
            self.held,
            self.late,
            self.taken,
            self.rejected.total()
        )
    }

    /// The source's part of the summary, one line each: what arrived, what the jitter
    /// buffer and the hand-over did, and the last error.
    pub fn summary_lines(&self) -> Vec<String> {
        let j = self.jitter.unwrap_or_default();
        let mut lines = vec![
            format!(
                "from {} ({}): {} received, {} decoded, {} frames accepted, {} rejected {:?}",
                self.address,
                self.sender.as_deref().unwrap_or("no sender"),
                self.received,
                self.decoded,
                self.frames,
                self.rejected.total(),
                self.rejected
            ),
            format!(
                "  jitter buffer ({} ms): {} held back, {} late ({} relayed, {} dropped), {} dropped in all; {} handed over, {} taken by the clock, {} overwritten, {} ticks repeated, {} watchdog neutral",
                j.delay_ms,
                self.held,
                self.late,
                j.late_released,
                j.late_dropped,
                j.dropped(),
                self.handed_over,
                self.taken,
                self.overwritten,
                self.repeated_ticks,
                self.watchdog_neutral
            ),
        ];
        if let Some(e) = &self.last_error {
            lines.push(format!("  last error: {e}"));
        }
        lines
    }
}
