//! `--view ADDR` (on `stream`, `play`, `relay`, `sim`, `trial` and `demo`): the options that
//! attach the live view in the browser ([`fapstream::view`]) to a run, and the view's handle
//! for the run's figures. This file only parses the options and attaches the view's sink and
//! server.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use fapstream::engine::{Controller, Pipeline};
use fapstream::fap::FapValues;
use fapstream::model::FaceModel;
use fapstream::sim::listen::RealLinkStats;
use fapstream::sim::realtime::RealTimeSim;
use fapstream::sim::trial::TrialReport;
use fapstream::sink::SinkRegistry;

/// Where `--view` alone and `fapstream view` serve the page: this host only.
pub const DEFAULT_VIEW: &str = "127.0.0.1:8080";

/// The view's options, flattened into the commands that take `--view`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ViewArgs {
    /// Serve the live view in the browser on this address (`--view` alone: 127.0.0.1:8080;
    /// port 0 picks a free one, printed; another host's address exposes the page and its
    /// control to that network).
    #[arg(long, value_parser = view_addr, num_args = 0..=1,
          default_missing_value = DEFAULT_VIEW, value_name = "ADDR")]
    pub view: Option<SocketAddr>,
    /// The mesh the view draws: an OBJ in the built-in face's vertex order (default: the
    /// model's mean face with `--model`, else the built-in face).
    #[arg(long)]
    pub mesh: Option<PathBuf>,
}

/// `--view ADDR`: as the other socket options, and port 0 (a free port, printed).
fn view_addr(text: &str) -> Result<SocketAddr, super::args::SocketAddrError> {
    match text.trim().strip_suffix(":0") {
        Some(host) => super::args::socket_addr(&format!("{host}:1")).map(|mut a| {
            a.set_port(0);
            a
        }),
        None => super::args::socket_addr(text),
    }
}

/// The view of one run, if `--view` was given; it serves until dropped.
#[derive(Debug, Default)]
pub struct Attached {
    #[cfg(feature = "view")]
    server: Option<fapstream::view::ViewServer>,
    #[cfg(feature = "view")]
    watch: fapstream::view::HeadWatch,
    #[cfg(feature = "view")]
    replay: fapstream::view::TrialReplay,
}

impl ViewArgs {
    /// Starts the view's server when `--view` was given and adds its sink to `registry` and
    /// `addresses` (before the pipeline starts).
    pub fn open(
        &self,
        registry: &mut SinkRegistry,
        addresses: &mut Vec<String>,
    ) -> anyhow::Result<Attached> {
        self.open_with_model(registry, addresses, None)
    }

    /// As [`ViewArgs::open`]; without `--mesh`, the view draws `model`'s mean face (the
    /// model file and the model) when one is given.
    pub fn open_with_model(
        &self,
        registry: &mut SinkRegistry,
        addresses: &mut Vec<String>,
        model: Option<(&Path, &FaceModel)>,
    ) -> anyhow::Result<Attached> {
        let view = self.start(model)?;
        #[cfg(feature = "view")]
        if let Some(server) = &view.server {
            server.add_sink(registry, addresses);
        }
        #[cfg(not(feature = "view"))]
        let _ = (registry, addresses);
        Ok(view)
    }

    /// Starts the view's server when `--view` was given, fed by the program itself (`sim`,
    /// `trial`: no pipeline).
    pub fn open_alone(&self) -> anyhow::Result<Attached> {
        self.start(None)
    }

    fn start(&self, model: Option<(&Path, &FaceModel)>) -> anyhow::Result<Attached> {
        let Some(addr) = self.view else {
            return Ok(Attached::default());
        };
        #[cfg(feature = "view")]
        {
            use fapstream::view::{ViewFace, ViewServer};
            let face = match (&self.mesh, model) {
                (Some(p), _) => ViewFace::from_obj(p)?,
                (None, Some((path, m))) => {
                    ViewFace::from_model(m, format!("the mean face of {}", path.display()))?
                }
                (None, None) => ViewFace::builtin()?,
            };
            let server = ViewServer::bind(addr, face).map_err(|e| {
                let taken = matches!(&e, fapstream::view::ViewError::Bind { source, .. }
                    if source.kind() == std::io::ErrorKind::AddrInUse);
                let hint = if taken {
                    " (the port is taken: give another, or port 0 for a free one)"
                } else {
                    ""
                };
                anyhow::Error::new(e).context(format!("--view {addr}{hint}"))
            })?;
            eprintln!("view: {}", server.url());
            Ok(Attached {
                server: Some(server),
                ..Attached::default()
            })
        }
        #[cfg(not(feature = "view"))]
        {
            let _ = (addr, model);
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

    /// Whether a view is served.
    pub fn is_on(&self) -> bool {
        #[cfg(feature = "view")]
        return self.server.is_some();
        #[cfg(not(feature = "view"))]
        false
    }

    /// `sim --view`: shows the listening head's held FAPs and figures (call it often).
    pub fn watch_head(&mut self, link: &RealLinkStats, sim: &RealTimeSim) {
        #[cfg(feature = "view")]
        if let Some(s) = &self.server {
            self.watch.show(s, link, sim);
        }
        #[cfg(not(feature = "view"))]
        let _ = (link, sim);
    }

    /// `trial --view`: keeps the frame the host sends at `t_us` for the replay.
    pub fn record_trial_frame(&mut self, t_us: u64, values: &FapValues) {
        #[cfg(feature = "view")]
        if self.server.is_some() {
            self.replay.record(t_us, values);
        }
        #[cfg(not(feature = "view"))]
        let _ = (t_us, values);
    }

    /// `trial --view`: replays the trial on the page at real time (blocks that long).
    pub fn replay_trial(&self, report: &TrialReport) {
        #[cfg(feature = "view")]
        if let Some(s) = &self.server {
            eprintln!(
                "view: replaying the trial at real time ({:.1} s)",
                report.summary.duration_ms / 1e3
            );
            self.replay.play(s, report);
        }
        #[cfg(not(feature = "view"))]
        let _ = report;
    }
}
