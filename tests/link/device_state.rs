//! The verdict on a device link (`sink::DeviceState`) from what the link saw: a stop for
//! the whole run is a refusal, a stop after streaming is not; refusals beat failed
//! signatures; silence says what was seen; only silence is excused by `--one-way`.

use fapstream::sink::{
    AckRefusal, AuthRejections, DeviceReport, DeviceState, LinkEvidence, Refusal, Silence, StopMode,
};

use super::common::device_hello;

fn link(ev: LinkEvidence) -> DeviceReport {
    DeviceReport {
        link: Some(ev),
        ..DeviceReport::default()
    }
}

fn adopted() -> DeviceReport {
    let mut d = link(LinkEvidence {
        head_id: Some(3),
        adopted: true,
        ..LinkEvidence::default()
    });
    d.hello = Some(device_hello(3));
    d.messages = 1;
    d
}

#[test]
fn a_stop_for_the_whole_run_is_a_refusal_a_stop_after_streaming_is_not() {
    let mut d = adopted();
    d.link.as_mut().unwrap().mode_reported(4);
    let s = DeviceState::judge(&d, false, 0).unwrap();
    assert_eq!(
        s,
        DeviceState::Refused {
            refusal: Refusal::Mode {
                mode: StopMode::EmergencyStop
            },
            signature_rejections: 0
        }
    );
    assert!(s.fails_run(true));
    let mut d = adopted();
    let ev = d.link.as_mut().unwrap();
    ev.mode_reported(1);
    ev.mode_reported(4);
    let s = DeviceState::judge(&d, false, 0).unwrap();
    match &s {
        DeviceState::Answered {
            identity, refusal, ..
        } => {
            assert_eq!(identity.as_ref().unwrap().head_id, 3);
            assert_eq!(identity.as_ref().unwrap().unique_id, "000000000000002a");
            assert_eq!(
                *refusal,
                Some(Refusal::Mode {
                    mode: StopMode::EmergencyStop
                })
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(!s.fails_run(false));
    assert!(s.to_string().contains("now in emergency stop"), "{s}");
}

#[test]
fn refusals_come_before_failed_signatures_and_silence_says_what_was_seen() {
    let mut d = link(LinkEvidence::default());
    d.auth = AuthRejections {
        bad_tag: 5,
        ..AuthRejections::default()
    };
    let s = DeviceState::judge(&d, false, 0).unwrap();
    assert!(matches!(s, DeviceState::FailsSignatures { rejected } if rejected.bad_tag == 5));
    assert!(
        s.fails_run(true),
        "--one-way does not excuse bad signatures"
    );
    d.link.as_mut().unwrap().refused(Refusal::Command {
        command: 2,
        result: AckRefusal::Unauthenticated,
        mode: 0,
        verified: false,
    });
    let s = DeviceState::judge(&d, false, 0).unwrap();
    assert!(
        matches!(
            s,
            DeviceState::Refused {
                signature_rejections: 5,
                ..
            }
        ),
        "{s:?}"
    );
    let d = link(LinkEvidence {
        port_unreachable: 7,
        ..LinkEvidence::default()
    });
    let s = DeviceState::judge(&d, true, 0).unwrap();
    assert_eq!(
        s,
        DeviceState::Silent {
            seen: Silence::PortUnreachable { count: 7 }
        }
    );
    assert!(s.fails_run(false) && !s.fails_run(true));
    let s = DeviceState::judge(&link(LinkEvidence::default()), true, 2).unwrap();
    assert_eq!(
        s,
        DeviceState::Silent {
            seen: Silence::LinkDown { reconnects: 2 }
        }
    );
    // Not a protocol link: no verdict.
    assert_eq!(DeviceState::judge(&DeviceReport::default(), false, 0), None);
}
