//! The fenced blocks of a Markdown page and the commands in them.

use std::path::{Path, PathBuf};

/// What a fenced block is for, from its info string.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Class {
    /// ```` ```sh ````: commands the test runs.
    Run,
    /// ```` ```sh shown ````: commands that are not fapstream's, shown and not run.
    Shown,
    /// ```` ```text synopsis ````: usage lines, checked against `--help`.
    Synopsis,
    /// Anything else (its info string).
    Other(String),
}

/// One fenced block: its class and its commands, each with the line it starts on.
#[derive(Debug)]
pub struct Block {
    /// The block's class.
    pub class: Class,
    /// The commands, continuation lines joined and comments dropped.
    pub commands: Vec<(usize, String)>,
}

/// README.md and docs/*.md under `root`, relative to it, in a fixed order.
pub fn doc_files(root: &Path) -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| p.strip_prefix(root).expect("under the root").to_path_buf())
        .collect();
    docs.sort();
    let mut all = vec![PathBuf::from("README.md")];
    all.extend(docs);
    all
}

/// Whether `cmd` is one of fapstream's (the binary, or `cargo run` of it).
pub fn is_ours(cmd: &str) -> bool {
    cmd.starts_with("fapstream ") || cmd == "fapstream" || cmd.starts_with("cargo run")
}

/// The inline code spans of `text` (outside fenced blocks) that are fapstream command lines,
/// each with its line.
pub fn inline_commands(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        for (k, span) in line.split('`').enumerate() {
            if k % 2 == 1 && span.starts_with("fapstream ") {
                out.push((i + 1, span.to_string()));
            }
        }
    }
    out
}

/// The fenced blocks of the page at `path`.
pub fn read_blocks(path: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    blocks(&text)
}

/// The fenced blocks of `text`.
pub fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut open: Option<(Class, Vec<(usize, &str)>)> = None;
    for (i, line) in text.lines().enumerate() {
        let fence = line.trim_start().strip_prefix("```");
        match (&mut open, fence) {
            (None, Some(info)) => {
                let class = match info.trim() {
                    "sh" => Class::Run,
                    "sh shown" => Class::Shown,
                    "text synopsis" => Class::Synopsis,
                    other => Class::Other(other.to_string()),
                };
                open = Some((class, Vec::new()));
            }
            (Some(_), Some(_)) => {
                let (class, lines) = open.take().expect("an open block");
                out.push(Block {
                    class,
                    commands: commands(&lines),
                });
            }
            (Some((_, lines)), None) => lines.push((i + 1, line)),
            (None, None) => {}
        }
    }
    out
}

/// The commands of a block's lines: a line ending in `\` continues on the next; a synopsis's
/// indented lines continue the command above; `#` comments and blank lines are dropped.
fn commands(lines: &[(usize, &str)]) -> Vec<(usize, String)> {
    let mut out: Vec<(usize, String)> = Vec::new();
    let mut continuing = false;
    for &(n, raw) in lines {
        let line = strip_comment(raw);
        let trimmed = line.trim();
        let (body, more) = match trimmed.strip_suffix('\\') {
            Some(b) => (b.trim_end(), true),
            None => (trimmed, false),
        };
        let indented = raw.starts_with(' ') && !out.is_empty();
        if continuing || (indented && !body.is_empty()) {
            if let Some((_, cmd)) = out.last_mut()
                && !body.is_empty()
            {
                cmd.push(' ');
                cmd.push_str(body);
            }
        } else if !body.is_empty() {
            out.push((n, body.to_string()));
        }
        continuing = more;
    }
    out
}

/// `line` without a `#` comment (a `#` after whitespace, outside quotes).
pub fn strip_comment(line: &str) -> &str {
    let (mut single, mut double) = (false, false);
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match c {
            '\'' if !double => single = !single,
            '"' if !single => double = !double,
            '#' if !single && !double && prev.is_whitespace() => return &line[..i],
            _ => {}
        }
        prev = c;
    }
    line
}

/// `cmd` split as a POSIX shell splits words (single and double quotes, backslashes).
pub fn words(cmd: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut in_word = false;
    let mut chars = cmd.chars();
    let (mut single, mut double) = (false, false);
    while let Some(c) = chars.next() {
        match c {
            '\'' if !double => {
                single = !single;
                in_word = true;
            }
            '"' if !single => {
                double = !double;
                in_word = true;
            }
            '\\' if !single => {
                if let Some(n) = chars.next() {
                    word.push(n);
                    in_word = true;
                }
            }
            c if c.is_whitespace() && !single && !double => {
                if in_word {
                    out.push(std::mem::take(&mut word));
                    in_word = false;
                }
            }
            c => {
                word.push(c);
                in_word = true;
            }
        }
    }
    if in_word {
        out.push(word);
    }
    out
}

#[test]
fn blocks_join_continuations_and_drop_comments() {
    let page = "text\n```sh\nfapstream a \\\n    --b 'c # d'   # comment\nfapstream e\n```\n```sh shown\nsudo ip link set can0 up\n```\n";
    let b = blocks(page);
    assert_eq!(b.len(), 2);
    assert_eq!(b[0].class, Class::Run);
    assert_eq!(
        b[0].commands,
        vec![
            (3, "fapstream a --b 'c # d'".to_string()),
            (5, "fapstream e".to_string())
        ]
    );
    assert_eq!(b[1].class, Class::Shown);
    assert_eq!(
        inline_commands("run `fapstream ports` or `cargo x`\n```\n`fapstream no`\n```\n"),
        vec![(1, "fapstream ports".to_string())]
    );
    assert_eq!(
        words("fapstream say \"Hello, I\" --to 'loopback?profile=x'"),
        vec!["fapstream", "say", "Hello, I", "--to", "loopback?profile=x"]
    );
}
