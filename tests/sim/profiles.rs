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

const GOOD: &str = r#"name = "t"
head_id = 2
[[channel]]
name = "jaw"
fap = "open_jaw"
min = 1000
neutral = 1100
max = 1900
max_velocity = 2000
max_acceleration = 30000
[[channel]]
name = "brow"
terms = [{ fap = 31, weight = 0.5 }, { fap = "raise_r_i_eyebrow", weight = 0.5 }]
min = 1000
neutral = 1500
max = 2000
max_velocity = 2000
max_acceleration = 30000
"#;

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
    let e = err(&GOOD.replace("fap = \"open_jaw\"", "fap = \"open_mouth\""));
    assert!(e.starts_with("bad.toml: line 5:"), "{e}");
    assert!(
        e.contains("channel[0] (jaw).fap") && e.contains("unknown FAP"),
        "{e}"
    );
    let e = err(&GOOD.replace("fap = 31", "fap = 2"));
    assert!(
        e.contains("line 13:") && e.contains("terms[0].fap = 2"),
        "{e}"
    );
}

#[test]
fn min_above_max_names_field_and_line() {
    let e = err(&GOOD.replace("min = 1000\nneutral = 1100", "min = 1950\nneutral = 1100"));
    assert!(e.starts_with("bad.toml: line 6:"), "{e}");
    assert!(e.contains("min = 1950 is above max = 1900"), "{e}");
    let e = err(&GOOD.replace("neutral = 1100", "neutral = 2500"));
    assert!(
        e.contains("line 7:") && e.contains("neutral = 2500 is outside"),
        "{e}"
    );
}

#[test]
fn duplicate_channel_names_field_and_line() {
    let e = err(&GOOD.replace("name = \"brow\"", "name = \"jaw\""));
    assert!(e.starts_with("bad.toml: line 12:"), "{e}");
    assert!(e.contains("duplicate channel"), "{e}");
}

#[test]
fn unknown_key_names_it_and_its_line() {
    let e = err(&GOOD.replace(
        "max_velocity = 2000\nmax_acceleration = 30000\n[[channel]]",
        "max_velocity = 2000\nmax_acceleration = 30000\ncolour = \"red\"\n[[channel]]",
    ));
    assert!(e.contains("line 11:") && e.contains("colour"), "{e}");
    let e = err(&format!("speed = 3\n{GOOD}"));
    assert!(e.contains("line 1:") && e.contains("speed"), "{e}");
}

#[test]
fn other_bad_values_are_named() {
    let e = err(&GOOD.replace(
        "max_velocity = 2000\nmax_acceleration = 30000\n[[channel]]",
        "max_velocity = 0\nmax_acceleration = 30000\n[[channel]]",
    ));
    assert!(
        e.contains("line 9:") && e.contains("max_velocity = 0 must be > 0"),
        "{e}"
    );
    let e = err(&GOOD.replace("head_id = 2", "head_id = 300"));
    assert!(e.contains("line 2:") && e.contains("head_id = 300"), "{e}");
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
    let text = r#"name = "t"
[controller]
serial_timeout_ms = 500
device_number = 12

[[channel]]
name = "jaw"
fap = "open_jaw"
min = 1000
neutral = 1100
max = 1900
max_velocity = 2000
max_acceleration = 30000
controller = { channel = 5, speed = 40 }
"#;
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
