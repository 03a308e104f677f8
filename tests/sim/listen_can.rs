//! `fapstream sim --listen can://vcan0` answering `fapstream stream --to can://vcan0?head=3`
//! (classic, then CAN FD, then CAN FD signed: `--keyfile K` and `keyfile=K` with one key
//! file), both the real binary, on a real Linux vcan bus. This kernel has no
//! PF_CAN, so the host test boots the throw-away VM of `../shared/reference/can-vm.md` once,
//! with the `fapstream` binary and its shared libraries copied in, and runs this test binary's
//! [`guest_listener_over_vcan`] there; a small model is trained on the host first and copied
//! in too, so the guest does not fit one under emulation.
//!
//! As in `tests/link/vcan.rs`: when the VM cannot start, the host test prints
//! `SKIPPED: <reason>` and passes; `FAPSTREAM_REQUIRE_VCAN=1` makes that a failure. The VM's
//! one-time setup is cached in `CANVM_CACHE`, by default `target/canvm-cache`.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::cli_support::{Running, fapstream_bin, fapstream_ok};
use crate::common::keys;
use crate::listen::{check_exchange, start_listener_with, stream_args};

use crate::can_vm::{self, GUEST_ENV};
const GUEST_TEST: &str = "listen_can::guest_listener_over_vcan";
const MODEL_ENV: &str = "FAPSTREAM_LISTEN_MODEL";
const OK_LINE: &str = "LISTEN-CAN-GUEST-OK";
const GUEST_BIN: &str = "/canvm/files/fapstream";
const GUEST_MODEL: &str = "/canvm/files/listen.model";

/// The shared libraries `ldd` lists for `bin` (the VM script copies those of the test binary
/// it runs, not those of files passed with `-f`), each with the real file it resolves to
/// (`-f` copies a symbolic link as a link, and the loader's is one).
fn shared_libraries(bin: &Path) -> Vec<(PathBuf, PathBuf)> {
    let Ok(out) = Command::new("ldd").arg(bin).output() else {
        return Vec::new();
    };
    String::from_utf8_lossy(&out.stdout)
        .split_whitespace()
        .filter(|w| w.starts_with('/'))
        .map(PathBuf::from)
        .filter_map(|p| Some((std::fs::canonicalize(&p).ok()?, p)))
        .collect()
}

#[test]
fn sim_listener_answers_stream_over_vcan_in_a_vm() {
    let Some(script) = can_vm::script() else {
        return;
    };
    // A small model (the built-in face, 2 people, a smile: 2.9 MB), trained here at native
    // speed: fitting the built-in face in the emulated guest took 240 s.
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let model = dir.path().join("listen.model");
    fapstream_ok(&[
        "dataset",
        "builtin",
        "--people",
        "2",
        "--expressions",
        "smile",
        "--out",
        data.to_str().unwrap(),
    ]);
    fapstream_ok(&[
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ]);
    let bin = fapstream_bin();
    let mut files = vec![
        format!("{}:{GUEST_BIN}", bin.display()),
        format!("{}:{GUEST_MODEL}", model.display()),
    ];
    files.extend(
        shared_libraries(&bin)
            .iter()
            .map(|(real, path)| format!("{}:{}", real.display(), path.display())),
    );
    can_vm::run_in_vm(
        &script,
        &can_vm::GuestRun {
            test: GUEST_TEST,
            ok_line: OK_LINE,
            report: "listen can",
            what: "the CAN listener test",
            files,
            env: vec![
                format!("FAPSTREAM_BIN={GUEST_BIN}"),
                format!("{MODEL_ENV}={GUEST_MODEL}"),
            ],
        },
    );
}

/// One exchange on vcan0: the bridge listening, the host streaming classic or FD frames;
/// both signing with the key file `key` if given.
fn exchange_on_vcan(fd: bool, key: Option<&Path>, model: &str) {
    let what = match (fd, key.is_some()) {
        (true, false) => "CAN FD",
        (false, false) => "classic CAN",
        (true, true) => "CAN FD signed",
        (false, true) => "classic CAN signed",
    };
    let key = key.map(|k| k.to_str().expect("a UTF-8 temp path"));
    let sim_args = key.map(|k| vec!["--keyfile", k]).unwrap_or_default();
    let sim = start_listener_with("can://vcan0", &sim_args);
    let to = format!(
        "can://vcan0?head=3{}{}",
        if fd { "&fd=1" } else { "" },
        key.map(|k| format!("&keyfile={k}")).unwrap_or_default()
    );
    let mut args = stream_args(&to);
    args.extend(["--model".to_string(), model.to_string()]);
    let mut host = Running::start(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let host = host.finish();
    let sim = sim.interrupt();
    // A vcan bus loses nothing. The emulated guest's clock misses ticks (about 100 of the
    // 200 frames in 2 s there), so fewer frames are asserted than on the host.
    let x = check_exchange(&host, &sim, what, 50, 0);
    if key.is_some() {
        let h = host.json(what);
        let s = sim.json(what);
        let device = &h["sinks"][0]["device"];
        assert_eq!(s["auth_rejected"], 0, "{what}: sim: {s}");
        assert_eq!(device["auth"]["bad_tag"], 0, "{what}: host: {h}");
        assert_eq!(device["auth"]["unsigned"], 0, "{what}: host: {h}");
        assert_eq!(device["unauthenticated_acks"], 0, "{what}: host: {h}");
    }
    println!("listen can: {what}: {x}");
}

/// The guest half: runs inside the VM only.
#[test]
#[ignore = "runs inside the CAN VM, started by sim_listener_answers_stream_over_vcan_in_a_vm"]
fn guest_listener_over_vcan() {
    if std::env::var_os(GUEST_ENV).is_none() {
        println!("SKIPPED: only inside the CAN VM ({GUEST_ENV} unset)");
        return;
    }
    let model = std::env::var(MODEL_ENV).expect("the model copied into the VM");
    exchange_on_vcan(false, None, &model);
    exchange_on_vcan(true, None, &model);
    let k = keys();
    exchange_on_vcan(true, Some(&k.head), &model);
    println!("{OK_LINE}");
}
