//! Clips played in turn, looping, in virtual time: the engine's [`Performer`] asked for the
//! frame at any growing time, so a clip looks in a trial (`fapstream trial --play`) exactly
//! as `stream --play` performs it (timing, ease ramps, hold, per-clip style).

use std::sync::Arc;

use crate::fap::{ExtractOptions, FapValues};
use crate::model::{FaceModel, Style};

use super::clip::ClipSpec;
use super::performer::{Performer, PerformerCommand, PerformerError, Repertoire};

/// Why clips could not be looped.
#[derive(Debug, thiserror::Error)]
pub enum ClipLoopError {
    /// A clip the repertoire refused.
    #[error("clip {expression}")]
    Clip {
        /// The clip's expression.
        expression: String,
        /// The repertoire's reason.
        #[source]
        source: PerformerError,
    },
    /// The style or the performer's stage could not be set up.
    #[error(transparent)]
    Performer(#[from] PerformerError),
}

/// The clips of a loop, each pass queued behind the one playing.
pub struct ClipLoop {
    repertoire: Repertoire,
    performer: Performer,
    clips: Vec<ClipSpec>,
}

impl ClipLoop {
    /// Checks every clip against `model` in `style` (a clip's own gamma and tau override the
    /// style's); none is played yet.
    pub fn new(
        model: FaceModel,
        style: Style,
        clips: Vec<ClipSpec>,
    ) -> Result<Self, ClipLoopError> {
        let repertoire = Repertoire::new(Arc::new(model), style, ExtractOptions::default())?;
        for clip in &clips {
            repertoire
                .clip(clip)
                .map_err(|source| ClipLoopError::Clip {
                    expression: clip.expression.clone(),
                    source,
                })?;
        }
        let performer = Performer::new(repertoire.stage()?);
        Ok(ClipLoop {
            repertoire,
            performer,
            clips,
        })
    }

    /// The FAPs at `t_us` (called with growing times). One pass of the clips is always
    /// queued behind the one playing, so each pass starts exactly when the last ended.
    pub fn frame(&mut self, t_us: u64) -> Result<FapValues, ClipLoopError> {
        let now_ns = t_us.saturating_mul(1000);
        if self.performer.state().queued() == 0 {
            let pass = self
                .clips
                .iter()
                .map(|c| {
                    self.repertoire
                        .clip(c)
                        .map_err(|source| ClipLoopError::Clip {
                            expression: c.expression.clone(),
                            source,
                        })
                })
                .collect::<Result<Vec<_>, _>>()?;
            self.performer
                .apply(PerformerCommand::Enqueue(pass), now_ns);
        }
        let mut v = FapValues::default();
        self.performer.frame(now_ns, &mut v);
        Ok(v)
    }
}
