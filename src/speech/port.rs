//! `say` on the control port: `{"cmd":"say","text":"...","voice":"en","interrupt":false}`
//! synthesises the text through espeak-ng and hands its mouth to a running
//! [`Talking`](super::talking::Talking) through its [`Speaker`]: queued after the current
//! sentence, or replacing it with `"interrupt": true`. The reply names the utterance's
//! length and phones; a bad field is refused by name.

use std::sync::Arc;

use serde_json::{Map, Value, json};

use super::espeak::{self, EspeakError};
use super::mouth::{Mouth, MouthParams, MouthTable};
use super::talking::{SpeakError, Speaker};
use crate::engine::ExtraCommands;

/// Why a `say` request was refused.
#[derive(Debug, thiserror::Error)]
pub enum SayError {
    /// A field is missing, of the wrong type, or unknown.
    #[error("{0}")]
    Field(String),
    /// espeak-ng could not synthesise the text.
    #[error(transparent)]
    Espeak(#[from] EspeakError),
    /// The talking source did not take the utterance.
    #[error(transparent)]
    Speak(#[from] SpeakError),
}

/// What the control port's `say` needs: the speaker, the mouth's table and the voice.
#[derive(Clone, Debug)]
pub struct SayPort {
    /// Hands the utterance to the talking source.
    pub speaker: Speaker,
    /// The viseme table the mouth uses.
    pub table: MouthTable,
    /// The voice when a request names none.
    pub voice: String,
}

impl SayPort {
    /// Runs one `say` request whose fields (without `cmd`) are `obj`; the reply's fields.
    pub fn say(&self, mut obj: Map<String, Value>) -> Result<Value, SayError> {
        let field = |m: &str| SayError::Field(m.to_string());
        let text = match obj.remove("text") {
            Some(Value::String(t)) => t,
            _ => return Err(field("say needs \"text\": a string")),
        };
        let voice = match obj.remove("voice") {
            None => self.voice.clone(),
            Some(Value::String(v)) => v,
            Some(_) => return Err(field("\"voice\" must be a string")),
        };
        let interrupt = match obj.remove("interrupt") {
            None => false,
            Some(Value::Bool(b)) => b,
            Some(_) => return Err(field("\"interrupt\" must be true or false")),
        };
        if let Some(k) = obj.keys().next() {
            return Err(SayError::Field(format!("say takes no field {k:?}")));
        }
        let u = espeak::synthesise(&text, &voice)?;
        let ms = u.duration_ms();
        let mouth = Mouth::new(&u, self.table.clone(), MouthParams::default());
        self.speaker.say(mouth, interrupt)?;
        Ok(json!({ "duration_ms": ms, "interrupt": interrupt, "phones": u.phones.len() }))
    }

    /// The control port's extra commands: `say` through [`SayPort::say`].
    pub fn commands(self) -> ExtraCommands {
        Arc::new(move |cmd: &str, obj: Map<String, Value>| {
            (cmd == "say").then(|| self.say(obj).map_err(|e| e.to_string()))
        })
    }
}
