//! `--view ADDR` (on `stream`, `play` and `relay`) and `fapstream view --from ADDR`: the live
//! view in the browser ([`fapstream::view`]). This file only parses the options and attaches
//! the view's sink and server.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use fapstream::engine::{Controller, Pipeline};
use fapstream::sink::SinkRegistry;

use super::stream::{ClockArgs, print_summary, report_thread_setup, run_until_done};

/// The view's options, flattened into the commands that take `--view`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ViewArgs {
    /// Serve the live view in the browser on this address, e.g. 127.0.0.1:8080 (another
    /// host's address exposes the page and its control to that network).
    #[arg(long, value_parser = super::args::socket_addr)]
    pub view: Option<SocketAddr>,
    /// The mesh the view draws: an OBJ in the built-in face's vertex order (default: the
    /// built-in face).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
}

/// The view of one run, if `--view` was given; it serves until dropped.
#[derive(Debug, Default)]
pub struct Attached {
    #[cfg(feature = "view")]
    server: Option<fapstream::view::ViewServer>,
}

impl ViewArgs {
    /// Starts the view's server when `--view` was given and adds its sink to `registry` and
    /// `addresses` (before the pipeline starts).
    pub fn open(
        &self,
        registry: &mut SinkRegistry,
        addresses: &mut Vec<String>,
    ) -> anyhow::Result<Attached> {
        let Some(addr) = self.view else {
            return Ok(Attached::default());
        };
        #[cfg(feature = "view")]
        {
            use fapstream::view::{ViewFace, ViewServer};
            let face = match &self.mesh {
                Some(p) => ViewFace::from_obj(p)?,
                None => ViewFace::builtin()?,
            };
            let server = ViewServer::bind(addr, face).with_context(|| format!("--view {addr}"))?;
            server.add_sink(registry, addresses);
            eprintln!("view: {}", server.url());
            Ok(Attached {
                server: Some(server),
            })
        }
        #[cfg(not(feature = "view"))]
        {
            let _ = (registry, addresses, addr);
            anyhow::bail!("--view needs fapstream built with the `view` cargo feature")
        }
    }
}

impl Attached {
    /// Shows `pipeline`'s figures; with `controller`, the page's commands go through it.
    pub fn show(&self, pipeline: &Pipeline, controller: Option<&Controller>) {
        #[cfg(feature = "view")]
        if let Some(s) = &self.server {
            match controller {
                Some(c) => s.control(c),
                None => s.show_pipeline(pipeline.status_handle()),
            }
        }
        #[cfg(not(feature = "view"))]
        let _ = (pipeline, controller);
    }
}

/// Arguments of `fapstream view`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The source, as for `relay --from`: udp://HOST:PORT[?...], file://PATH.fap|.fba.
    #[arg(long)]
    pub from: String,
    /// Where the page is served (default 127.0.0.1:8080), and the mesh it draws.
    #[command(flatten)]
    pub view: ViewArgs,
    /// Frame rate (default: the recording's rate, 100 for a live source).
    #[arg(long)]
    pub fps: Option<f64>,
    /// Stop after this long (default: until Ctrl-C, or a recording's end).
    #[arg(long, value_parser = super::args::duration)]
    pub duration: Option<Duration>,
    /// Clock and output options.
    #[command(flatten)]
    pub clock: ClockArgs,
}

/// Runs `fapstream view`: the source into the view alone.
pub fn run(mut args: Args) -> anyhow::Result<()> {
    let opened = fapstream::registry::sources()
        .open(&args.from)
        .with_context(|| format!("--from {}", args.from))?;
    let fps = args.fps.or(opened.rate_hz).unwrap_or(100.0);
    let cfg = args.clock.config(fps, args.duration, "fapstream view");
    args.view.view.get_or_insert(SocketAddr::from(([127, 0, 0, 1], 8080)));
    let mut registry = SinkRegistry::empty();
    let mut addresses = Vec::new();
    let view = args.view.open(&mut registry, &mut addresses)?;
    let pipeline = Pipeline::start(opened.feed, &registry, &addresses, &cfg)?;
    report_thread_setup(&pipeline);
    view.show(&pipeline, None);
    let status = run_until_done(pipeline, || None);
    let _source = opened.handle.stop();
    print_summary(&status, args.clock.json)
}
