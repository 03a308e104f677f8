//! The link-spec parser: clear errors naming key and value, never a panic.

use fapstream::sim::link::LinkSpec;
use proptest::prelude::*;

#[test]
fn the_issue_spec_parses_and_prints_back() {
    let s = "baud=115200,loss=0.2,ber=1e-4,reorder=0.05,drop_at=5s,restore_at=7s";
    let spec = LinkSpec::parse(s).unwrap();
    assert_eq!(LinkSpec::parse(&spec.to_string()).unwrap(), spec);
    let all = "can=fd,bitrate=1M,data_bitrate=2M,latency=2ms,jitter=500us,loss=0.01,ber=1e-6,\
               dup=0.01,reorder=0.02,reorder_delay=15ms,queue=3,drop_at=1s,restore_at=1.5s,\
               drop_at=3s,restore_at=4s";
    let spec = LinkSpec::parse(all).unwrap();
    assert_eq!(spec.outages.len(), 2);
    assert_eq!(spec.queue, 3);
    assert_eq!(LinkSpec::parse(&spec.to_string()).unwrap(), spec);
}

#[test]
fn bad_specs_name_the_key_and_value() {
    for (spec, needle) in [
        ("loss=2", "loss=2"),
        ("ber=-1e-4", "ber=-1e-4"),
        ("latency=10", "latency=10: give a unit"),
        ("jitter=abcms", "jitter=abcms"),
        ("wobble=3", "\"wobble\""),
        ("baud", "\"baud\": expected key=value"),
        ("can=flexray", "can=flexray"),
        ("bitrate=0", "bitrate=0"),
        ("drop_at=5s,restore_at=4s", "restore_at=4s"),
        ("queue=-1", "queue=-1"),
        ("baud=115200,bitrate=1M", "bitrate"),
    ] {
        let e = LinkSpec::parse(spec).expect_err(spec).to_string();
        assert!(e.contains(needle), "{spec}: {e}");
    }
}

proptest! {
    #[test]
    fn arbitrary_text_never_panics(s in ".{0,80}") {
        let _ = LinkSpec::parse(&s);
    }

    #[test]
    fn key_value_soup_never_panics_and_round_trips(
        parts in proptest::collection::vec(
            (prop::sample::select(vec!["baud", "can", "bitrate", "data_bitrate", "latency",
                "jitter", "loss", "ber", "dup", "reorder", "reorder_delay", "queue",
                "drop_at", "restore_at", "x"]),
             prop::sample::select(vec!["0", "1", "0.5", "1e-4", "115200", "1M", "5k", "fd",
                "classic", "5s", "250ms", "10us", "-1", "nan", "inf", "1e300s", ""])),
            0..8)
    ) {
        let s: Vec<String> = parts.iter().map(|(k, v)| format!("{k}={v}")).collect();
        if let Ok(spec) = LinkSpec::parse(&s.join(",")) {
            prop_assert_eq!(LinkSpec::parse(&spec.to_string()).unwrap(), spec);
        }
    }
}
