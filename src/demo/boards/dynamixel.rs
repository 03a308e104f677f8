//! The emulated Dynamixel chain's record: written as CSV, checked against its profile, said
//! in one line.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use super::{BoardProfile, DYNAMIXEL_BAUD, frames_sent, write_text};
use crate::demo::DemoError;
use crate::engine::EngineStatus;
use crate::sim::emulators::dynamixel::{Event, HARDWARE_ERROR_STATUS, State};

/// The Dynamixel chain's record.
pub(super) struct BusRecord {
    pub(super) address: String,
    pub(super) pty: String,
    pub(super) profile: BoardProfile,
    pub(super) ids: Vec<u8>,
    pub(super) state: State,
    pub(super) origin: Instant,
    pub(super) file: PathBuf,
}

impl BusRecord {
    /// `ms,id,event,value`: every event on the bus (goal and refused: ticks; torque_on and
    /// torque_off: Present Position then; watchdog: ms of silence).
    pub(super) fn write(&self) -> Result<(), DemoError> {
        let mut text = String::from("ms,id,event,value\n");
        for (t, e) in &self.state.events {
            let ms = t.saturating_duration_since(self.origin).as_secs_f64() * 1e3;
            let (id, what, value) = match e {
                Event::Goal { id, goal } => (id, "goal", f64::from(*goal)),
                Event::GoalRefused { id, goal } => (id, "refused", f64::from(*goal)),
                Event::Torque { id, on, present } => (
                    id,
                    if *on { "torque_on" } else { "torque_off" },
                    f64::from(*present),
                ),
                Event::WatchdogFired { id, silent } => (id, "watchdog", silent.as_secs_f64() * 1e3),
            };
            let _ = writeln!(text, "{ms:.1},{id},{what},{value}");
        }
        write_text(&self.file, &text)
    }

    /// Checks the bus's record against the profile and says what it did.
    pub(super) fn line(&self, status: &EngineStatus) -> Result<String, DemoError> {
        let st = &self.state;
        let fail =
            |what: String| DemoError::Check(format!("Dynamixel chain on {}: {what}", self.pty));
        let goals = (st.events.iter())
            .filter(|(_, e)| matches!(e, Event::Goal { .. }))
            .count();
        if goals == 0 {
            return Err(fail("the servos took no Goal Position".into()));
        }
        if let Some((_, e)) = (st.events.iter())
            .find(|(_, e)| matches!(e, Event::GoalRefused { .. } | Event::WatchdogFired { .. }))
        {
            return Err(fail(format!("{e:?}")));
        }
        if st.bad_crc > 0 {
            return Err(fail(format!("{} packets with a bad CRC", st.bad_crc)));
        }
        let mut moved = 0;
        for (c, &id) in self.profile.profile.channels.iter().zip(&self.ids) {
            let r = c.config.range;
            let servo = st.servo(id).ok_or_else(|| fail(format!("no servo {id}")))?;
            let hw = servo.table[HARDWARE_ERROR_STATUS];
            if hw != 0 {
                return Err(fail(format!(
                    "servo {id} ({}) hardware error 0x{hw:02X}",
                    c.name
                )));
            }
            let mine = |e: &Event| match e {
                Event::Goal { id: i, .. } | Event::Torque { id: i, .. } => *i == id,
                _ => false,
            };
            let events: Vec<&Event> = st
                .events
                .iter()
                .map(|(_, e)| e)
                .filter(|e| mine(e))
                .collect();
            let ticks: Vec<f32> = (events.iter())
                .filter_map(|e| match e {
                    Event::Goal { goal, .. } => Some(*goal as f32),
                    _ => None,
                })
                .collect();
            if let Some(g) = ticks
                .iter()
                .find(|&&g| g < r.min.floor() || g > r.max.ceil())
            {
                return Err(fail(format!(
                    "servo {id} ({}) took Goal Position {g}, outside the profile's {}..{}",
                    c.name, r.min, r.max
                )));
            }
            moved += usize::from(ticks.iter().any(|g| (g - r.neutral).abs() > 2.0));
            // Its last goal neutral, then torque off, and off now.
            let last_goal = events.iter().rposition(|e| matches!(e, Event::Goal { .. }));
            let released = last_goal.is_some_and(|i| {
                (events[i + 1..].iter()).any(|e| matches!(e, Event::Torque { on: false, .. }))
            }) && !servo.torque();
            let last = ticks.last().copied();
            if !(released && last.is_some_and(|g| (g - r.neutral).abs() <= 1.0)) {
                return Err(fail(format!(
                    "servo {id} ({}) did not end at neutral {} then torque off: last goal {last:?}, torque {}",
                    c.name,
                    r.neutral,
                    if servo.torque() { "on" } else { "off" }
                )));
            }
        }
        Ok(format!(
            "  Dynamixel chain ({} emulated X-series servos on {} at {} baud, profile {}): {} frames sent; the servos took {goals} Goal Positions, {moved} of {} servos moved, none refused, all within the profile's limits; no hardware error, no Bus Watchdog stop, no bad CRC (Sync Read asked {} times); every servo at neutral, then torque off; record {}",
            st.servos.len(),
            self.pty,
            DYNAMIXEL_BAUD,
            self.profile,
            frames_sent(status, &self.address),
            self.ids.len(),
            st.instructions.get(&0x82).copied().unwrap_or(0),
            self.file.display()
        ))
    }
}
