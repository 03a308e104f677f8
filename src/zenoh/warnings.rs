//! [`WarningLayer`]: Zenoh's own warnings and errors (a TLS handshake refused, an endpoint
//! that does not answer, a password refused) as `zenoh: ...` lines, so that a host says why
//! its head stays silent.
//!
//! Zenoh reports a failed connection only through `tracing`, on its own threads; the library
//! installs nothing (a global subscriber is a process-wide effect): a binary adds this layer
//! to its subscriber (`fapstream` does, in `main`). A line repeated word for word is written
//! once until another comes.

use std::io::Write;
use std::sync::Mutex;

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

/// The target of Zenoh's connector, which says a connection failed (and why: a refused
/// certificate, a refused password) only at debug level while it retries.
const CONNECTOR: &str = "zenoh::net::runtime::orchestrator";
/// The start of the connector's message for a failed connection.
const FAILED: &str = "Unable to connect";

/// Writes the `zenoh*` targets' warnings and errors, and the connector's "Unable to connect"
/// (a debug event: Zenoh retries in the background), to stderr as `zenoh: MESSAGE`.
#[derive(Debug, Default)]
pub struct WarningLayer {
    last: Mutex<String>,
}

impl WarningLayer {
    /// Whether events of `metadata` may be written: Zenoh's warnings and errors, and its
    /// connector's debug events (of which only failed connections are written).
    pub fn wants(metadata: &Metadata<'_>) -> bool {
        let target = metadata.target();
        let level = *metadata.level();
        (target.starts_with("zenoh") && level <= Level::WARN)
            || (target == CONNECTOR && level == Level::DEBUG)
    }

    /// The line for one event's message, or `None` when it repeats the last one (but for
    /// the connector's next retry delay).
    fn line(&self, message: &str) -> Option<String> {
        let what = message.split(". Retry in").next().unwrap_or(message);
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        if *last == what {
            return None;
        }
        last.clear();
        last.push_str(what);
        Some(format!("zenoh: {}", message.trim_end()))
    }
}

/// Collects an event's `message` field (and its other fields after it).
#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write as _;
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for WarningLayer {
    fn enabled(&self, metadata: &Metadata<'_>, _: Context<'_, S>) -> bool {
        WarningLayer::wants(metadata)
    }

    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        if !WarningLayer::wants(event.metadata()) {
            return;
        }
        let mut message = Message::default();
        event.record(&mut message);
        if *event.metadata().level() > Level::WARN && !message.0.starts_with(FAILED) {
            return;
        }
        if let Some(line) = self.line(&message.0) {
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_warning_is_written_once_until_another_comes() {
        let layer = WarningLayer::default();
        assert_eq!(layer.line("refused\n").as_deref(), Some("zenoh: refused"));
        assert_eq!(layer.line("refused\n"), None);
        assert!(layer.line("timeout").is_some());
        assert!(layer.line("refused\n").is_some());
        assert!(
            layer
                .line("Unable to connect! refused. Retry in 100ms.")
                .is_some()
        );
        assert_eq!(
            layer.line("Unable to connect! refused. Retry in 200ms."),
            None
        );
    }
}
