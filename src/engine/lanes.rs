//! How commands reach the clock thread besides the pipeline's own channel: one bounded
//! queue per client ([`ClientQueues`], taken one command per queue per tick, so a flooding
//! client cannot delay another's commands by more than a tick) and the operator's lane
//! ([`OperatorLane`], atomics the clock reads first every tick, which nothing can fill).
//!
//! Both are allocation-free on the clock thread: the queues live in a fixed table of slots
//! made when the pipeline starts; a slot is filled and emptied by the client's thread.

use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender};

use super::performer::PerformerCommand;

/// What the clock thread is told through its command channel.
#[derive(Debug)]
pub(crate) enum EngineCommand {
    /// For the frame source (the performer).
    Source(PerformerCommand),
}

/// Client queues a pipeline holds at once (the control port serves fewer clients).
pub const CLIENT_QUEUES: usize = 32;
/// Commands one client may have waiting for the clock; more are refused as busy.
pub const CLIENT_QUEUE_DEPTH: usize = 16;
/// How long a closing client's queue is given to drain into the clock before what is left
/// in it is dropped.
const DRAIN_TIMEOUT: Duration = Duration::from_secs(1);

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The clock's side of the client queues: a fixed table of slots, each empty or holding
/// one client's receiver.
pub(crate) struct ClientQueues {
    slots: Vec<Mutex<Option<Receiver<EngineCommand>>>>,
}

impl ClientQueues {
    pub(crate) fn new() -> Self {
        ClientQueues {
            slots: (0..CLIENT_QUEUES).map(|_| Mutex::new(None)).collect(),
        }
    }

    /// Opens a queue in a free slot: its index and sender, or `None` when every slot is taken.
    pub(crate) fn open(&self) -> Option<(usize, Sender<EngineCommand>)> {
        self.slots.iter().enumerate().find_map(|(i, slot)| {
            let mut slot = lock(slot);
            if slot.is_some() {
                return None;
            }
            let (tx, rx) = crossbeam_channel::bounded(CLIENT_QUEUE_DEPTH);
            *slot = Some(rx);
            Some((i, tx))
        })
    }

    /// Empties slot `index` once its queue has drained into the clock (or after
    /// [`DRAIN_TIMEOUT`], or at once when the clock no longer runs), so that a client that
    /// sends a command and hangs up still has it carried out.
    pub(crate) fn close(
        &self,
        index: usize,
        sender: &Sender<EngineCommand>,
        clock_runs: &dyn Fn() -> bool,
    ) {
        let start = Instant::now();
        while !sender.is_empty() && clock_runs() && start.elapsed() < DRAIN_TIMEOUT {
            std::thread::sleep(Duration::from_millis(2));
        }
        if let Some(slot) = self.slots.get(index) {
            *lock(slot) = None;
        }
    }

    /// On the clock thread: at most one command from each client's queue, in slot order. A
    /// slot being opened or closed at that instant is skipped until the next tick.
    #[inline]
    pub(crate) fn take_each(&self, mut apply: impl FnMut(EngineCommand)) {
        for slot in &self.slots {
            let guard = match slot.try_lock() {
                Ok(g) => g,
                Err(TryLockError::Poisoned(p)) => p.into_inner(),
                Err(TryLockError::WouldBlock) => continue,
            };
            if let Some(Ok(cmd)) = guard.as_ref().map(Receiver::try_recv) {
                drop(guard);
                apply(cmd);
            }
        }
    }
}

/// What the operator's lane says the performer must be doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum OperatorState {
    /// Performing.
    Running = 0,
    /// Frozen by an emergency stop.
    Stopped = 1,
    /// Parked on the neutral face.
    Neutral = 2,
}

impl OperatorState {
    fn from_code(code: u8) -> Self {
        match code {
            1 => OperatorState::Stopped,
            2 => OperatorState::Neutral,
            _ => OperatorState::Running,
        }
    }
}

/// The operator's lane: the latest operator state and a count of the stops raised, which the
/// clock compares with what it has applied at the start of every tick. It holds no queue, so
/// nothing can fill it or wait in it; stops raised between two ticks are applied together
/// (the latest one's kind), and a resume raised after them still finds the performer halted
/// first, so a stop is never skipped.
pub(crate) struct OperatorLane {
    state: AtomicU8,
    stops: AtomicU64,
    /// Fade of the latest neutral stop, ns.
    neutral_fade_ns: AtomicU64,
    /// Fade of the latest resume, ns.
    resume_fade_ns: AtomicU64,
    changes: AtomicU64,
}

/// The clock's record of what it has applied from the [`OperatorLane`].
#[derive(Debug, Default)]
pub(crate) struct OperatorSeen {
    changes: u64,
    stops: u64,
}

impl OperatorLane {
    pub(crate) fn new() -> Self {
        OperatorLane {
            state: AtomicU8::new(OperatorState::Running as u8),
            stops: AtomicU64::new(0),
            neutral_fade_ns: AtomicU64::new(0),
            resume_fade_ns: AtomicU64::new(0),
            changes: AtomicU64::new(0),
        }
    }

    /// The state last raised.
    pub(crate) fn state(&self) -> OperatorState {
        OperatorState::from_code(self.state.load(Ordering::Acquire))
    }

    /// Raises `state` (with the fade of a neutral stop or of a resume, ns). Callers
    /// serialise their raises (the controller holds a lock).
    pub(crate) fn raise(&self, state: OperatorState, fade_ns: u64) {
        match state {
            OperatorState::Running => self.resume_fade_ns.store(fade_ns, Ordering::Relaxed),
            OperatorState::Neutral => self.neutral_fade_ns.store(fade_ns, Ordering::Relaxed),
            OperatorState::Stopped => {}
        }
        if state != OperatorState::Running {
            self.stops.fetch_add(1, Ordering::AcqRel);
        }
        self.state.store(state as u8, Ordering::Release);
        self.changes.fetch_add(1, Ordering::AcqRel);
    }

    /// On the clock thread: what the performer must be told since `seen`, in order (a halt,
    /// then a release), through `apply`.
    #[inline]
    pub(crate) fn take(&self, seen: &mut OperatorSeen, mut apply: impl FnMut(PerformerCommand)) {
        let changes = self.changes.load(Ordering::Acquire);
        if changes == seen.changes {
            return;
        }
        seen.changes = changes;
        let stops = self.stops.load(Ordering::Acquire);
        let state = self.state();
        let stopped_since = stops != seen.stops;
        seen.stops = stops;
        match state {
            OperatorState::Stopped => apply(PerformerCommand::Halt(None)),
            OperatorState::Neutral => apply(PerformerCommand::Halt(Some(
                self.neutral_fade_ns.load(Ordering::Relaxed),
            ))),
            OperatorState::Running => {
                if stopped_since {
                    apply(PerformerCommand::Halt(None));
                }
                apply(PerformerCommand::Release(
                    self.resume_fade_ns.load(Ordering::Relaxed),
                ));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn taken(lane: &OperatorLane, seen: &mut OperatorSeen) -> Vec<String> {
        let mut out = Vec::new();
        lane.take(seen, |c| {
            out.push(match c {
                PerformerCommand::Halt(f) => format!("halt {f:?}"),
                PerformerCommand::Release(f) => format!("release {f}"),
                other => format!("{other:?}"),
            })
        });
        out
    }

    #[test]
    fn a_stop_between_two_ticks_is_never_skipped() {
        let lane = OperatorLane::new();
        let mut seen = OperatorSeen::default();
        assert!(taken(&lane, &mut seen).is_empty());
        lane.raise(OperatorState::Stopped, 0);
        assert_eq!(taken(&lane, &mut seen), ["halt None"]);
        assert!(taken(&lane, &mut seen).is_empty(), "applied once");
        // Estop and resume before the clock looks: the halt still comes first.
        lane.raise(OperatorState::Running, 5);
        lane.raise(OperatorState::Stopped, 0);
        lane.raise(OperatorState::Running, 7);
        assert_eq!(taken(&lane, &mut seen), ["halt None", "release 7"]);
        // Estop then neutral: the latest stop's kind.
        lane.raise(OperatorState::Stopped, 0);
        lane.raise(OperatorState::Neutral, 9);
        assert_eq!(taken(&lane, &mut seen), ["halt Some(9)"]);
        assert_eq!(lane.state(), OperatorState::Neutral);
    }

    #[test]
    fn client_queues_are_bounded_and_taken_one_per_tick() {
        let queues = ClientQueues::new();
        let (a, tx_a) = queues.open().unwrap();
        let (b, tx_b) = queues.open().unwrap();
        assert_ne!(a, b);
        let neutral = || EngineCommand::Source(PerformerCommand::Neutral(1));
        for _ in 0..CLIENT_QUEUE_DEPTH {
            tx_a.try_send(neutral()).unwrap();
        }
        assert!(tx_a.try_send(neutral()).is_err(), "a full queue refuses");
        tx_b.try_send(neutral()).unwrap();
        let mut n = 0;
        queues.take_each(|_| n += 1);
        assert_eq!(n, 2, "one from each client per tick");
        queues.close(b, &tx_b, &|| false);
        let (c, _) = queues.open().unwrap();
        assert_eq!(c, b, "a closed slot is reused");
        let opened = (0..CLIENT_QUEUES).filter_map(|_| queues.open()).count();
        assert_eq!(opened, CLIENT_QUEUES - 2, "at most {CLIENT_QUEUES} queues");
    }
}
