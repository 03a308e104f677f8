//! The Xface player's TCP task protocol, as its sources define it (`XMLUtils::xmlify`,
//! `ServerThread`, `NotificationSenderThread`, `Notification.h`): the tasks a client sends
//! and the notifications the player answers with.
//!
//! - A task is `<task name="N" ownerId="O" taskId="T">` LF, one `<param>…</param>` LF per
//!   parameter, `</task>`, then one NUL byte.
//! - A notification is `<notify name="N" ownerId="O" taskId="T" status="S"/>` followed by
//!   two NUL bytes (the C string's own and the one `std::ends` added).
//! - On connect the player sends `CONNECTION_OK` whose ownerId is the client's id (its count
//!   of connected clients): the id every later task carries.

use std::fmt;

/// A notification's status code (`Notification.h`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskStatus {
    /// 0: not known (initial value; CONNECTION_OK carries it).
    Unknown,
    /// 1: the task was received and queued.
    Queued,
    /// 2: the task started.
    Started,
    /// 3: the task finished.
    Finished,
    /// 4: the task was discarded by an overriding task.
    Discarded,
    /// 5: in progress.
    InProgress,
    /// 6: waiting in the queue.
    InQueue,
    /// 7: the player could not parse or run the task.
    Error,
}

impl TaskStatus {
    /// The status of code `code`, if it is one of the 8 codes.
    pub fn from_code(code: u8) -> Option<TaskStatus> {
        use TaskStatus::*;
        [
            Unknown, Queued, Started, Finished, Discarded, InProgress, InQueue, Error,
        ]
        .get(usize::from(code))
        .copied()
    }

    /// The numeric code on the wire.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Whether the player took the task (queued or any later stage short of failure).
    pub fn accepted(self) -> bool {
        matches!(
            self,
            TaskStatus::Queued
                | TaskStatus::Started
                | TaskStatus::Finished
                | TaskStatus::InProgress
                | TaskStatus::InQueue
        )
    }
}

/// One notification from the player.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Notify {
    /// The task's name (`UPLOAD_FAP`, `CONNECTION_OK`, `ERROR`, ...).
    pub name: String,
    /// The owner (client) id.
    pub owner_id: u64,
    /// The task id it answers (0 for CONNECTION_OK and ERROR).
    pub task_id: u64,
    /// The status.
    pub status: TaskStatus,
}

/// Why a message from the player is not a notification we can read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum NotifyError {
    /// The message is not a `<notify .../>` element.
    #[error("not a <notify/> element: {0:?}")]
    NotNotify(String),
    /// An attribute is missing.
    #[error("notify without the `{0}` attribute")]
    Missing(&'static str),
    /// An attribute's value does not parse.
    #[error("notify attribute `{name}`: {value:?} is not {expected}")]
    Bad {
        /// The attribute.
        name: &'static str,
        /// Its value.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
}

/// The value of attribute `name` in the element text `xml` (double-quoted, as Xface
/// writes it).
fn attribute<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let mut rest = xml;
    while let Some(at) = rest.find(name) {
        let before_ok = at == 0 || rest.as_bytes()[at - 1].is_ascii_whitespace();
        let after = &rest[at + name.len()..];
        let after = after.trim_start();
        if before_ok && let Some(v) = after.strip_prefix('=') {
            let v = v.trim_start().strip_prefix('"')?;
            return v.find('"').map(|end| &v[..end]);
        }
        rest = &rest[at + name.len()..];
    }
    None
}

impl Notify {
    /// Parses one notification (the text between NUL separators).
    pub fn parse(text: &str) -> Result<Notify, NotifyError> {
        let t = text.trim();
        if !t.starts_with("<notify") || !t.ends_with("/>") {
            return Err(NotifyError::NotNotify(t.chars().take(80).collect()));
        }
        let get = |name: &'static str| attribute(t, name).ok_or(NotifyError::Missing(name));
        let number = |name: &'static str| -> Result<u64, NotifyError> {
            let v = get(name)?;
            v.parse().map_err(|_| NotifyError::Bad {
                name,
                value: v.to_string(),
                expected: "a whole number",
            })
        };
        let code = get("status")?;
        let status = code
            .parse::<u8>()
            .ok()
            .and_then(TaskStatus::from_code)
            .ok_or_else(|| NotifyError::Bad {
                name: "status",
                value: code.to_string(),
                expected: "a status code 0..=7",
            })?;
        Ok(Notify {
            name: unescape(get("name")?),
            owner_id: number("ownerId")?,
            task_id: number("taskId")?,
            status,
        })
    }

    /// The notification as the player writes it, with its two NUL bytes (for stand-ins).
    pub fn to_wire(&self) -> Vec<u8> {
        let mut out = format!(
            "<notify name=\"{}\" ownerId=\"{}\" taskId=\"{}\" status=\"{}\"/>",
            escape(&self.name),
            self.owner_id,
            self.task_id,
            self.status.code()
        )
        .into_bytes();
        out.extend_from_slice(&[0, 0]);
        out
    }
}

/// One task for the player.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Task {
    /// The task's name (`UPLOAD_FAP`, `RESUME_PLAYBACK`, ...).
    pub name: &'static str,
    /// The client id the player gave in CONNECTION_OK.
    pub owner_id: u64,
    /// This task's id (unique per connection).
    pub task_id: u64,
    /// The parameters (an uploaded file's whole text for UPLOAD_FAP).
    pub params: Vec<String>,
}

impl Task {
    /// The task as Xface's client writes it, ending with one NUL byte. Parameter text is
    /// XML-escaped (`&`, `<`, `>`), which a `.fap` body never needs but a name might.
    pub fn to_wire(&self) -> Vec<u8> {
        let mut s = format!(
            "<task name=\"{}\" ownerId=\"{}\" taskId=\"{}\">\n",
            self.name, self.owner_id, self.task_id
        );
        for p in &self.params {
            s.push_str("<param>");
            s.push_str(&escape(p));
            s.push_str("</param>\n");
        }
        s.push_str("</task>");
        let mut out = s.into_bytes();
        out.push(0);
        out
    }
}

impl fmt::Display for Task {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} #{}", self.name, self.task_id)
    }
}

/// XML text escaping of `&`, `<`, `>`, `"`.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
    out
}

/// The inverse of [`escape`] (plus `&apos;`).
pub fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Splits NUL-terminated messages off the front of `buf`: the complete ones are returned
/// (empty pieces between double NULs skipped), an unterminated tail stays in `buf`.
pub fn split_messages(buf: &mut Vec<u8>) -> Vec<String> {
    let Some(last) = buf.iter().rposition(|&b| b == 0) else {
        return Vec::new();
    };
    let done: Vec<u8> = buf.drain(..=last).collect();
    done.split(|&b| b == 0)
        .filter(|m| !m.iter().all(u8::is_ascii_whitespace))
        .map(|m| String::from_utf8_lossy(m).into_owned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_notification_round_trips_and_bad_ones_are_named() {
        let n = Notify {
            name: "UPLOAD_FAP".into(),
            owner_id: 2,
            task_id: 7,
            status: TaskStatus::Queued,
        };
        let mut wire = n.to_wire();
        wire.extend_from_slice(
            b"<notify name=\"X\" ownerId=\"1\" taskId=\"0\" status=\"9\"/>\0\0<no",
        );
        let msgs = split_messages(&mut wire);
        assert_eq!(wire, b"<no");
        assert_eq!(msgs.len(), 2);
        assert_eq!(Notify::parse(&msgs[0]), Ok(n));
        assert!(matches!(
            Notify::parse(&msgs[1]),
            Err(NotifyError::Bad { name: "status", .. })
        ));
        assert!(matches!(
            Notify::parse("<task/>"),
            Err(NotifyError::NotNotify(_))
        ));
        assert_eq!(
            Notify::parse("<notify name=\"A\" taskId=\"1\" status=\"1\"/>"),
            Err(NotifyError::Missing("ownerId"))
        );
    }

    #[test]
    fn a_task_is_written_as_xface_writes_it() {
        let t = Task {
            name: "UPLOAD_FAP",
            owner_id: 1,
            task_id: 3,
            params: vec!["2.1 a<b 25 1\n".into()],
        };
        assert_eq!(
            t.to_wire(),
            b"<task name=\"UPLOAD_FAP\" ownerId=\"1\" taskId=\"3\">\n<param>2.1 a&lt;b 25 1\n</param>\n</task>\0"
        );
    }
}
