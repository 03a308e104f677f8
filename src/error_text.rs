//! An error's whole text, for the places that keep an error as a string (a sink's
//! `last_error`, a control-port reply, an error wrapped in another's message).
//!
//! The project's errors follow one rule: an error that has a cause returns it from
//! [`Error::source`] and does not repeat it in its own message, so a reporter that walks
//! the chain (the binary prints `anyhow`'s `{:#}`) says each cause once. Flattening such an
//! error with `to_string()` would drop its causes; [`chain`] keeps them.

use std::error::Error;

/// `error`'s message followed by each of its causes, joined by `": "` (as `anyhow`'s
/// `{:#}` prints them).
pub fn chain(error: &(dyn Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

#[cfg(test)]
mod tests {
    #[test]
    fn each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("key file k")]
        struct Outer(#[source] std::io::Error);
        let e = Outer(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "File exists",
        ));
        assert_eq!(super::chain(&e), "key file k: File exists");
    }
}
