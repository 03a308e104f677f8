//! Random operation sequences against a head: any frames (any mask, any values including
//! i32 extremes), any channel targets (any f32), any sequence numbers, clocks that jump or
//! run backwards, any commands. Nothing panics (debug build: integer overflow would),
//! positions stay finite and inside the travel, speeds within the limit, and the counters
//! add up.

use fapstream_protocol::device::{
    ChannelConfig, DeviceCommand, FapTerm, FapTerms, Head, HeadConfig, Mode, SlewLimits,
    TravelRange,
};
use fapstream_protocol::{FapMask, FapValues};
use proptest::collection::vec;
use proptest::prelude::*;

#[derive(Clone, Debug)]
enum Op {
    Frame {
        seq: u16,
        mask: u128,
        values: Vec<i32>,
        dt_us: u32,
    },
    Tick {
        dt_us: u32,
    },
    Backwards {
        dt_us: u32,
    },
    Targets {
        seq: u16,
        first: usize,
        values: Vec<f32>,
        dt_us: u32,
    },
    Reset,
    Command(DeviceCommand),
    Crc,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (any::<u16>(), any::<u128>(), vec(any::<i32>(), 68), 0u32..200_000)
            .prop_map(|(seq, mask, values, dt_us)| Op::Frame { seq, mask, values, dt_us }),
        2 => (any::<u16>(), 0usize..6, vec(any::<f32>(), 0..6), 0u32..200_000)
            .prop_map(|(seq, first, values, dt_us)| Op::Targets { seq, first, values, dt_us }),
        1 => Just(Op::Reset),
        3 => (0u32..2_000_000).prop_map(|dt_us| Op::Tick { dt_us }),
        1 => (0u32..100_000).prop_map(|dt_us| Op::Backwards { dt_us }),
        1 => prop_oneof![
            Just(DeviceCommand::GoNeutral),
            Just(DeviceCommand::EmergencyStop),
            Just(DeviceCommand::Resume),
            any::<u32>().prop_map(|ms| DeviceCommand::SetWatchdogTimeout { ms }),
        ]
        .prop_map(Op::Command),
        1 => Just(Op::Crc),
    ]
}

fn calibration() -> [ChannelConfig; 3] {
    let lim = SlewLimits::new(800.0, 6000.0);
    let range = TravelRange::new(1000.0, 1400.0, 2000.0);
    let sum = FapTerms::new(&[
        FapTerm {
            fap: 5,
            weight: 0.25,
        },
        FapTerm {
            fap: 52,
            weight: -1.5,
        },
        FapTerm {
            fap: 68,
            weight: 3.0,
        },
        FapTerm {
            fap: 3,
            weight: 1e6,
        },
    ])
    .expect("four terms");
    [
        ChannelConfig::new(FapTerms::one(3), range, lim).with_gain(0.5),
        ChannelConfig::new(sum, range, lim).with_inverted(true),
        ChannelConfig::new(FapTerms::one(48), range, lim)
            .with_gain(-1e-3)
            .with_offset(0.0),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn random_operations_keep_every_invariant(ops in vec(op(), 1..80), start in any::<u64>()) {
        let cal = calibration();
        let mut h = Head::<4>::new(&cal, HeadConfig::default()).expect("valid");
        // Start anywhere, including near the end of the u64 clock.
        let mut now = start;
        for op in ops {
            match op {
                Op::Frame { seq, mask, values, dt_us } => {
                    now = now.saturating_add(u64::from(dt_us));
                    let mut f = FapValues {
                        mask: FapMask::from_bits(mask & FapMask::all().bits()).unwrap_or_default(),
                        ..FapValues::default()
                    };
                    for (slot, v) in f.values.iter_mut().zip(values) {
                        *slot = v;
                    }
                    h.apply(seq, now as u32, &f, now);
                }
                Op::Targets { seq, first, values, dt_us } => {
                    now = now.saturating_add(u64::from(dt_us));
                    h.apply_targets(seq, now as u32, first, &values, now);
                }
                Op::Reset => h.reset_sequence(),
                Op::Tick { dt_us } => {
                    now = now.saturating_add(u64::from(dt_us));
                    h.tick(now);
                }
                Op::Backwards { dt_us } => {
                    h.tick(now.saturating_sub(u64::from(dt_us)));
                }
                Op::Command(c) => {
                    let mode = h.command(c, now);
                    if c == DeviceCommand::EmergencyStop {
                        prop_assert_eq!(mode, Mode::EmergencyStop);
                    }
                }
                Op::Crc => h.note_crc_error(),
            }
            for (ch, cfg) in h.channels().iter().zip(&cal) {
                let p = ch.position();
                prop_assert!(p.is_finite() && p >= cfg.range.min && p <= cfg.range.max, "{ch:?}");
                let t = ch.target();
                prop_assert!(t.is_finite() && t >= cfg.range.min && t <= cfg.range.max, "{ch:?}");
                prop_assert!(ch.velocity().abs() <= cfg.limits.max_velocity * 1.0001, "{ch:?}");
                if h.mode() == Mode::EmergencyStop {
                    prop_assert_eq!(ch.velocity(), 0.0);
                }
            }
            let c = h.counters();
            prop_assert_eq!(
                c.frames_received,
                c.frames_applied + c.stale_dropped + c.duplicates_dropped
                    + c.ignored_estop + c.ignored_parked
            );
            let timeout = h.watchdog_timeout_us();
            prop_assert!((100_000..=60_000_000).contains(&timeout), "{timeout}");
        }
    }
}
