//! [`Console`]: the demo's [`Observer`] for a terminal — report lines on standard output,
//! progress on standard error (an indicatif bar per stage on a terminal; one plain line per
//! stage otherwise, so a log is never garbled by redraws).

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use super::Observer;

/// Report lines on stdout, progress on stderr.
pub struct Console {
    tty: bool,
    bar: Option<ProgressBar>,
}

impl Default for Console {
    fn default() -> Self {
        Console::new()
    }
}

impl Console {
    /// A console that draws bars only when standard error is a terminal.
    pub fn new() -> Console {
        Console {
            tty: std::io::stderr().is_terminal(),
            bar: None,
        }
    }

    fn finish_bar(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

impl Observer for Console {
    fn line(&mut self, line: &str) {
        match &self.bar {
            Some(bar) => bar.suspend(|| println!("{line}")),
            None => println!("{line}"),
        }
    }

    fn stage(&mut self, what: &str, steps: u64) {
        self.finish_bar();
        if !self.tty {
            eprintln!("demo: {what}");
            return;
        }
        let bar = if steps == 0 {
            let b = ProgressBar::new_spinner();
            if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
                b.set_style(style);
            }
            b
        } else {
            let b = ProgressBar::new(steps);
            if let Ok(style) =
                ProgressStyle::with_template("{spinner} {msg} [{bar:32}] {pos}/{len} ({elapsed})")
            {
                b.set_style(style.progress_chars("=> "));
            }
            b
        };
        bar.set_message(what.to_string());
        bar.enable_steady_tick(Duration::from_millis(100));
        self.bar = Some(bar);
    }

    fn advance(&mut self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
        }
    }
}

impl Drop for Console {
    fn drop(&mut self) {
        self.finish_bar();
    }
}
