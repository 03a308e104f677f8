//! Every relative link of README.md and docs/*.md names a file that exists and, with a
//! `#fragment`, a heading of that page (GitHub's anchors: lower case, punctuation dropped,
//! spaces to hyphens).

use std::collections::{BTreeSet, HashMap};
use std::path::{Component, Path, PathBuf};

/// GitHub's anchor of a heading's text.
pub fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of the Markdown page at `path` (headings outside fenced blocks).
fn anchors(path: &Path) -> BTreeSet<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut fenced = false;
    let mut out = BTreeSet::new();
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced && line.starts_with('#') {
            out.insert(slug(line.trim_start_matches('#')));
        }
    }
    out
}

/// `path` with `.` and `..` resolved lexically.
fn normal(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// The broken links of `page` (relative to `root`), each described.
pub fn broken(
    root: &Path,
    page: &Path,
    cache: &mut HashMap<PathBuf, BTreeSet<String>>,
) -> Vec<String> {
    let text = std::fs::read_to_string(root.join(page)).expect("the page");
    let mut out = Vec::new();
    let mut rest = text.as_str();
    while let Some(i) = rest.find("](") {
        rest = &rest[i + 2..];
        let Some(end) = rest.find(')') else { break };
        let link = &rest[..end];
        rest = &rest[end..];
        if link.contains("://") || link.starts_with("mailto:") || link.contains(' ') {
            continue;
        }
        let (file, fragment) = link.split_once('#').unwrap_or((link, ""));
        let target = if file.is_empty() {
            page.to_path_buf()
        } else {
            normal(&page.parent().unwrap_or(Path::new("")).join(file))
        };
        let full = root.join(&target);
        if !full.exists() {
            out.push(format!(
                "{}: {link}: {} does not exist",
                page.display(),
                target.display()
            ));
            continue;
        }
        let is_md = target.extension().is_some_and(|x| x == "md");
        if !fragment.is_empty() && is_md {
            let known = cache
                .entry(target.clone())
                .or_insert_with(|| anchors(&full));
            if !known.contains(fragment) {
                out.push(format!(
                    "{}: {link}: no heading #{fragment} in {}",
                    page.display(),
                    target.display()
                ));
            }
        }
    }
    out
}

#[test]
fn slugs_follow_github() {
    assert_eq!(
        slug(" The model (`cargo bench --bench model`)"),
        "the-model-cargo-bench---bench-model"
    );
    assert_eq!(
        slug(" 5. A servo's neutral and limits"),
        "5-a-servos-neutral-and-limits"
    );
}
