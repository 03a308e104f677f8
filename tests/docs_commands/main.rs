//! Every command in README.md and docs/*.md is run, so the docs cannot drift from the binary.
//!
//! The fenced blocks of each page are read by their class:
//!
//! | fence | what the test does |
//! |---|---|
//! | ```` ```sh ```` | each command (continuation lines joined, comments dropped) must have an entry in [`plans::PLANS`], which says how it is run; a command without one fails the test, and so does an entry no page uses |
//! | ```` ```sh shown ```` | commands that are not fapstream's (`ip link`, `udevadm`, `setcap`, `usermod`, `rustup`): listed as shown-not-run; a `fapstream` or `cargo run` line there fails the test |
//! | ```` ```text synopsis ```` | usage lines with placeholders: every `--flag` must be one the subcommand's `--help` lists |
//! | any other | must hold no `fapstream` or `cargo` command line |
//!
//! Commands run through the built binary (`CARGO_BIN_EXE_fapstream`) in one scratch directory
//! (with `examples/` linked in), in page order, each distinct command once. What cannot exist
//! here is substituted, as [`plans`] documents: every port on 127.0.0.1 / 0.0.0.0 becomes a
//! free one (the same for every command of a run), `/dev/ttyACM0` a pseudo-terminal served by
//! `fapstream sim --listen serial://...`, a missing device is refused cleanly, a Greta broker
//! or a Maestro are the tests that run those exact commands against a real ActiveMQ and an
//! emulated board.

#[path = "../cli_support/mod.rs"]
mod cli_support;
mod extract;
mod links;
mod plans;
mod run;
mod synopsis;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use extract::{Class, doc_files, read_blocks};

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every page the docs test reads, relative to the root.
fn pages() -> Vec<PathBuf> {
    doc_files(&root())
}

#[test]
fn every_fenced_command_has_a_plan_and_every_plan_a_command() {
    let mut problems = Vec::new();
    let mut used = BTreeSet::new();
    let mut shown = Vec::new();
    for page in pages() {
        for b in read_blocks(&root().join(&page)) {
            let at = |line: usize| format!("{}:{line}", page.display());
            match b.class {
                Class::Run => {
                    for (line, cmd) in &b.commands {
                        match plans::find(cmd) {
                            Some(_) => {
                                used.insert(cmd.clone());
                            }
                            None => problems.push(format!(
                                "{}: no test runs `{cmd}` (add it to tests/docs_commands/plans.rs)",
                                at(*line)
                            )),
                        }
                    }
                }
                Class::Shown => {
                    for (line, cmd) in &b.commands {
                        if extract::is_ours(cmd) {
                            problems.push(format!(
                                "{}: `{cmd}` is fapstream's: put it in a ```sh block, where it is run",
                                at(*line)
                            ));
                        }
                        shown.push(format!("{}: {cmd}", at(*line)));
                    }
                }
                Class::Synopsis => {}
                Class::Other(ref info) => {
                    for (line, cmd) in &b.commands {
                        if extract::is_ours(cmd) || cmd.starts_with("cargo ") {
                            problems.push(format!(
                                "{}: `{cmd}` is in a ```{info} block: mark the block sh, sh shown or text synopsis",
                                at(*line)
                            ));
                        }
                    }
                }
            }
        }
    }
    for p in plans::PLANS {
        if !used.contains(p.cmd) {
            problems.push(format!(
                "tests/docs_commands/plans.rs: `{}` is in no page any more: remove its entry",
                p.cmd
            ));
        }
    }
    println!("shown, not run ({}):", shown.len());
    for s in &shown {
        println!("  {s}");
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn every_link_names_a_file_and_a_heading_that_exist() {
    let mut cache = std::collections::HashMap::new();
    let problems: Vec<String> = pages()
        .iter()
        .flat_map(|p| links::broken(&root(), p, &mut cache))
        .collect();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn every_synopsis_flag_is_one_the_command_takes() {
    let mut problems = Vec::new();
    let mut helps = synopsis::Helps::default();
    for page in pages() {
        for b in read_blocks(&root().join(&page)) {
            if b.class != Class::Synopsis {
                continue;
            }
            for (line, cmd) in &b.commands {
                for p in helps.check(cmd) {
                    problems.push(format!("{}:{line}: {p}", page.display()));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn every_inline_command_names_a_subcommand_and_its_flags() {
    let mut problems = Vec::new();
    let mut helps = synopsis::Helps::default();
    let mut n = 0;
    for page in pages() {
        let text = std::fs::read_to_string(root().join(&page)).expect("the page");
        for (line, cmd) in extract::inline_commands(&text) {
            n += 1;
            for p in helps.check(&cmd) {
                problems.push(format!("{}:{line}: {p}", page.display()));
            }
        }
    }
    println!("{n} inline commands checked against --help");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn every_runnable_command_runs_as_the_docs_say() {
    let scratch = tempfile::tempdir().expect("a scratch directory");
    std::os::unix::fs::symlink(root().join("examples"), scratch.path().join("examples"))
        .expect("link examples/ into the scratch directory");
    let mut ctx = run::Ctx::new(scratch.path());
    let mut done = BTreeSet::new();
    let mut failures = Vec::new();
    for page in pages() {
        for b in read_blocks(&root().join(&page)) {
            if b.class != Class::Run {
                continue;
            }
            for (line, cmd) in &b.commands {
                if !done.insert(cmd.clone()) {
                    continue;
                }
                let Some(plan) = plans::find(cmd) else {
                    continue; // the first test names it
                };
                let at = format!("{}:{line}", page.display());
                let started = std::time::Instant::now();
                match ctx.perform(cmd, plan) {
                    Ok(what) => println!(
                        "ok   {at} ({:.1} s) {what}: {cmd}",
                        started.elapsed().as_secs_f64()
                    ),
                    Err(e) => {
                        println!("FAIL {at}: {cmd}\n{e}");
                        failures.push(format!("{at}: `{cmd}`:\n{e}"));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// `path` shown relative to the root.
pub fn shown(path: &Path) -> String {
    path.strip_prefix(root())
        .unwrap_or(path)
        .display()
        .to_string()
}
