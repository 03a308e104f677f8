//! Calibration profiles: the examples load; bad ones are errors naming field and line.

use fapstream::head::Profile;

use crate::common::{by_name, head};

#[test]
fn example_heads_load() {
    let h12 = head("head12.toml");
    assert_eq!(h12.channels.len(), 12);
    let names: Vec<&str> = h12.channels.iter().map(|c| c.name.as_str()).collect();
    for n in [
        "jaw",
        "lip_corners",
        "upper_lip",
        "eyelids",
        "eye_yaw",
        "neck_pan",
        "neck_tilt",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    assert_eq!(h12.channels[0].config.terms.as_slice()[0].fap, 3);
    let h3 = head("head3.toml");
    assert_eq!(h3.channels.len(), 3);
    assert_eq!(h3.watchdog_timeout_ms, Some(150));
    assert!(h3.channels[2].config.inverted);
    assert!((h3.channels[1].servo.lag_s - 0.04).abs() < 1e-6);
}

/// The jaw channel of the test profiles (lines 3 to 10 of [`GOOD`]).
macro_rules! jaw_channel {
    () => {
        r#"[[channel]]
name = "jaw"
fap = "open_jaw"
min = 1000
neutral = 1100
max = 1900
max_velocity = 2000
max_acceleration = 30000
"#
    };
}

const GOOD: &str = concat!(
    "name = \"t\"\nhead_id = 2\n",
    jaw_channel!(),
    r#"[[channel]]
name = "brow"
terms = [{ fap = 31, weight = 0.5 }, { fap = "raise_r_i_eyebrow", weight = 0.5 }]
min = 1000
neutral = 1500
max = 2000
max_velocity = 2000
max_acceleration = 30000
"#
);

/// Checks that `text` is refused at `line` of `bad.toml`, saying each of `says`.
fn refused_at(text: &str, line: u32, says: &[&str]) {
    let e = err(text);
    assert!(e.starts_with(&format!("bad.toml: line {line}:")), "{e}");
    for s in says {
        assert!(e.contains(s), "{e}");
    }
}

fn err(text: &str) -> String {
    Profile::parse(text, "bad.toml", &by_name)
        .expect_err("profile should be refused")
        .to_string()
}

#[test]
fn a_good_profile_parses() {
    let p = Profile::parse(GOOD, "good.toml", &by_name).unwrap();
    assert_eq!(p.head_id, 2);
    assert_eq!(p.channels[1].config.terms.len(), 2);
}

#[test]
fn unknown_fap_names_field_and_line() {
    refused_at(
        &GOOD.replace("fap = \"open_jaw\"", "fap = \"open_mouth\""),
        5,
        &["channel[0] (jaw).fap", "unknown FAP"],
    );
    refused_at(
        &GOOD.replace("fap = 31", "fap = 2"),
        13,
        &["terms[0].fap = 2"],
    );
}

#[test]
fn min_above_max_names_field_and_line() {
    refused_at(
        &GOOD.replace("min = 1000\nneutral = 1100", "min = 1950\nneutral = 1100"),
        6,
        &["min = 1950 is above max = 1900"],
    );
    refused_at(
        &GOOD.replace("neutral = 1100", "neutral = 2500"),
        7,
        &["neutral = 2500 is outside"],
    );
}

#[test]
fn duplicate_channel_names_field_and_line() {
    refused_at(
        &GOOD.replace("name = \"brow\"", "name = \"jaw\""),
        12,
        &["duplicate channel"],
    );
}

#[test]
fn unknown_key_names_it_and_its_line() {
    refused_at(
        &GOOD.replace(
            "max_velocity = 2000\nmax_acceleration = 30000\n[[channel]]",
            "max_velocity = 2000\nmax_acceleration = 30000\ncolour = \"red\"\n[[channel]]",
        ),
        11,
        &["colour"],
    );
    refused_at(&format!("speed = 3\n{GOOD}"), 1, &["speed"]);
}

#[test]
fn other_bad_values_are_named() {
    refused_at(
        &GOOD.replace(
            "max_velocity = 2000\nmax_acceleration = 30000\n[[channel]]",
            "max_velocity = 0\nmax_acceleration = 30000\n[[channel]]",
        ),
        9,
        &["max_velocity = 0 must be > 0"],
    );
    refused_at(
        &GOOD.replace("head_id = 2", "head_id = 300"),
        2,
        &["head_id = 300"],
    );
    let e = err(&format!("{GOOD}servo = {{ lag_ms = -1 }}\n"));
    assert!(e.contains("servo.lag_ms = -1"), "{e}");
    let e = err("name = \"empty\"\n");
    assert!(e.contains("no [[channel]]"), "{e}");
    let e = err(&GOOD.replace("min = 1000\nneutral = 1500", "neutral = 1500"));
    assert!(e.contains("min"), "{e}");
}

#[test]
fn garbage_never_panics() {
    for text in [
        "[[channel]]\nname = 3",
        "\u{0}\u{1}",
        "channel = 5",
        "[[channel]]\n[[channel]]",
        "x = [[[[",
    ] {
        assert!(Profile::parse(text, "g.toml", &by_name).is_err());
    }
}

#[test]
fn controller_tables_are_kept_for_the_driver_with_their_lines() {
    let text = concat!(
        "name = \"t\"\n[controller]\nserial_timeout_ms = 500\ndevice_number = 12\n\n",
        jaw_channel!(),
        "controller = { channel = 5, speed = 40 }\n"
    );
    let p = Profile::parse(text, "c.toml", &by_name).unwrap();
    let c = p.controller.as_ref().expect("[controller] kept");
    assert_eq!(c.line(), 2);
    assert_eq!(c.int("serial_timeout_ms", 0..=60_000).unwrap(), Some(500));
    let e = c.check_keys(&["serial_timeout_ms"]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "c.toml: line 2: controller.device_number: unknown setting (expected one of: serial_timeout_ms)"
    );
    let ch = p.channels[0]
        .controller
        .as_ref()
        .expect("channel controller kept");
    assert_eq!(ch.line(), 14);
    assert_eq!(ch.int("channel", 0..=23).unwrap(), Some(5));
    let e = ch.int("speed", 0..=10).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("c.toml: line 14: channel[0] (jaw).controller.speed: 40 is outside"),
        "{e}"
    );
    // A profile without them has none.
    assert!(head("head3.toml").controller.is_none());
}
