//! [`EngineStatus`] as text: the live status line, the end-of-run summary and the device
//! links that fail a run (what `stream`, `play` and `relay` print).

use super::stats::EngineStatus;

impl EngineStatus {
    /// One line: rate, lateness, what is playing, and per sink what was sent and dropped,
    /// its device's state and its own figures.
    pub fn status_line(&self) -> String {
        let c = &self.clock;
        let mut line = format!(
            "{:.1} s  {:.1} Hz  late p50 {:.0} µs p99 {:.0} µs  skipped {}",
            c.elapsed_s, c.measured_rate_hz, c.lateness.p50_us, c.lateness.p99_us, c.skipped
        );
        if let Some(p) = &self.performer {
            line.push_str(&format!(
                "  [{}]",
                p.playing.as_deref().unwrap_or("neutral")
            ));
        }
        for k in &self.sinks {
            line.push_str(&format!(
                "  | {} sent {} drop {}{}",
                k.address,
                k.sent,
                k.drops(),
                if k.connected { "" } else { " (down)" }
            ));
            if let Some(state) = &k.device_state {
                line.push_str(&format!(" {}", state.brief()));
            }
            if let Some(own) = &k.own {
                line.push_str(&format!(" [{}]", own.summary));
            }
        }
        line
    }

    /// The end-of-run summary as text, one line each: the clock, then per sink its counters,
    /// its device's state, frames later than the device's playout delay and its own figures.
    pub fn summary_lines(&self) -> Vec<String> {
        let c = &self.clock;
        let mut lines = vec![
            format!(
                "{} frames at {} Hz over {:.2} s ({:.2} Hz measured), {} ticks skipped",
                c.ticks, c.rate_hz, c.elapsed_s, c.measured_rate_hz, c.skipped
            ),
            format!(
                "clock lateness p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; work per tick p50 {:.1} µs, max {:.1} µs; timer slack {} ns, {}",
                c.lateness.p50_us,
                c.lateness.p99_us,
                c.lateness.max_us,
                c.work.p50_us,
                c.work.max_us,
                c.thread.timer_slack_ns,
                if c.thread.fifo {
                    "SCHED_FIFO"
                } else {
                    "normal priority"
                }
            ),
        ];
        for k in &self.sinks {
            lines.push(format!(
                "  {:<28} sent {} (key {}), replaced {}, dropped {}, errors {}, reconnects {}, {} bytes{}",
                k.address,
                k.sent,
                k.key_frames,
                k.channel.replaced_oldest,
                k.channel.rejected + k.dropped_at_sender,
                k.errors,
                k.reconnects,
                k.bytes,
                k.last_error
                    .as_deref()
                    .map(|e| format!("; last error: {e}"))
                    .unwrap_or_default()
            ));
            if let Some(state) = &k.device_state {
                lines.push(format!("    device: {state}"));
            }
            if let Some(d) = k
                .device
                .as_ref()
                .and_then(|d| d.link.as_ref())
                .filter(|l| l.late_for_playout > 0)
            {
                lines.push(format!(
                    "    {} frames left later than the device's playout delay (it shows them late or drops them); longest lag {:.1} ms",
                    d.late_for_playout,
                    d.max_send_lag_us as f64 / 1e3
                ));
            }
            if let Some(own) = &k.own {
                lines.push(format!("    {}: {}", own.key, own.summary));
            }
        }
        lines
    }

    /// `ADDRESS: STATE` for every device link that never answered (unless `one_way`),
    /// refused or failed our signatures; files and other sinks never fail a run.
    pub fn failed_device_links(&self, one_way: bool) -> Vec<String> {
        self.sinks
            .iter()
            .filter_map(|k| {
                let state = k.device_state.as_ref()?;
                state
                    .fails_run(one_way)
                    .then(|| format!("{}: {state}", k.address))
            })
            .collect()
    }
}
