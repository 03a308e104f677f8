//! The live view in the browser (`--view 127.0.0.1:8080` on `stream`, `play`, `relay`, `sim`
//! and `trial`;
//! `fapstream view --from ADDR`): the face the stream is making, the heads that follow it,
//! the links' counters and the clock, live, with the control port's commands on the page.
//!
//! - [`ViewFace`]: the built-in face (or a `--mesh` OBJ in its vertex order) and the FAP
//!   layer's deformation ([`crate::fap::FapDeformer`]) that moves it, server side.
//! - [`ViewServer`]: axum on a thread of its own, bound to the address given; the page and
//!   its script are built into the binary (hand-written WebGL, no build step). Its sink
//!   (`view://HOST:PORT`, [`ViewServer::add_sink`]) leaves the newest frame in a slot that
//!   the page's WebSocket reads at its own pace: a slow or closed tab never backs up the
//!   stream or the clock.
//! - The page's commands (play with gamma and tau, neutral, e-stop, resume) are control-port
//!   request lines, answered by the control port's own parser and dispatcher
//!   ([`crate::engine::handle_line`]) through the stream's [`crate::engine::Controller`].

mod error;
mod face;
mod hub;
mod server;
mod simulated;
mod sink;
mod status;

pub use error::ViewError;
pub use face::{ABSENT, FRAME_HEADER, FRAME_MAGIC, MeshInfo, ViewFace};
pub use hub::ViewFigures;
pub use server::{IN_FLIGHT, STATUS_EVERY, ViewServer};
pub use simulated::{FIGURES_EVERY, HEAD_FIGURES_EVERY, HeadWatch, TrialReplay, listener_status};
/// The scheme of the view's sink.
pub const SCHEME: &str = "view";
pub use status::{ChannelRow, ClockLine, HeadRow, LinkRow, PageStatus};
