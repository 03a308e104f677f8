//! [`SinkStatus`]: one sink's figures, the one type the handle, the engine's status, the
//! `--json` summary and the status line all read; and [`SinkFigures`], the typed path by
//! which a sink's own figures (beyond the common counters) reach them.

use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};

use super::device::{DeviceReport, DeviceState};

/// One sink's figures: the feeding side of its channel, the worker's counters, what its
/// device reported and the sink's own figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SinkStatus {
    /// The sink's address.
    pub address: String,
    /// The channel into the sink, as the pipeline fed it (zero when read from a
    /// [`super::SinkHandle`] the pipeline does not feed).
    #[serde(flatten)]
    pub channel: ChannelStatus,
    /// Frames the worker took from its channel.
    pub frames_in: u64,
    /// Frames handed to the device, socket or file (for links: written to the OS).
    pub sent: u64,
    /// Of them, sent as key frames.
    pub key_frames: u64,
    /// Frames taken from the channel but not sent: the link was down or reconnecting, the
    /// baud rate had no room, the transmit queue stayed full, nothing was attached.
    pub dropped_at_sender: u64,
    /// I/O errors (each also sets `last_error`), including ones that were retried.
    pub errors: u64,
    /// Times the link was reopened after it was lost.
    pub reconnects: u64,
    /// Bytes written (wire bytes for links, file bytes for recordings), all message types.
    pub bytes: u64,
    /// Messages written of every type (frames, Hello, Heartbeat, commands).
    pub messages: u64,
    /// Whether the destination is currently open.
    pub connected: bool,
    /// Whether the worker is still running.
    pub running: bool,
    /// The latest error, as text.
    pub last_error: Option<String>,
    /// What the device reported, for sinks that have one.
    pub device: Option<DeviceReport>,
    /// The verdict on a protocol link's device: answered (its identity), silent, refused
    /// (why) or failing our signatures; absent for sinks that are not protocol links.
    pub device_state: Option<DeviceState>,
    /// The sink's own figures ([`SinkFigures`]), under their key.
    #[serde(flatten)]
    pub own: Option<OwnFigures>,
}

impl SinkStatus {
    /// This status with its device's verdict filled in (for protocol links).
    pub(crate) fn judged(mut self) -> Self {
        self.device_state = self
            .device
            .as_ref()
            .and_then(|d| DeviceState::judge(d, self.running && !self.connected, self.reconnects));
        self
    }

    /// Frames lost between the clock and the destination: replaced, rejected and dropped at
    /// the sender.
    pub fn drops(&self) -> u64 {
        self.channel.replaced_oldest + self.channel.rejected + self.dropped_at_sender
    }
}

/// The feeding side of a sink's bounded channel (filled by the engine's pipeline).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ChannelStatus {
    /// Frames the clock offered to the channel.
    pub offered: u64,
    /// Queued frames replaced by newer ones because the worker fell behind.
    pub replaced_oldest: u64,
    /// Frames the clock could not queue at all.
    pub rejected: u64,
}

/// A sink's own figures, beyond the common counters (a recording's file, a simulated head's
/// positions, a servo bus's faults). A sink publishes them with
/// [`super::StatsRecorder::publish`]; they appear in [`SinkStatus::own`], in the JSON under
/// [`SinkFigures::KEY`] and on the status line as [`SinkFigures::summary`].
pub trait SinkFigures: Serialize {
    /// The key the figures appear under in the sink's JSON (`recording`, `sim_head`).
    const KEY: &'static str;

    /// A short text for the status line and the text summary.
    fn summary(&self) -> String;

    /// Why the run should fail because of this sink (a player that refused or never took
    /// what was sent), if it should; `None` by default.
    fn failure(&self) -> Option<String> {
        None
    }
}

/// Published [`SinkFigures`], as a status carries them: the key, the figures as JSON and
/// their summary text.
#[derive(Clone, Debug, PartialEq)]
pub struct OwnFigures {
    /// [`SinkFigures::KEY`].
    pub key: &'static str,
    /// The figures, serialised.
    pub value: serde_json::Value,
    /// [`SinkFigures::summary`].
    pub summary: String,
    /// [`SinkFigures::failure`].
    pub failure: Option<String>,
}

impl OwnFigures {
    /// `figures`, serialised (an error names the key).
    pub fn of<F: SinkFigures>(figures: &F) -> Result<Self, serde_json::Error> {
        Ok(OwnFigures {
            key: F::KEY,
            value: serde_json::to_value(figures)?,
            summary: figures.summary(),
            failure: figures.failure(),
        })
    }
}

impl Serialize for OwnFigures {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(1))?;
        map.serialize_entry(self.key, &self.value)?;
        map.end()
    }
}
