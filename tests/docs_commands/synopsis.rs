//! Usage lines (```` ```text synopsis ````) checked against the binary's `--help`.

use std::collections::HashMap;
use std::process::Command;

/// The `--help` texts asked for so far, by subcommand path.
#[derive(Default)]
pub struct Helps {
    texts: HashMap<Vec<String>, Option<String>>,
}

impl Helps {
    /// The help of `fapstream PATH... --help`, or `None` when there is no such subcommand.
    fn help(&mut self, path: &[String]) -> Option<String> {
        self.texts
            .entry(path.to_vec())
            .or_insert_with(|| {
                let out = Command::new(env!("CARGO_BIN_EXE_fapstream"))
                    .args(path)
                    .arg("--help")
                    .output()
                    .expect("run fapstream --help");
                out.status
                    .success()
                    .then(|| String::from_utf8_lossy(&out.stdout).into_owned())
            })
            .clone()
    }

    /// What is wrong with the usage line `cmd`: a subcommand that does not exist, a flag its
    /// help does not list.
    pub fn check(&mut self, cmd: &str) -> Vec<String> {
        let words: Vec<&str> = cmd.split_whitespace().collect();
        if words.first() != Some(&"fapstream") {
            return Vec::new();
        }
        // `zenoh-router` and the `--control-zenoh` flag exist only in a build with `zenoh`.
        if !cfg!(feature = "zenoh") && cmd.contains("zenoh") {
            println!("not checked (built without the `zenoh` feature): {cmd}");
            return Vec::new();
        }
        // The subcommand path: leading words of lowercase letters and hyphens; `a|b|c` names
        // several subcommands (each is asked).
        let mut path = Vec::new();
        for w in &words[1..] {
            if w.starts_with('-')
                || !w
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c == '-' || c == '|')
            {
                break;
            }
            path.push(w.to_string());
        }
        let mut texts = Vec::new();
        while !path.is_empty() {
            let last = path.last().cloned().unwrap_or_default();
            let alternatives: Vec<String> = last.split('|').map(str::to_string).collect();
            let mut found = Vec::new();
            for alt in &alternatives {
                let mut p = path[..path.len() - 1].to_vec();
                p.push(alt.clone());
                if let Some(t) = self.help(&p) {
                    found.push(t);
                }
            }
            if found.len() == alternatives.len() {
                texts = found;
                break;
            }
            path.pop();
        }
        if texts.is_empty() {
            return vec![format!("`{cmd}`: no such fapstream subcommand")];
        }
        let mut problems = Vec::new();
        for flag in flags(cmd) {
            if !texts.iter().all(|t| lists_flag(t, &flag)) {
                problems.push(format!(
                    "`fapstream {} --help` does not list {flag} (in `{cmd}`)",
                    path.join(" ")
                ));
            }
        }
        problems
    }
}

/// The `--flags` a usage line names.
fn flags(cmd: &str) -> Vec<String> {
    let mut out = Vec::new();
    let b = cmd.as_bytes();
    let mut i = 0;
    while i + 2 < b.len() {
        let starts = b[i] == b'-'
            && b[i + 1] == b'-'
            && (i == 0 || !b[i - 1].is_ascii_alphanumeric() && b[i - 1] != b'-');
        if starts && b[i + 2].is_ascii_lowercase() {
            let end = (i + 2..b.len())
                .find(|&j| !(b[j].is_ascii_alphanumeric() || b[j] == b'-'))
                .unwrap_or(b.len());
            out.push(cmd[i..end].to_string());
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

/// Whether a help text lists `flag` as an option.
fn lists_flag(help: &str, flag: &str) -> bool {
    help.match_indices(flag).any(|(i, _)| {
        let after = help[i + flag.len()..].chars().next();
        !matches!(after, Some(c) if c.is_ascii_alphanumeric() || c == '-')
    })
}

#[test]
fn flags_are_found_in_a_usage_line() {
    assert_eq!(
        flags("fapstream render --data DIR [--person P] --out x.png"),
        vec!["--data", "--person", "--out"]
    );
    assert!(lists_flag("  --out <OUT>  Output", "--out"));
    assert!(!lists_flag("  --output <OUT>", "--out"));
}
