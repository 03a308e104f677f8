//! # fapstream
//!
//! Makes physical and virtual faces express emotion in real time. Data moves one way:
//!
//! ```text
//! face::Dataset --model::FaceModel::fit--> FaceModel --synthesise--> vertices
//!   --fap extraction--> FapValues (68 FAPs) --fapstream_protocol--> bytes on a link
//! ```
//!
//! - [`face`]: dense face data (meshes, sequences, datasets), their file formats, importers
//!   for real face models, and the built-in procedural face used when no data is given.
//! - [`model`]: the decomposable nonlinear generative model of Lee, Elgammal and Metaxas:
//!   unit-circle embedding, GRBF maps, asymmetric bilinear style split, synthesis, new-person
//!   fitting and the evaluation protocols.
//! - [`fap`]: MPEG-4 facial animation parameters: the 68-FAP table, FAPU, extraction from
//!   vertices, FAP-driven deformation, `.fap` text and `.fba` binary files.
//! - [`engine`]: real time: a fixed-rate clock thread, a performer mixing expression clips
//!   over the style's neutral face (feature-point fast path), a pipeline into per-sink
//!   bounded channels, and live control (Rust API and JSON over TCP).
//! - [`sink`]: where frames go, as the streaming pipeline sees it: [`sink::OutFrame`], the
//!   [`sink::Sink`] worker interface, [`sink::SinkHandle`] and a registry keyed by address
//!   scheme.
//! - [`link`]: the protocol links (UDP, serial, CAN, loopback) with their session, and
//!   `.fap`/`.fba` recordings, each a sink chosen by address.
//! - [`registry`]: the built-in schemes' registries, assembled above the layers that provide
//!   them.
//! - [`head`]: a head on the host: the calibration profile, the device core and a
//!   [`head::HeadDriver`] for the actuators behind it, run as a sink at the stream's rate.
//! - [`render`]: a small software rasteriser that draws meshes to PNG.
//! - [`sim`]: hardware-in-the-loop simulation: a faulty link, a head running the firmware's
//!   device core, and trials that measure what the head did.
//! - [`speech`]: talking heads: text (espeak-ng), `.pho` files and mouth cues to visemes,
//!   FAP 1 and jaw/lip FAPs, laid over the performer's expression in sync with the audio.
//! - [`demo`]: the main job end to end on the built-in default (`fapstream demo`), as a
//!   library.
//! - `view` (cargo feature `view`): the live view in the browser: the face deformed by the
//!   stream, the heads, the links and the clock, served over HTTP and a WebSocket.
//! - [`duration`]: the one grammar of durations (`10s`, `500ms`, `250us`) for options and
//!   specs.
//! - [`error_text`]: an error with its causes as one line, where an error is kept as text.
//! - [`fapstream_protocol`] (re-exported as [`protocol`]): the wire contract shared with
//!   device firmware.

#![warn(missing_docs, unreachable_pub)]

pub use fapstream_protocol as protocol;

pub mod demo;
pub mod duration;
pub mod engine;
pub mod error_text;
pub mod face;
pub mod fap;
pub mod head;
pub mod link;
pub mod model;
pub mod players;
pub mod ports;
pub mod registry;
pub mod render;
pub mod servo;
pub mod sim;
pub mod sink;
pub mod source;
pub mod speech;
#[cfg(feature = "view")]
pub mod view;
#[cfg(feature = "zenoh")]
pub mod zenoh;
