//! Heartbeat, Command and CommandAck (`PROTOCOL.md` §5.2, §5.5, §5.6).

use super::code_enum::code_enum;
use crate::cursor::{Reader, Writer};
use crate::error::Error;

/// Highest operating-mode code (device modes 0..=4, see `PROTOCOL.md` §5.8).
pub const MAX_MODE: u8 = 4;

/// Liveness and state of the sender, sent every `heartbeat_interval_ms` of its Hello.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Heartbeat {
    /// Sender state: a device's mode code (0..=4, `PROTOCOL.md` §5.8); for the host
    /// 0 idle, 1 streaming, 2 paused.
    pub state: u8,
    /// Sender uptime in milliseconds (wraps).
    pub uptime_ms: u32,
}

impl Heartbeat {
    /// Body bytes.
    pub const BODY_LEN: usize = 5;

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        if self.state > MAX_MODE {
            return Err(Error::InvalidField("heartbeat.state"));
        }
        let mut w = Writer::new(out);
        w.u8(self.state)?;
        w.u32(self.uptime_ms)?;
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Heartbeat, Error> {
        let mut r = Reader::new(body);
        let h = Heartbeat {
            state: r.u8()?,
            uptime_ms: r.u32()?,
        };
        r.finish()?;
        if h.state > MAX_MODE {
            return Err(Error::InvalidField("heartbeat.state"));
        }
        Ok(h)
    }
}

/// What a host asks a device to do (the `code` byte of a Command).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CommandKind {
    /// Ramp every channel to neutral and stay there until Resume (code 1).
    GoNeutral,
    /// Freeze every channel at once and hold until Resume (code 2). Has priority over
    /// everything (`PROTOCOL.md` §5.5).
    EmergencyStop,
    /// Leave the emergency stop or the parked state (code 3), naming the stop it releases:
    /// carried out only if `stop_id` is the device's current stop id (`PROTOCOL.md` §13).
    Resume {
        /// The `stop_id` of the stop being released (the argument).
        stop_id: u32,
    },
    /// Set the frame-silence watchdog timeout (code 4); the device clamps it to 100 ms..=60 s.
    SetWatchdogTimeout {
        /// Requested timeout, milliseconds.
        ms: u32,
    },
}

impl CommandKind {
    /// The command's code byte.
    pub const fn code(&self) -> u8 {
        match self {
            CommandKind::GoNeutral => 1,
            CommandKind::EmergencyStop => 2,
            CommandKind::Resume { .. } => 3,
            CommandKind::SetWatchdogTimeout { .. } => 4,
        }
    }

    /// The kind with code byte `code` and `argument` (taken by Resume and SetWatchdogTimeout),
    /// `None` for a code this version does not define. The inverse of [`code`](Self::code).
    const fn from_code(code: u8, argument: u32) -> Option<CommandKind> {
        Some(match code {
            1 => CommandKind::GoNeutral,
            2 => CommandKind::EmergencyStop,
            3 => CommandKind::Resume { stop_id: argument },
            4 => CommandKind::SetWatchdogTimeout { ms: argument },
            _ => return None,
        })
    }

    /// Whether `code` is a command code of this version (CommandAck's `code` byte).
    const fn is_code(code: u8) -> bool {
        CommandKind::from_code(code, 0).is_some()
    }

    const fn argument(&self) -> u32 {
        match self {
            CommandKind::SetWatchdogTimeout { ms } => *ms,
            CommandKind::Resume { stop_id } => *stop_id,
            CommandKind::GoNeutral | CommandKind::EmergencyStop => 0,
        }
    }
}

/// A command from the host to a device. Its order is the header's sequence number in the
/// Command sequence space; `session` ties it to the host session of the host's Hello, so a
/// command of an earlier session is never carried out (`PROTOCOL.md` §5.5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Command {
    /// What to do.
    pub kind: CommandKind,
    /// The host session the command belongs to (0 = sent without a Hello, valid only while
    /// the device has adopted no session).
    pub session: u32,
}

impl Command {
    /// Body bytes.
    pub const BODY_LEN: usize = 9;

    /// A command of `kind` in `session`.
    pub const fn new(kind: CommandKind, session: u32) -> Command {
        Command { kind, session }
    }

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        let mut w = Writer::new(out);
        w.u8(self.kind.code())?;
        w.u32(self.session)?;
        w.u32(self.kind.argument())?;
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<Command, Error> {
        let mut r = Reader::new(body);
        let code = r.u8()?;
        let session = r.u32()?;
        let argument = r.u32()?;
        r.finish()?;
        let kind =
            CommandKind::from_code(code, argument).ok_or(Error::InvalidField("command.code"))?;
        if kind.argument() != argument {
            return Err(Error::InvalidField("command.argument"));
        }
        Ok(Command { kind, session })
    }
}

code_enum! {
    /// The result code of a [`CommandAck`] (`PROTOCOL.md` §5.6).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
    #[cfg_attr(feature = "defmt", derive(defmt::Format))]
    pub enum AckResult {
        /// Carried out.
        Accepted = 0,
        /// The same sequence number as the last command carried out in this session: a retry
        /// whose first acknowledgement was lost. Not carried out again.
        Duplicate = 1,
        /// Older than the last command carried out in this session: never carried out.
        Stale = 2,
        /// Not permitted in the device's mode (go to neutral during an emergency stop).
        NotPermitted = 3,
        /// The command's session is not the host session the device has adopted.
        WrongSession = 4,
        /// The device requires signed commands and this one was unsigned or wrongly signed.
        Unauthenticated = 5,
        /// A Resume whose argument is not the device's current `stop_id`: it was sent before
        /// a newer stop (from anyone) and never releases it (`PROTOCOL.md` §13).
        WrongStop = 6,
    }
}

impl AckResult {
    /// Whether the host can stop retrying: the command was carried out now or before.
    pub const fn is_done(self) -> bool {
        matches!(self, AckResult::Accepted | AckResult::Duplicate)
    }
}

/// A device's answer to every Command addressed to it (`PROTOCOL.md` §5.6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct CommandAck {
    /// The command's code byte.
    pub code: u8,
    /// What became of it.
    pub result: AckResult,
    /// The device's mode code afterwards (0..=4).
    pub mode: u8,
    /// The command's header sequence number.
    pub command_seq: u16,
    /// The command's session.
    pub session: u32,
    /// The watchdog timeout in force afterwards, ms.
    pub watchdog_timeout_ms: u32,
    /// The device's stop id afterwards: the one a Resume must name (`PROTOCOL.md` §13).
    pub stop_id: u32,
}

impl CommandAck {
    /// Body bytes.
    pub const BODY_LEN: usize = 18;

    pub(crate) fn encode_body(&self, out: &mut [u8]) -> Result<usize, Error> {
        if !CommandKind::is_code(self.code) {
            return Err(Error::InvalidField("command_ack.code"));
        }
        if self.mode > MAX_MODE {
            return Err(Error::InvalidField("command_ack.mode"));
        }
        let mut w = Writer::new(out);
        w.u8(self.code)?;
        w.u8(self.result as u8)?;
        w.u8(self.mode)?;
        w.u8(0)?;
        w.u16(self.command_seq)?;
        w.u32(self.session)?;
        w.u32(self.watchdog_timeout_ms)?;
        w.u32(self.stop_id)?;
        Ok(w.len())
    }

    pub(crate) fn decode_body(body: &[u8]) -> Result<CommandAck, Error> {
        let mut r = Reader::new(body);
        let code = r.u8()?;
        let result = r.u8()?;
        let mode = r.u8()?;
        let reserved = r.u8()?;
        let command_seq = r.u16()?;
        let session = r.u32()?;
        let watchdog_timeout_ms = r.u32()?;
        let stop_id = r.u32()?;
        r.finish()?;
        if !CommandKind::is_code(code) {
            return Err(Error::InvalidField("command_ack.code"));
        }
        let result = AckResult::from_u8(result).ok_or(Error::InvalidField("command_ack.result"))?;
        if mode > MAX_MODE {
            return Err(Error::InvalidField("command_ack.mode"));
        }
        if reserved != 0 {
            return Err(Error::InvalidField("command_ack reserved byte"));
        }
        Ok(CommandAck {
            code,
            result,
            mode,
            command_seq,
            session,
            watchdog_timeout_ms,
            stop_id,
        })
    }
}
