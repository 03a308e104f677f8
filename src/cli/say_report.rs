//! `fapstream say`'s report: the engine's summary with the speech's figures (the visemes
//! said, the WAV written, the lip-sync offset and the audio's fate), JSON on stdout with
//! `--json`.

use fapstream::speech::sync::SyncReport;
use fapstream::speech::timeline::Utterance;
use fapstream::speech::viseme;
use serde_json::{Value, json};

use super::Args;

/// What was said, for the report.
pub struct Said<'a> {
    /// The utterance said.
    pub utterance: &'a Utterance,
    /// Its lip-sync offset, when it has audio.
    pub sync: Option<&'a SyncReport>,
    /// The WAV written, if one was.
    pub wav: Option<&'a str>,
    /// Utterances begun in the run.
    pub utterances: u64,
    /// The audio's fate ([`super::super::say_audio::Played::report`]).
    pub audio: Value,
}

/// Prints the run's summary with the speech's figures (JSON on stdout with `--json`).
pub fn print(
    args: &Args,
    status: &fapstream::engine::EngineStatus,
    said: &Said<'_>,
) -> anyhow::Result<()> {
    let (u, sync, wav) = (said.utterance, said.sync, said.wav);
    let visemes: Vec<&str> = u
        .viseme_sequence()
        .into_iter()
        .map(viseme::viseme_name)
        .collect();
    let speech = json!({
        "duration_ms": u.duration_ms(),
        "phones": u.phones.len(),
        "words": u.words.len(),
        "visemes": visemes,
        "wav": wav,
        "lip_sync": sync,
        "lip_sync_target_ms": 40.0,
        "utterances_started": said.utterances,
        "audio": said.audio,
    });
    if args.clock.json {
        let mut v = serde_json::to_value(status)?;
        if let Value::Object(m) = &mut v {
            m.insert("speech".into(), speech);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    super::super::run::print_summary(status, false)?;
    println!(
        "said {} phones ({:.0} ms) as visemes {}",
        u.phones.len(),
        u.duration_ms(),
        visemes.join(" ")
    );
    if let Some(w) = wav {
        println!("wrote {w}");
    }
    if let Some(s) = sync {
        println!(
            "lip sync: mouth opening vs audio onset p50 {:.1} ms, max {:.1} ms over {} words ({} in connected speech, {} unmeasured; target 40 ms)",
            s.p50_ms,
            s.max_ms,
            s.offsets_ms.len(),
            s.connected,
            s.unmeasured
        );
    }
    Ok(())
}
