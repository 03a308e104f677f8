//! Running a test of this test binary inside the throw-away CAN VM of
//! `../shared/reference/can-vm.md` (`../shared/tools/run-can-vm.sh`): this kernel has no
//! PF_CAN. When the VM cannot start (no script, no qemu obtainable, timeout) the host test
//! prints `SKIPPED: <reason>` and passes; `FAPSTREAM_REQUIRE_VCAN=1` makes that a failure. The
//! VM's one-time setup is cached in `CANVM_CACHE`, by default `target/canvm-cache`.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The environment variable set inside the VM, so the guest half of a test runs there only.
pub const GUEST_ENV: &str = "FAPSTREAM_CANVM_GUEST";

/// One run of a guest test in the VM.
pub struct GuestRun<'a> {
    /// The guest test's path in this test binary (`module::test_name`, run with `--ignored`).
    pub test: &'a str,
    /// The line the guest test prints when it passed (proof it ran).
    pub ok_line: &'a str,
    /// Lines of the guest's output containing this are echoed (the figures).
    pub report: &'a str,
    /// What is tested, for messages.
    pub what: &'a str,
    /// `HOST_PATH:GUEST_PATH` files copied into the VM (`-f`).
    pub files: Vec<String>,
    /// `NAME=VALUE` environment of the guest beyond [`GUEST_ENV`] (`-e`).
    pub env: Vec<String>,
}

/// Whether a VM that cannot start is a failure (`FAPSTREAM_REQUIRE_VCAN=1`).
fn required() -> bool {
    std::env::var("FAPSTREAM_REQUIRE_VCAN").is_ok_and(|v| v == "1")
}

/// Says SKIPPED with `reason`, or fails when the VM is required.
pub fn skip(reason: &str) {
    assert!(
        !required(),
        "FAPSTREAM_REQUIRE_VCAN=1 and the CAN VM could not run: {reason}"
    );
    println!("SKIPPED: {reason}");
}

/// The VM script, or `None` after saying SKIPPED.
pub fn script() -> Option<PathBuf> {
    let script = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/tools/run-can-vm.sh"
    ));
    if script.exists() {
        Some(script.to_path_buf())
    } else {
        skip(&format!("{} not found", script.display()));
        None
    }
}

/// Boots the VM once and runs `run.test` of this test binary in it; passes when it passed
/// there, says SKIPPED when the VM could not run, panics with its output when it failed.
pub fn run_in_vm(script: &Path, run: &GuestRun) {
    let cache = std::env::var_os("CANVM_CACHE")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target/canvm-cache"));
    let mut cmd = Command::new("bash");
    cmd.arg(script).args(["-t", "300"]);
    for f in &run.files {
        cmd.args(["-f", f]);
    }
    cmd.args(["-e", &format!("{GUEST_ENV}=1")]);
    for e in &run.env {
        cmd.args(["-e", e]);
    }
    let out = cmd
        .arg(std::env::current_exe().unwrap())
        .args([
            run.test,
            "--exact",
            "--ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("CANVM_CACHE", &cache)
        .stdin(Stdio::null())
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => return skip(&format!("cannot run bash {}: {e}", script.display())),
    };
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    match out.status.code() {
        Some(0) => {
            assert!(
                text.contains(run.ok_line),
                "the guest test did not run:\n{text}"
            );
            for line in text
                .lines()
                .filter_map(|l| l.find(run.report).map(|i| &l[i..]))
            {
                println!("{line}");
            }
        }
        Some(124) => skip("the CAN VM timed out"),
        Some(125) | None => skip(&format!(
            "the CAN VM could not start: {}",
            text.lines()
                .rfind(|l| l.contains("run-can-vm"))
                .unwrap_or("no reason given")
        )),
        Some(code) => panic!("{} failed inside the VM (exit {code}):\n{text}", run.what),
    }
}
