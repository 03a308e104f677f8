//! The link budgets of `PROTOCOL.md` §8 for one frame, through the simulator's framing
//! arithmetic: bytes, link frames and the highest frame rate on serial, CAN and CAN FD.

use fapstream_protocol::can::CanKind;
use fapstream_protocol::message::{Body, FapFrame, Header, Message};
use fapstream_protocol::{FAP_COUNT, FapValues};

use super::DemoError;
use crate::sim::link::{Payload, Transport, encode_units};

/// Every low-level FAP (3..=68) at the extremes of the protocol's budget assumption
/// (PROTOCOL.md §8): translations at +-1000 FAPU, the 8 angular FAPs at +-0.6 rad.
pub fn full_range_frame() -> FapValues {
    let mut v = FapValues::default();
    for n in 3..=FAP_COUNT {
        v.mask.set(n, true);
        let angular = matches!(n, 23..=26 | 47..=50);
        let mag = if angular { 60_000 } else { 1000 };
        v.values[n - 1] = if n % 2 == 0 { mag } else { -mag };
    }
    v
}

/// What one message costs on one link (`PROTOCOL.md` §8).
#[derive(Clone, Copy, Debug)]
pub struct LinkCost {
    /// Bytes the link carries (serial: the COBS frame with its delimiter; CAN: data bytes).
    pub bytes: usize,
    /// Link frames (CAN frames; 1 for serial).
    pub frames: usize,
    /// Highest rate of such messages the link carries, per second.
    pub max_rate_hz: f64,
}

/// The cost of `m` on `transport`.
pub fn link_cost(m: &Message, transport: Transport) -> Result<LinkCost, DemoError> {
    let units = encode_units(m, transport, false).map_err(|source| DemoError::Protocol {
        what: "framing the budget frame".into(),
        source,
    })?;
    let wire_us: f64 = units.iter().map(|u| u.wire_us).sum();
    let bytes = units
        .iter()
        .map(|u| match &u.payload {
            Payload::Bytes(b) => b.len(),
            Payload::Can(f) => f.data().len(),
        })
        .sum();
    Ok(LinkCost {
        bytes,
        frames: units.len(),
        max_rate_hz: 1e6 / wire_us,
    })
}

/// The budget report: a heading and one line for `largest` (the largest frame streamed) and
/// one for [`full_range_frame`].
pub fn report(largest: &FapValues) -> Result<Vec<String>, DemoError> {
    let mut lines = vec!["link budget (PROTOCOL.md §8), highest frame rate for one head:".into()];
    for (name, values) in [
        ("largest frame streamed", *largest),
        ("all 66 FAPs, full range", full_range_frame()),
    ] {
        let m = Message::new(
            Header {
                head_id: 0,
                seq: 0,
                timestamp_us: 0,
                from_device: false,
            },
            Body::FapFrame(FapFrame {
                key_frame: true,
                values,
            }),
        );
        let len = m.encoded_len();
        let s = link_cost(&m, Transport::Serial { baud: 115_200 })?;
        let can = |kind, data_bitrate| Transport::Can {
            kind,
            bitrate: 1_000_000,
            data_bitrate,
        };
        let c = link_cost(&m, can(CanKind::Classic, 1_000_000))?;
        let f = link_cost(&m, can(CanKind::Fd, 5_000_000))?;
        lines.push(format!(
            "  {name:<24} {} FAPs, {len} B message; serial 115200: {} B, {:.0}/s; \
             CAN 1M: {} frames, {:.0}/s; CAN FD 1M/5M: {} frames, {:.0}/s",
            values.mask.count(),
            s.bytes,
            s.max_rate_hz.floor(),
            c.frames,
            c.max_rate_hz.floor(),
            f.frames,
            f.max_rate_hz.floor()
        ));
    }
    Ok(lines)
}
