//! [`DynamixelDriver`]: the [`HeadDriver`] of a Dynamixel Protocol 2.0 bus. At start it pings
//! every servo the profile names (a missing one is an error naming its id and channel),
//! checks its model and operating mode, and clears a Bus Watchdog a previous run left fired.
//! Engaging torque sets each servo's Profile Velocity, enables torque and arms the Bus
//! Watchdog; every tick sends one Sync Write of Goal Position; Present Position comes back
//! by Sync Read at the rate the bus allows, with each servo's alert bit and, round robin,
//! its Bus Watchdog register; releasing disarms the watchdog, then disables torque.

use std::time::{Duration, Instant};

use dynamixel2::instructions::SyncWriteData;

use super::bus::{BusError, DxlBus, Status};
use super::settings::DynamixelSettings;
use super::table::*;
use crate::head::{Capabilities, DriverError, Feedback, HeadDriver};

/// A servo found at start.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FoundServo {
    /// Its bus id.
    pub id: u8,
    /// The model number its ping returned.
    pub model: u16,
    /// The model's name.
    pub model_name: &'static str,
    /// Its firmware version.
    pub firmware: u8,
}

/// The driver of one Dynamixel bus (see the module docs).
#[derive(Debug)]
pub struct DynamixelDriver {
    describe: String,
    bus: DxlBus,
    settings: DynamixelSettings,
    ids: Vec<u8>,
    found: Vec<FoundServo>,
    goals: Vec<SyncWriteData<[u8; 4]>>,
    read_interval: Option<Duration>,
    last_read: Option<Instant>,
    statuses: Vec<Result<Status, BusError>>,
    faults: Vec<u16>,
    health_next: usize,
}

impl DynamixelDriver {
    /// Finds every servo of `settings` on `bus` (see the module docs); `describe` names the
    /// bus in errors (`dynamixel:///dev/ttyUSB0`).
    pub fn start(
        describe: &str,
        mut bus: DxlBus,
        settings: DynamixelSettings,
    ) -> Result<DynamixelDriver, DriverError> {
        let fail = |message: String| DriverError::Controller {
            driver: describe.to_string(),
            message,
        };
        let mut found = Vec::with_capacity(settings.servos.len());
        let mut return_delay = Duration::ZERO;
        for s in &settings.servos {
            let (model, firmware) = bus.ping(s.id).map_err(|e| {
                fail(format!(
                    "no servo answered a ping for id {} (channel {}): {e}; check the servo's id, \
                     its baud rate and its power",
                    s.id, s.channel
                ))
            })?;
            let model_name = x_series_name(model).ok_or_else(|| {
                fail(format!(
                    "id {} (channel {}) is model {model}, not an X-series servo (this driver \
                     uses the X-series control table)",
                    s.id, s.channel
                ))
            })?;
            let byte = |bus: &mut DxlBus, address: u16, what: &str| {
                bus.read(s.id, address, 1)
                    .map(|st| st.params[0])
                    .map_err(|e| {
                        fail(format!(
                            "id {} (channel {}): reading {what}: {e}",
                            s.id, s.channel
                        ))
                    })
            };
            let mode = byte(&mut bus, OPERATING_MODE, "Operating Mode")?;
            if !POSITION_MODES.contains(&mode) {
                return Err(fail(format!(
                    "id {} (channel {}) is in operating mode {mode}, not a position mode (3, 4 \
                     or 5); set it with ROBOTIS' Dynamixel Wizard",
                    s.id, s.channel
                )));
            }
            let delay = byte(&mut bus, RETURN_DELAY_TIME, "Return Delay Time")?;
            return_delay = return_delay.max(Duration::from_micros(2 * u64::from(delay)));
            // A watchdog a killed run left fired holds Goal Position read-only: clear it.
            bus.write_u8(s.id, BUS_WATCHDOG, 0).map_err(|e| {
                fail(format!(
                    "id {} (channel {}): clearing Bus Watchdog: {e}",
                    s.id, s.channel
                ))
            })?;
            found.push(FoundServo {
                id: s.id,
                model,
                model_name,
                firmware,
            });
        }
        bus.return_delay = return_delay;
        let ids = settings.ids();
        let load = TickLoad::new(ids.len(), bus.baud(), return_delay);
        // Reading may take at most half the bus; the rest is the Sync Writes'.
        let read_interval = settings.read_interval.map(|i| i.max(load.sync_read * 2));
        Ok(DynamixelDriver {
            describe: describe.to_string(),
            goals: ids
                .iter()
                .map(|&id| SyncWriteData {
                    motor_id: id,
                    data: [0; 4],
                })
                .collect(),
            faults: vec![0; ids.len()],
            statuses: Vec::with_capacity(ids.len()),
            ids,
            bus,
            settings,
            found,
            read_interval,
            last_read: None,
            health_next: 0,
        })
    }

    /// The servos found at start, channel order.
    pub fn found(&self) -> &[FoundServo] {
        &self.found
    }

    /// The interval between two Sync Reads (`None`: the driver does not read).
    pub fn read_interval(&self) -> Option<Duration> {
        self.read_interval
    }

    fn error(&self, message: String) -> DriverError {
        DriverError::Controller {
            driver: self.describe.clone(),
            message,
        }
    }

    fn each_servo(
        &mut self,
        address: u16,
        value: impl Fn(usize) -> u8,
        what: &str,
    ) -> Result<(), DriverError> {
        for i in 0..self.ids.len() {
            let id = self.ids[i];
            if let Err(e) = self.bus.write_u8(id, address, value(i)) {
                return Err(self.error(format!(
                    "id {id} (channel {}): {what}: {e}",
                    self.settings.servos[i].channel
                )));
            }
        }
        Ok(())
    }

    /// Reads one servo's Bus Watchdog (round robin) and, for servos whose status raised the
    /// alert bit, Hardware Error Status; new faults are returned as text.
    fn health(&mut self, news: &mut Vec<String>) {
        let i = self.health_next;
        self.health_next = (i + 1) % self.ids.len();
        let id = self.ids[i];
        if let Ok(s) = self.bus.read(id, BUS_WATCHDOG, 1)
            && s.params[0] == WATCHDOG_FIRED
            && self.faults[i] & FAULT_WATCHDOG_FIRED == 0
        {
            self.faults[i] |= FAULT_WATCHDOG_FIRED;
            news.push(format!(
                "id {id} (channel {}): its Bus Watchdog fired (the host was silent too long); it \
                 stopped and ignores Goal Position until the next start",
                self.settings.servos[i].channel
            ));
        }
        for i in 0..self.ids.len() {
            if self.faults[i] & FAULT_ALERT == 0 || self.faults[i] & 0xFF != 0 {
                continue;
            }
            let id = self.ids[i];
            if let Ok(s) = self.bus.read(id, HARDWARE_ERROR_STATUS, 1) {
                self.faults[i] |= u16::from(s.params[0]);
                news.push(format!(
                    "id {id} (channel {}): hardware error {}",
                    self.settings.servos[i].channel,
                    hardware_error_text(s.params[0])
                ));
            }
        }
    }
}

impl HeadDriver for DynamixelDriver {
    fn describe(&self) -> &str {
        &self.describe
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            reads_positions: self.read_interval.is_some(),
            torque_control: true,
            own_failsafe: self.settings.watchdog_units > 0,
        }
    }

    fn write(&mut self, targets: &[f32], _now_us: u64) -> Result<(), DriverError> {
        for (g, &t) in self.goals.iter_mut().zip(targets) {
            g.data = (t.round() as i32).to_le_bytes();
        }
        self.bus
            .sync_write_u32(GOAL_POSITION, &self.goals)
            .map_err(|e| self.error(format!("Sync Write of Goal Position: {e}")))
    }

    fn read(&mut self, _now_us: u64, feedback: &mut Feedback) -> Result<(), DriverError> {
        let Some(interval) = self.read_interval else {
            return Ok(());
        };
        let now = Instant::now();
        if self
            .last_read
            .is_some_and(|t| now.duration_since(t) < interval)
        {
            return Ok(());
        }
        self.last_read = Some(now);
        let mut statuses = std::mem::take(&mut self.statuses);
        let sent = self
            .bus
            .sync_read(&self.ids, PRESENT_POSITION, 4, &mut statuses);
        if let Err(e) = sent {
            self.statuses = statuses;
            return Err(self.error(format!("Sync Read of Present Position: {e}")));
        }
        let mut news = Vec::new();
        for (i, got) in statuses.iter().enumerate() {
            let channel = &self.settings.servos[i].channel;
            match got {
                Ok(s) => {
                    let p =
                        i32::from_le_bytes([s.params[0], s.params[1], s.params[2], s.params[3]]);
                    feedback.actual[i] = p as f32;
                    self.faults[i] &= !FAULT_NO_ANSWER;
                    if s.alert() && self.faults[i] & FAULT_ALERT == 0 {
                        self.faults[i] |= FAULT_ALERT;
                    }
                }
                Err(e) => {
                    feedback.actual[i] = f32::NAN;
                    self.faults[i] |= FAULT_NO_ANSWER;
                    news.push(format!(
                        "id {} (channel {channel}): Present Position: {e}",
                        self.ids[i]
                    ));
                }
            }
        }
        self.statuses = statuses;
        self.health(&mut news);
        feedback.channel_faults.copy_from_slice(&self.faults);
        if news.is_empty() {
            Ok(())
        } else {
            Err(self.error(news.join("; ")))
        }
    }

    fn set_torque(&mut self, engaged: bool) -> Result<(), DriverError> {
        if engaged {
            let velocities: Vec<SyncWriteData<[u8; 4]>> = self
                .settings
                .servos
                .iter()
                .map(|s| SyncWriteData {
                    motor_id: s.id,
                    data: s.profile_velocity.to_le_bytes(),
                })
                .collect();
            self.bus
                .sync_write_u32(PROFILE_VELOCITY, &velocities)
                .map_err(|e| self.error(format!("Sync Write of Profile Velocity: {e}")))?;
            self.each_servo(TORQUE_ENABLE, |_| 1, "enabling torque")?;
            let units = self.settings.watchdog_units;
            self.each_servo(BUS_WATCHDOG, |_| units, "arming Bus Watchdog")
        } else {
            self.each_servo(BUS_WATCHDOG, |_| 0, "disarming Bus Watchdog")?;
            self.each_servo(TORQUE_ENABLE, |_| 0, "disabling torque")
        }
    }
}
