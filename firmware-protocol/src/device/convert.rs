//! From wire messages to the device core's inputs: commands both ways, and the FAP values a
//! FapFrame sets ([`head_values`]).

#[cfg(doc)]
use super::Head;
use super::command::DeviceCommand;
use crate::fap_set::{FAP_COUNT, FapValues};
use crate::message::{CommandKind, FapFrame};

impl From<CommandKind> for DeviceCommand {
    fn from(c: CommandKind) -> Self {
        match c {
            CommandKind::GoNeutral => DeviceCommand::GoNeutral,
            CommandKind::EmergencyStop => DeviceCommand::EmergencyStop,
            CommandKind::Resume { .. } => DeviceCommand::Resume,
            CommandKind::SetWatchdogTimeout { ms } => DeviceCommand::SetWatchdogTimeout { ms },
        }
    }
}

/// The values a [`Head`] should apply for `frame`. The head holds FAPs absent from a mask;
/// a key frame sends them to neutral (value 0, `PROTOCOL.md` §5.3), so for a key frame every
/// low-level FAP is listed and the absent ones are 0.
pub fn head_values(frame: &FapFrame) -> FapValues {
    let mut v = frame.values;
    if frame.key_frame {
        for fap in 3..=FAP_COUNT {
            if !v.mask.contains(fap) {
                v.set(fap, 0);
            }
        }
    }
    v
}
