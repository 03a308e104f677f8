//! [`PageStatus`]: what the page shows besides the face, in one shape whatever feeds the
//! view: the clock line, one row per link (sent, dropped, corrupted detected, watchdog
//! trips), each head's channels (commanded and actual) and what plays. Made from a
//! pipeline's [`EngineStatus`] ([`PageStatus::of_engine`]), or by `sim --view` and
//! `trial --view` from their simulated head's figures.

use serde::Serialize;

use crate::engine::EngineStatus;
use crate::sink::SinkStatus;

/// The clock's line on the page.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClockLine {
    /// Stream time, s.
    pub elapsed_s: f64,
    /// The configured rate, Hz.
    pub rate_hz: f64,
    /// Ticks per second of stream time.
    pub measured_rate_hz: f64,
    /// Wake-up lateness, median, µs (absent where no host clock runs: `sim`, `trial`).
    pub late_p50_us: Option<f64>,
    /// Wake-up lateness, 99th percentile, µs.
    pub late_p99_us: Option<f64>,
    /// Wake-up lateness, largest, µs.
    pub late_max_us: Option<f64>,
    /// Ticks skipped.
    pub skipped: u64,
}

/// One link's counters on the page.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LinkRow {
    /// The link's address.
    pub address: String,
    /// Frames sent.
    pub sent: u64,
    /// Frames lost between the clock and the wire (replaced, rejected, dropped at the
    /// sender), or by the simulated link.
    pub dropped: u64,
    /// Corrupted messages detected: by the device (its CRC errors, or a simulated head's
    /// rejections) and by the host in what the device sent (absent when neither says).
    pub corrupted: Option<u64>,
    /// Watchdog trips the device reported (absent when it does not say).
    pub watchdog_trips: Option<u64>,
    /// I/O errors.
    pub errors: u64,
    /// `up`, `down` or `ended`.
    pub state: &'static str,
}

/// One channel of a head.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ChannelRow {
    /// The channel's name (its number where the device gives none).
    pub name: String,
    /// Commanded position, device units (absent when the device does not report it).
    pub commanded: Option<f32>,
    /// Actual position, device units (absent when the device does not report it).
    pub actual: Option<f32>,
}

/// One head's channels.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct HeadRow {
    /// The link it is on.
    pub address: String,
    /// Its channels, in profile (or telemetry) order.
    pub channels: Vec<ChannelRow>,
}

/// Everything the page shows besides the face.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PageStatus {
    /// The clock's line.
    pub clock: Option<ClockLine>,
    /// One row per link (the view's own sink left out).
    pub links: Vec<LinkRow>,
    /// The heads whose channels are known (simulated heads, devices sending Telemetry).
    pub heads: Vec<HeadRow>,
    /// What plays (the performer's clip, `neutral`, or the operator's stop in force).
    pub playing: Option<String>,
}

impl PageStatus {
    /// The page's figures of a pipeline's status; `own_scheme` is the view's sink scheme,
    /// left out of the links.
    pub fn of_engine(status: &EngineStatus, own_scheme: &str) -> PageStatus {
        let c = &status.clock;
        let own = format!("{own_scheme}://");
        let sinks = status.sinks.iter().filter(|s| !s.address.starts_with(&own));
        let mut page = PageStatus {
            clock: Some(ClockLine {
                elapsed_s: c.elapsed_s,
                rate_hz: c.rate_hz,
                measured_rate_hz: c.measured_rate_hz,
                late_p50_us: Some(c.lateness.p50_us),
                late_p99_us: Some(c.lateness.p99_us),
                late_max_us: Some(c.lateness.max_us),
                skipped: c.skipped,
            }),
            playing: status.performer.as_ref().map(|p| {
                if p.operator != "running" {
                    p.operator.clone()
                } else {
                    p.playing.clone().unwrap_or_else(|| "neutral".to_string())
                }
            }),
            ..PageStatus::default()
        };
        for s in sinks {
            let (row, head) = sink_rows(s);
            page.links.push(row);
            page.heads.extend(head);
        }
        page
    }
}

/// A simulated head's figures in its sink's JSON (`sim_head`), the parts the page shows.
#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct SimHeadFigures {
    commanded: Vec<f32>,
    actual: Vec<f32>,
    positions: Vec<NamedPosition>,
    frames_corrupted_detected: u64,
    watchdog_trips: u64,
}

#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct NamedPosition {
    name: String,
}

impl HeadRow {
    /// The head on `address` from its channels' names, commanded and actual positions (any
    /// may be shorter: missing values are absent, missing names are channel numbers).
    pub fn new(address: &str, names: &[String], commanded: &[f32], actual: &[f32]) -> HeadRow {
        let n = names.len().max(commanded.len()).max(actual.len());
        let channels = (0..n)
            .map(|i| ChannelRow {
                name: names.get(i).cloned().unwrap_or_else(|| format!("ch {i}")),
                commanded: commanded.get(i).copied(),
                actual: actual.get(i).copied(),
            })
            .collect();
        HeadRow {
            address: address.to_string(),
            channels,
        }
    }
}

fn sink_rows(s: &SinkStatus) -> (LinkRow, Option<HeadRow>) {
    let mut row = LinkRow {
        address: s.address.clone(),
        sent: s.sent,
        dropped: s.drops(),
        corrupted: None,
        watchdog_trips: None,
        errors: s.errors,
        state: if s.connected {
            "up"
        } else if s.running {
            "down"
        } else {
            "ended"
        },
    };
    let sim = s
        .own
        .as_ref()
        .filter(|o| o.key == "sim_head")
        .and_then(|o| serde_json::from_value::<SimHeadFigures>(o.value.clone()).ok());
    if let Some(h) = sim {
        row.corrupted = Some(h.frames_corrupted_detected);
        row.watchdog_trips = Some(h.watchdog_trips);
        let names: Vec<String> = h.positions.into_iter().map(|p| p.name).collect();
        let head = HeadRow::new(&s.address, &names, &h.commanded, &h.actual);
        return (row, Some(head));
    }
    let Some(device) = &s.device else {
        return (row, None);
    };
    row.corrupted = Some(device.rejected);
    let Some(t) = &device.telemetry else {
        return (row, None);
    };
    row.corrupted = Some(u64::from(t.counters.crc_errors) + device.rejected);
    row.watchdog_trips = Some(u64::from(t.counters.watchdog_trips));
    let first = usize::from(t.first_channel);
    let names: Vec<String> = (0..t.positions.len())
        .map(|i| format!("ch {}", first + i))
        .collect();
    (
        row,
        Some(HeadRow::new(&s.address, &names, &[], &t.positions)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::PerformerStatus;
    use crate::sink::{ChannelStatus, OwnFigures};
    use serde_json::json;

    fn sink(address: &str) -> SinkStatus {
        SinkStatus {
            address: address.to_string(),
            channel: ChannelStatus {
                offered: 10,
                replaced_oldest: 1,
                rejected: 2,
            },
            sent: 7,
            dropped_at_sender: 3,
            connected: true,
            running: true,
            ..SinkStatus::default()
        }
    }

    #[test]
    fn engine_status_becomes_rows_without_the_views_own_sink() {
        let mut head = sink("loopback?profile=h.toml");
        head.own = Some(OwnFigures {
            key: "sim_head",
            value: json!({
                "commanded": [1.0, 2.0],
                "actual": [1.5],
                "positions": [{"name": "jaw", "commanded": 1.0}, {"name": "lip", "commanded": 2.0}],
                "frames_corrupted_detected": 4,
                "watchdog_trips": 1,
            }),
            summary: String::new(),
            failure: None,
        });
        let mut quiet = sink("udp://127.0.0.1:9");
        quiet.connected = false;
        let status = EngineStatus {
            sinks: vec![sink("view://127.0.0.1:8080"), head, quiet],
            performer: Some(PerformerStatus {
                playing: Some("smile".into()),
                operator: "running".into(),
                ..PerformerStatus::default()
            }),
            ..EngineStatus::default()
        };
        let page = PageStatus::of_engine(&status, "view");
        assert_eq!(page.links.len(), 2, "{page:?}");
        let l = &page.links[0];
        assert_eq!((l.sent, l.dropped), (7, 6));
        assert_eq!((l.corrupted, l.watchdog_trips), (Some(4), Some(1)));
        assert_eq!(page.links[1].state, "down");
        assert_eq!(
            page.links[1].corrupted, None,
            "a link without a device says nothing"
        );
        assert_eq!(page.heads.len(), 1);
        let ch = &page.heads[0].channels;
        assert_eq!(ch[0].name, "jaw");
        assert_eq!((ch[0].commanded, ch[0].actual), (Some(1.0), Some(1.5)));
        assert_eq!((ch[1].commanded, ch[1].actual), (Some(2.0), None));
        assert_eq!(page.playing.as_deref(), Some("smile"));
    }

    #[test]
    fn an_operators_stop_is_what_plays() {
        let status = EngineStatus {
            performer: Some(PerformerStatus {
                playing: Some("smile".into()),
                operator: "emergency_stop".into(),
                ..PerformerStatus::default()
            }),
            ..EngineStatus::default()
        };
        let page = PageStatus::of_engine(&status, "view");
        assert_eq!(page.playing.as_deref(), Some("emergency_stop"));
    }

    #[test]
    fn head_rows_name_unnamed_channels_by_number() {
        let h = HeadRow::new("a", &[], &[], &[3.0, 4.0]);
        assert_eq!(h.channels[1].name, "ch 1");
        assert_eq!(h.channels[1].actual, Some(4.0));
        assert_eq!(h.channels[1].commanded, None);
    }
}
