//! The demo's `index.html`: a plain static page showing every picture the demo wrote, each
//! with one line of explanation, by relative path (the directory can be moved or served).

use std::path::Path;

use super::DemoError;

/// One picture on the page.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// Its title.
    pub title: String,
    /// The file, relative to the page.
    pub file: String,
    /// One line of explanation.
    pub explanation: String,
}

/// `text` with `&`, `<`, `>` and `"` escaped for HTML.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// The page: a heading, the `summary` lines (the demo's report), every entry, and the
/// other `files` the demo left (file, what it is), linked.
pub fn render(entries: &[Entry], files: &[(&str, &str)], summary: &[String]) -> String {
    let mut html = String::from(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>fapstream demo</title>\n<style>\n\
         body { font-family: sans-serif; max-width: 1440px; margin: 2em auto; padding: 0 1em; color: #222; }\n\
         figure { margin: 2em 0; } img { max-width: 100%; border: 1px solid #ccc; }\n\
         figcaption { margin-top: 0.4em; } pre { background: #f4f4f4; padding: 1em; white-space: pre-wrap; overflow-wrap: anywhere; }\n\
         </style>\n</head>\n<body>\n<h1>fapstream demo</h1>\n\
         <p>The built-in face learned, a programme synthesised, streamed in real time and \
         recorded (<a href=\"demo.fap\">demo.fap</a>); the run's summary:</p>\n<pre>",
    );
    for line in summary {
        html.push_str(&escape(line));
        html.push('\n');
    }
    html.push_str("</pre>\n");
    for e in entries {
        html.push_str(&format!(
            "<figure>\n<h2>{}</h2>\n<a href=\"{file}\"><img src=\"{file}\" alt=\"{}\"></a>\n\
             <figcaption>{}</figcaption>\n</figure>\n",
            escape(&e.title),
            escape(&e.title),
            escape(&e.explanation),
            file = escape(&e.file),
        ));
    }
    if !files.is_empty() {
        html.push_str("<h2>The other files</h2>\n<ul>\n");
        for (file, what) in files {
            html.push_str(&format!(
                "<li><a href=\"{file}\">{file}</a>: {}</li>\n",
                escape(what),
                file = escape(file),
            ));
        }
        html.push_str("</ul>\n");
    }
    html.push_str("</body>\n</html>\n");
    html
}

/// Writes [`render`]'s page to `dir/index.html`.
pub fn write(
    dir: &Path,
    entries: &[Entry],
    files: &[(&str, &str)],
    summary: &[String],
) -> Result<(), DemoError> {
    let path = dir.join("index.html");
    std::fs::write(&path, render(entries, files, summary))
        .map_err(DemoError::io(format!("writing {}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_links_every_entry_and_escapes_text() {
        let entries = [Entry {
            title: "Fig. 1 <gamma>".into(),
            file: "fig1.png".into(),
            explanation: "a & b".into(),
        }];
        let html = render(
            &entries,
            &[("demo.fap", "the <recording>")],
            &["x < y".into()],
        );
        assert!(html.contains("<img src=\"fig1.png\""), "{html}");
        assert!(html.contains("Fig. 1 &lt;gamma&gt;"), "{html}");
        assert!(
            html.contains("a &amp; b") && html.contains("x &lt; y"),
            "{html}"
        );
        assert!(!html.contains("<gamma>"));
        assert!(
            html.contains("<a href=\"demo.fap\">demo.fap</a>: the &lt;recording&gt;"),
            "{html}"
        );
    }
}
