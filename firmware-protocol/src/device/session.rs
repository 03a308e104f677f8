//! The host session and the commands of a [`Device`] (`PROTOCOL.md` §5.5, §9, §13): the
//! session's order and its binding to a source, the stop id, and the decision on each
//! command with its acknowledgement.

use super::command::{DeviceCommand, Mode};
use super::counters::bump;
use super::dispatch::Device;
use super::handled::Handled;
use super::source::Source;
use crate::message::{AckResult, Command, CommandAck, CommandKind, Hello, SeqOrder, seq_order};

/// The last command the device decided in the adopted session: its `seq` and the answer it
/// got, repeated to a retry (Accepted becomes Duplicate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct LastCommand {
    pub(super) seq: u16,
    pub(super) result: AckResult,
}

/// Whether host session `a` is newer than `b` in u32 serial-number arithmetic
/// (`PROTOCOL.md` §13.5): `(a - b) mod 2^32` in `1..2^31`. Half-way counts as older.
pub const fn session_newer(a: u32, b: u32) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < 0x8000_0000
}

impl<const N: usize, const P: usize> Device<N, P> {
    /// A host Hello (verified where signing is required) from `source` (§13.5): a newer
    /// session (or the first) is adopted and bound to `source`; the adopted one again is a
    /// retry (it takes the Hello's rate, and binds the session to `source`: the host's
    /// address may have changed); an older one is refused and counted. Every Hello is
    /// answered with the device's Hello (unless `answer` is false), which carries the session
    /// adopted afterwards.
    pub(super) fn on_hello(&mut self, hello: &Hello, source: Source, answer: bool) -> Handled {
        let retry = self.session != 0 && hello.session == self.session;
        if !retry && self.session != 0 && !session_newer(hello.session, self.session) {
            bump(&mut self.refused.stale_hellos);
            return Handled::HelloRefused {
                reply: answer.then(|| self.hello()),
            };
        }
        self.bound = Some(source);
        if !retry {
            self.session = hello.session;
            self.last_command = None;
            self.head.reset_sequence();
            self.head.reset_session_settings();
            self.playout.clear();
            // The host's clock may have restarted (§11.1 T7); sync again at once (T3).
            self.time_sync.reset();
            self.sync_base = self.time_sync.counters().samples;
            self.last_sync_us = None;
        }
        self.head.set_frame_rate_hz(u32::from(hello.max_rate_hz));
        Handled::Hello {
            new_session: !retry,
            reply: answer.then(|| self.hello()),
        }
    }

    /// Carries out a stop (an emergency stop or go to neutral) and advances the stop id
    /// (wrapping, never 0; §13.2).
    fn stop(&mut self, command: DeviceCommand, now_us: u64) {
        self.head.command(command, now_us);
        self.stop_id = self.stop_id.wrapping_add(1).max(1);
    }

    /// Considers one command (`PROTOCOL.md` §5.5, §13.3): the emergency stop is always
    /// carried out; anything else only from the session's source (`ours`: the source the
    /// session is bound to, verified where signing is required), in the adopted session and
    /// if newer than the last command; a Resume only if it names the current stop.
    pub(super) fn command(&mut self, seq: u16, c: &Command, ours: bool, now_us: u64) -> CommandAck {
        let in_session = ours && c.session == self.session;
        let order = self
            .last_command
            .map(|last| (seq_order(seq, last.seq), last.result));
        if c.kind == CommandKind::EmergencyStop {
            self.stop(DeviceCommand::EmergencyStop, now_us);
            if in_session && matches!(order, None | Some((SeqOrder::Newer { .. }, _))) {
                self.last_command = Some(LastCommand {
                    seq,
                    result: AckResult::Accepted,
                });
            }
            return self.ack(seq, c, AckResult::Accepted);
        }
        let result = if !ours {
            bump(&mut self.refused.foreign_source);
            AckResult::WrongSession
        } else if !in_session {
            bump(&mut self.refused.wrong_session);
            AckResult::WrongSession
        } else {
            match order {
                Some((SeqOrder::Duplicate, AckResult::Accepted)) => AckResult::Duplicate,
                Some((SeqOrder::Duplicate, earlier)) => self.count_refusal(earlier),
                Some((SeqOrder::Older, _)) => {
                    bump(&mut self.refused.stale_commands);
                    AckResult::Stale
                }
                None | Some((SeqOrder::Newer { .. }, _)) => {
                    let result = self.carry_out(c.kind, now_us);
                    self.last_command = Some(LastCommand { seq, result });
                    result
                }
            }
        };
        self.ack(seq, c, result)
    }

    /// Step 6 of §5.5 for a new command of the session: what it becomes.
    fn carry_out(&mut self, kind: CommandKind, now_us: u64) -> AckResult {
        match kind {
            CommandKind::Resume { stop_id } if stop_id != self.stop_id => {
                self.count_refusal(AckResult::WrongStop)
            }
            CommandKind::GoNeutral if self.head.mode() == Mode::EmergencyStop => {
                self.count_refusal(AckResult::NotPermitted)
            }
            CommandKind::GoNeutral => {
                self.stop(DeviceCommand::GoNeutral, now_us);
                AckResult::Accepted
            }
            kind => {
                self.head.command(kind.into(), now_us);
                AckResult::Accepted
            }
        }
    }

    /// Counts a refusal of a command of the session by its reason; returns it.
    fn count_refusal(&mut self, result: AckResult) -> AckResult {
        match result {
            AckResult::WrongStop => bump(&mut self.refused.wrong_stop),
            AckResult::NotPermitted => bump(&mut self.refused.not_permitted),
            _ => {}
        }
        result
    }

    /// The acknowledgement of command `c` with header `seq`: `result` and the device's state
    /// afterwards (mode, watchdog timeout, stop id).
    pub(super) fn ack(&self, seq: u16, c: &Command, result: AckResult) -> CommandAck {
        CommandAck {
            code: c.kind.code(),
            result,
            mode: self.head.mode().as_u8(),
            command_seq: seq,
            session: c.session,
            watchdog_timeout_ms: self.head.status().watchdog_timeout_ms,
            stop_id: self.stop_id,
        }
    }
}
