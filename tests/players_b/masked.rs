//! The masked-FAP policy per output, on real sample frames: through the library
//! ([`MaskedFill`]) and through the real binary (`fap convert --masked`, and a recording
//! sink's `masked=` while relaying a sample).

use std::path::{Path, PathBuf};

use fapstream::fap::masked::{MaskedFill, MaskedPolicy, lip_partner};
use fapstream::fap::text::{FapFile, read_fap_file};
use fapstream_protocol::FapValues;

use crate::cli_support::fapstream_ok;

fn sample(name: &str) -> Option<FapFile> {
    let p: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/fap-samples")
        .join(name);
    if !p.exists() {
        println!("SKIPPED: ../shared/data/fap-samples/{name} not found");
        return None;
    }
    Some(read_fap_file(&p).unwrap().file)
}

fn policy(text: &str) -> MaskedPolicy {
    text.parse().unwrap()
}

/// Xface's joy.fap with FAP 19 and 20 (the upper eyelids) left out of every odd frame:
/// `hold` writes the even frame's values there, `zero` writes 0, `none` leaves them off.
#[test]
fn hold_and_zero_fill_the_frames_a_sample_leaves_out() {
    let Some(joy) = sample("xface-new_joy.fap") else {
        return;
    };
    let frames: Vec<FapValues> = joy
        .values()
        .enumerate()
        .map(|(i, v)| {
            let mut v = *v;
            if i % 2 == 1 {
                v.mask.set(19, false);
                v.mask.set(20, false);
            }
            v
        })
        .collect();
    let run = |p: &str| -> Vec<FapValues> {
        let mut fill = MaskedFill::new(policy(p));
        frames.iter().map(|f| fill.apply(f)).collect()
    };
    let original: Vec<FapValues> = joy.values().copied().collect();
    let hold = run("hold");
    let zero = run("zero");
    let none = run("none");
    for i in (1..frames.len()).step_by(2) {
        for fap in [19, 20] {
            assert_eq!(hold[i].get(fap), original[i - 1].get(fap), "hold frame {i}");
            assert_eq!(zero[i].get(fap), Some(0), "zero frame {i}");
            assert_eq!(none[i].get(fap), None, "none frame {i}");
        }
        // What the frame sends is never touched.
        assert_eq!(hold[i].get(3), original[i].get(3));
        assert_eq!(zero[i].get(3), original[i].get(3));
    }
    // FAPs the file never animates (the eyebrows 31..=38) stay off under every policy.
    for f in hold.iter().chain(&zero) {
        assert!((31..=38).all(|n| f.get(n).is_none()));
    }
}

/// VREng's joy.fap moves both eyebrows and the outer lips: with the right side removed,
/// `mirror` writes the left side's values there; `lip` copies the outer lips to the inner.
#[test]
fn mirror_and_lip_copy_from_the_paired_faps_of_a_sample() {
    let Some(joy) = sample("vreng_joy.fap") else {
        return;
    };
    let twins = [
        (31, 32),
        (33, 34),
        (35, 36),
        (37, 38),
        (53, 54),
        (55, 56),
        (57, 58),
        (59, 60),
    ];
    let mut mirror = MaskedFill::new(policy("mirror"));
    let mut lip = MaskedFill::new(policy("lip"));
    for v in joy.values() {
        let mut left = *v;
        for (_, r) in twins {
            left.mask.set(r, false);
        }
        let m = mirror.apply(&left);
        for (l, r) in twins {
            assert_eq!(m.get(r), v.get(l), "FAP {r} from {l}");
        }
        let p = lip.apply(v);
        for outer in 51..=60 {
            let inner = lip_partner(outer).unwrap();
            assert_eq!(p.get(inner), v.get(outer), "FAP {inner} from {outer}");
        }
    }
    assert!(mirror.filled() > 0 && lip.filled() > 0);
}

/// The policy per output through the binary: `fap convert --masked lip` and a recording
/// sink's `?masked=lip` write the inner lips from the outer ones; without it they are off.
#[test]
fn each_output_takes_its_own_policy_through_the_binary() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/fap-samples/vreng_sad.fap");
    let Some(sad) = sample("vreng_sad.fap") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let converted = dir.path().join("lip.fap");
    fapstream_ok(&[
        "fap",
        "convert",
        p.to_str().unwrap(),
        converted.to_str().unwrap(),
        "--masked",
        "lip",
    ]);
    let f = read_fap_file(&converted).unwrap().file;
    for (a, b) in f.values().zip(sad.values()) {
        assert_eq!(a.get(4), b.get(51));
        assert_eq!(a.get(12), b.get(59));
    }
    // Two recordings of one relayed stream, one with the policy, one without.
    let with = dir.path().join("with.fap");
    let without = dir.path().join("without.fap");
    let from = format!("file://{}", p.display());
    fapstream_ok(&[
        "relay",
        "--from",
        &from,
        "--to",
        &format!("file://{}?masked=lip", with.display()),
        "--to",
        &format!("file://{}", without.display()),
        "--no-realtime",
    ]);
    let with = read_fap_file(&with).unwrap().file;
    let without = read_fap_file(&without).unwrap().file;
    assert_eq!(with.frames.len(), without.frames.len());
    assert!(!with.frames.is_empty());
    for (a, b) in with.values().zip(without.values()) {
        assert_eq!(b.get(4), None, "no policy: inner lips stay off");
        assert_eq!(a.get(4), b.get(51));
        assert_eq!(a.get(13), b.get(60));
    }
}

#[test]
fn a_bad_policy_is_refused_with_the_reason() {
    let out = crate::cli_support::fapstream(&[
        "stream",
        "--to",
        "file:///tmp/x.fap?masked=left",
        "--duration",
        "1s",
    ]);
    assert!(!out.status.success());
    let e = crate::cli_support::stderr(&out);
    assert!(e.contains("masked") && e.contains("left"), "{e}");
}
