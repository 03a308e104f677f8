//! A PCA9685's settings as a head profile gives them: the `[controller]` table (the PWM
//! rate, the board's oscillator, the I²C clock) and each channel's `controller = { channel =
//! N }` (its output, 0..=15). The profile's channels are in µs of pulse width.
//!
//! ```toml
//! [controller]
//! rate_hz = 50                 # PWM frequency (servos: 50; default 50)
//! oscillator_hz = 25_000_000   # this board's oscillator (default 25 MHz; see below)
//! i2c_hz = 400_000             # the bus clock the kernel runs (default 100 kHz)
//! ```
//!
//! **Oscillator.** The internal oscillator is nominally 25 MHz but differs from board to
//! board by a few per cent, and with it every pulse width. Calibrate once per board: stream
//! a channel at a known pulse (e.g. `neutral = 1500`), measure the output's frequency `f`
//! (Hz) with a scope or a frequency counter, and set `oscillator_hz = f × 4096 × (prescale
//! + 1)` with the prescale the driver printed for the nominal oscillator (121 at 50 Hz).
//!
//! **No failsafe.** The board keeps its last pulse widths for ever: nothing on it notices a
//! silent host. The host's watchdog is therefore the only line of defence and mandatory: a
//! profile whose `[watchdog] timeout_ms` is above [`MAX_WATCHDOG_MS`] (which amounts to
//! switching it off) is refused, naming the field.

use crate::head::{ControllerTable, Profile, ProfileError};

/// The nominal internal oscillator, Hz (NXP PCA9685 datasheet, §7.3.5).
pub const NOMINAL_OSCILLATOR_HZ: f64 = 25_000_000.0;
/// The PWM rate when the profile gives none, Hz.
pub const DEFAULT_RATE_HZ: f64 = 50.0;
/// The I²C clock when the profile gives none, Hz (a Raspberry Pi's default).
pub const DEFAULT_I2C_HZ: u32 = 100_000;
/// The longest host watchdog a PCA9685 profile may set, ms.
pub const MAX_WATCHDOG_MS: u32 = 1_000;
/// Outputs on the board.
pub const OUTPUTS: usize = 16;
/// Counts in one PWM period (12-bit counter).
pub const COUNTS: f64 = 4096.0;

const CONTROLLER_KEYS: [&str; 3] = ["rate_hz", "oscillator_hz", "i2c_hz"];
const CHANNEL_KEYS: [&str; 1] = ["channel"];

/// Everything the driver needs from the profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Pca9685Settings {
    /// The requested PWM rate, Hz.
    pub rate_hz: f64,
    /// The board's oscillator, Hz (calibrated).
    pub oscillator_hz: f64,
    /// The I²C bus clock, Hz (the kernel sets it; the driver paces its writes by it).
    pub i2c_hz: u32,
    /// The PRE_SCALE value: `round(osc / (4096 × rate)) − 1`.
    pub prescale: u8,
    /// Each profile channel's output on the board, profile order.
    pub channels: Vec<u8>,
}

/// The PRE_SCALE value for `rate_hz` with an oscillator of `oscillator_hz` (datasheet
/// §7.3.5: `round(osc / (4096 × rate)) − 1`), `None` outside the register's 3..=255.
pub fn prescale(oscillator_hz: f64, rate_hz: f64) -> Option<u8> {
    let p = (oscillator_hz / (COUNTS * rate_hz)).round() - 1.0;
    (3.0..=255.0).contains(&p).then_some(p as u8)
}

impl Pca9685Settings {
    /// The PWM period the board really runs with this prescale, µs.
    pub fn period_us(&self) -> f64 {
        1e6 * COUNTS * (f64::from(self.prescale) + 1.0) / self.oscillator_hz
    }

    /// The OFF count of a pulse of `us` µs (ON at count 0), 0..=4095.
    pub fn counts(&self, us: f32) -> u16 {
        let c = f64::from(us) * self.oscillator_hz / ((f64::from(self.prescale) + 1.0) * 1e6);
        c.round().clamp(0.0, COUNTS - 1.0) as u16
    }

    /// Reads the settings from `profile`, every error naming file, line and field.
    pub fn from_profile(profile: &Profile) -> Result<Pca9685Settings, ProfileError> {
        if let Some(w) = profile.watchdog_timeout_ms
            && w > MAX_WATCHDOG_MS
        {
            return Err(ProfileError {
                path: profile.name.clone(),
                line: profile.watchdog_line,
                message: format!(
                    "watchdog.timeout_ms = {w}: a PCA9685 has no failsafe of its own, so the \
                     host's watchdog is mandatory; at most {MAX_WATCHDOG_MS} ms"
                ),
            });
        }
        let empty = ControllerTable::new(&profile.name, 0, "controller", toml::Table::new());
        let table = profile.controller.as_ref().unwrap_or(&empty);
        table.check_keys(&CONTROLLER_KEYS)?;
        let rate_hz = table
            .float("rate_hz", 24.0..=1526.0)?
            .unwrap_or(DEFAULT_RATE_HZ);
        let oscillator_hz = table
            .float("oscillator_hz", 20e6..=30e6)?
            .unwrap_or(NOMINAL_OSCILLATOR_HZ);
        let i2c_hz = table
            .int("i2c_hz", 10_000..=1_000_000)?
            .map_or(DEFAULT_I2C_HZ, |v| v as u32);
        let prescale = prescale(oscillator_hz, rate_hz).ok_or_else(|| {
            table.error(
                "rate_hz",
                format!("{rate_hz} Hz needs a prescale outside 3..=255"),
            )
        })?;
        let mut s = Pca9685Settings {
            rate_hz,
            oscillator_hz,
            i2c_hz,
            prescale,
            channels: Vec::new(),
        };
        s.channels = channels(profile, s.period_us())?;
        Ok(s)
    }
}

fn channels(profile: &Profile, period_us: f64) -> Result<Vec<u8>, ProfileError> {
    let mut out: Vec<u8> = Vec::with_capacity(profile.channels.len());
    for (i, c) in profile.channels.iter().enumerate() {
        let table = c.controller.as_ref().ok_or_else(|| ProfileError {
            path: profile.name.clone(),
            line: 0,
            message: format!(
                "channel[{i}] ({}): missing controller = {{ channel = N }} (its PCA9685 output)",
                c.name
            ),
        })?;
        table.check_keys(&CHANNEL_KEYS)?;
        let ch = table
            .int("channel", 0..=(OUTPUTS as i64 - 1))?
            .ok_or_else(|| table.error("channel", "missing (the PCA9685 output, 0..=15)"))?
            as u8;
        if let Some(j) = out.iter().position(|&o| o == ch) {
            return Err(table.error(
                "channel",
                format!("PCA9685 output {ch} is already driven by channel[{j}]"),
            ));
        }
        let max = f64::from(c.config.range.max);
        if max >= period_us || c.config.range.min < 0.0 {
            return Err(table.error(
                "channel",
                format!(
                    "{}'s travel {}..{} µs does not fit the PWM period of {period_us:.0} µs",
                    c.name, c.config.range.min, c.config.range.max
                ),
            ));
        }
        out.push(ch);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prescale_follows_the_datasheet() {
        // 25 MHz at 50 Hz: round(122.07) - 1 = 121; at 200 Hz (datasheet's example) 30.
        assert_eq!(prescale(25e6, 50.0), Some(121));
        assert_eq!(prescale(25e6, 200.0), Some(30));
        assert_eq!(prescale(25e6, 1526.0), Some(3));
        assert_eq!(prescale(25e6, 24.0), Some(253));
        assert_eq!(prescale(25e6, 2000.0), None);
    }

    fn profile(controller: &str, watchdog: &str) -> Result<Pca9685Settings, ProfileError> {
        let text = format!(
            "{watchdog}\n[controller]\n{controller}\n[[channel]]\nname = \"jaw\"\nfap = 3\n\
             min = 1000\nneutral = 1500\nmax = 2000\nmax_velocity = 1000\n\
             max_acceleration = 10000\ncontroller = {{ channel = 0 }}\n"
        );
        let p = Profile::parse(&text, "p.toml", &|_| None)?;
        Pca9685Settings::from_profile(&p)
    }

    #[test]
    fn refusals_name_the_field_and_line() {
        let e = profile("", "[watchdog]\ntimeout_ms = 1500").unwrap_err();
        assert_eq!(e.line, 2, "{e}");
        assert!(e.message.starts_with("watchdog.timeout_ms = 1500"), "{e}");
        assert!(profile("", "[watchdog]\ntimeout_ms = 1000").is_ok());
        let e = profile("rate_hz = 2000", "").unwrap_err();
        assert!(e.message.starts_with("controller.rate_hz"), "{e}");
        let e = profile("oscilator_hz = 25e6", "").unwrap_err();
        assert!(e.message.contains("unknown setting"), "{e}");
        // At 400 Hz the period (2.5 ms) still holds the 2000 µs maximum; at 600 Hz
        // (1.67 ms) it does not.
        assert!(profile("rate_hz = 400", "").is_ok());
        let e = profile("rate_hz = 600", "").unwrap_err();
        assert!(e.message.contains("does not fit the PWM period"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn any_rate_and_oscillator_is_checked_not_panicked_on(
            rate in proptest::num::f64::ANY,
            osc in proptest::num::f64::ANY,
            i2c in proptest::num::i64::ANY,
        ) {
            let c = format!("rate_hz = {rate:?}\noscillator_hz = {osc:?}\ni2c_hz = {i2c}");
            if let Ok(s) = profile(&c.replace("NaN", "nan"), "") {
                proptest::prop_assert!(s.prescale >= 3);
                proptest::prop_assert!(s.period_us() > 2000.0);
                proptest::prop_assert!(s.counts(1500.0) < 4096);
            }
        }
    }

    #[test]
    fn counts_follow_the_calibrated_oscillator() {
        let mut s = Pca9685Settings {
            rate_hz: 50.0,
            oscillator_hz: 25e6,
            i2c_hz: DEFAULT_I2C_HZ,
            prescale: 121,
            channels: vec![],
        };
        // Period 4096 * 122 / 25 MHz = 19.988 ms; 1500 µs = 307.4 counts.
        assert!((s.period_us() - 19_988.48).abs() < 0.01);
        assert_eq!(s.counts(1500.0), 307);
        assert_eq!(s.counts(0.0), 0);
        assert_eq!(s.counts(1e6), 4095);
        // A board whose oscillator runs 4 % fast needs 4 % more counts for the same pulse.
        s.oscillator_hz = 26e6;
        assert_eq!(s.counts(1500.0), 320);
    }
}
