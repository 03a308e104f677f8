//! [`ViewServer`]: the page, its script, the face's fixed parts, the engine's figures and the
//! control commands over HTTP, and the live vertex frames over a WebSocket, served by axum on
//! a thread of its own (a current-thread tokio runtime) that ends with the server.
//!
//! | path | what |
//! |---|---|
//! | `GET /` | the page (`assets/index.html`, built into the binary) |
//! | `GET /app.js` | its script: hand-written WebGL, plots and controls |
//! | `GET /mesh.json` | [`super::face::MeshInfo`]: triangles, colours, neutral face, feature points |
//! | `GET /status` | `{"status": PageStatus, "view": ViewFigures, "rate_hz": ..., "control": bool}` |
//! | `POST /control` | one request line of the control port; its reply ([`handle_line`]) |
//! | `GET /ws` | WebSocket: binary vertex frames ([`super::face`]) and text status messages |
//!
//! **The page never backs up the stream.** The sink only replaces the newest frame in a
//! `watch` slot. Each WebSocket client's task takes the newest frame when it changes,
//! deforms the face and sends it, with at most [`IN_FLIGHT`] frames the page has not yet
//! acknowledged (the page answers each frame with the text `a`); a page that reads slowly
//! gets fewer frames (the ones in between are skipped and counted), a page that never
//! reads gets none after the first few and costs nothing. A status message (`{"type":
//! "status", ...}`) goes at most every [`STATUS_EVERY`], under the same rule.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::thread::JoinHandle;
use std::time::Duration;

use axum::Router;
use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::{Value, json};

use super::SCHEME;
use super::error::ViewError;
use super::face::ViewFace;
use super::hub::{StatusSource, ViewFigures, ViewHub};
use super::sink::ViewSinkFactory;
use super::status::PageStatus;
use crate::engine::{Controller, MAX_LINE, StatusHandle, handle_line};
use crate::fap::FapValues;
use crate::sink::{SinkFactory, SinkRegistry};

/// Vertex frames a page may have unacknowledged before the newer ones wait (and are
/// replaced by newer still).
pub const IN_FLIGHT: u32 = 2;
/// How often a page is sent the engine's figures, at most.
pub const STATUS_EVERY: Duration = Duration::from_millis(200);
/// How long the server waits for open connections to end when it shuts down.
const CLOSE_WAIT: Duration = Duration::from_secs(1);

const INDEX_HTML: &str = include_str!("assets/index.html");
const APP_JS: &str = include_str!("assets/app.js");

/// A running view: its server thread and the hub its sink feeds.
pub struct ViewServer {
    hub: Arc<ViewHub>,
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for ViewServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewServer")
            .field("addr", &self.addr)
            .finish()
    }
}

#[derive(Clone)]
struct App {
    hub: Arc<ViewHub>,
    mesh_json: Arc<String>,
}

impl ViewServer {
    /// Listens on `addr` (give `127.0.0.1:PORT` unless other hosts must see the page; port 0
    /// picks a free one) and serves `face`.
    pub fn bind(addr: SocketAddr, face: ViewFace) -> Result<ViewServer, ViewError> {
        let listener =
            std::net::TcpListener::bind(addr).map_err(|source| ViewError::Bind { addr, source })?;
        let bound = listener
            .local_addr()
            .and_then(|a| listener.set_nonblocking(true).map(|()| a))
            .map_err(|source| ViewError::Bind { addr, source })?;
        let mesh_json = serde_json::to_string(&face.info())
            .map_err(|e| ViewError::Deformation(e.to_string()))?;
        let hub = Arc::new(ViewHub::new(face));
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_io()
            .enable_time()
            .build()
            .map_err(ViewError::Start)?;
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let app = App {
            hub: hub.clone(),
            mesh_json: Arc::new(mesh_json),
        };
        let thread = std::thread::Builder::new()
            .name("fapstream-view".into())
            .spawn(move || runtime.block_on(serve(listener, app, stop_rx)))
            .map_err(ViewError::Start)?;
        Ok(ViewServer {
            hub,
            addr: bound,
            stop: Some(stop_tx),
            thread: Some(thread),
        })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's URL.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The address of the sink that feeds this view (`view://HOST:PORT`).
    pub fn sink_address(&self) -> String {
        format!("{SCHEME}://{}", self.addr)
    }

    /// The factory of the sink that feeds this view (scheme `view`).
    pub fn factory(&self) -> Box<dyn SinkFactory> {
        Box::new(ViewSinkFactory {
            hub: self.hub.clone(),
        })
    }

    /// Registers this view's sink in `registry` and adds its address to `addresses`, so the
    /// pipeline started with them feeds the view.
    pub fn add_sink(&self, registry: &mut SinkRegistry, addresses: &mut Vec<String>) {
        registry.register(self.factory());
        addresses.push(self.sink_address());
    }

    /// Shows `pipeline`'s figures (no control: the page's commands are answered with an
    /// error, as the stream has no performer to command).
    pub fn show_pipeline(&self, pipeline: StatusHandle) {
        self.hub.set_status(StatusSource::Pipeline(pipeline));
    }

    /// Shows the figures of `controller`'s pipeline (with its performer's) and takes the
    /// page's commands through it, with a command queue of its own as each control-port
    /// client has ([`Controller::with_own_queue`]; the shared queue when none is free).
    pub fn control(&self, controller: &Controller) {
        self.hub
            .set_status(StatusSource::Controller(controller.clone()));
        let own = controller
            .with_own_queue()
            .unwrap_or_else(|_| controller.clone());
        self.hub.set_controller(Some(own));
    }

    /// Shows a frame that comes from elsewhere than a pipeline (`sim --view`, `trial
    /// --view`): as the sink does, it replaces the newest frame and never waits.
    pub fn offer(&self, values: &FapValues, tick: u64, rate_hz: f64) {
        if let Ok(mut r) = self.hub.rate_hz.lock() {
            *r = rate_hz;
        }
        self.hub.offer(*values, tick);
    }

    /// Shows figures published by the program (`sim --view`, `trial --view`) in place of a
    /// pipeline's, until the next call.
    pub fn publish(&self, status: PageStatus) {
        self.hub
            .set_status(StatusSource::Published(Box::new(status)));
    }

    /// The view's own counters.
    pub fn figures(&self) -> ViewFigures {
        self.hub.figures()
    }

    /// Closes every connection and stops the server thread.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        self.hub.closing.send_replace(true);
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.hub.set_controller(None);
        self.hub.set_status(StatusSource::None);
    }
}

impl Drop for ViewServer {
    fn drop(&mut self) {
        self.close();
    }
}

async fn serve(
    listener: std::net::TcpListener,
    app: App,
    stop: tokio::sync::oneshot::Receiver<()>,
) {
    let Ok(listener) = tokio::net::TcpListener::from_std(listener) else {
        return;
    };
    let router = Router::new()
        .route("/", get(index))
        .route("/index.html", get(index))
        .route("/app.js", get(app_js))
        .route("/mesh.json", get(mesh))
        .route("/status", get(status))
        .route("/control", post(control))
        .route("/ws", get(ws))
        .layer(DefaultBodyLimit::max(MAX_LINE))
        .with_state(app);
    let (stopped_tx, stopped_rx) = tokio::sync::watch::channel(false);
    let server = axum::serve(listener, router).with_graceful_shutdown(async move {
        let _ = stop.await;
        let _ = stopped_tx.send(true);
    });
    let mut stopped = stopped_rx;
    tokio::select! {
        _ = server => {}
        // Connections that do not end by themselves (a client that never reads) are cut.
        _ = async {
            let _ = stopped.wait_for(|s| *s).await;
            tokio::time::sleep(CLOSE_WAIT).await;
        } => {}
    }
}

async fn index() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        INDEX_HTML,
    )
        .into_response()
}

async fn app_js() -> Response {
    (
        [(header::CONTENT_TYPE, "text/javascript; charset=utf-8")],
        APP_JS,
    )
        .into_response()
}

async fn mesh(State(app): State<App>) -> Response {
    (
        [(header::CONTENT_TYPE, "application/json")],
        app.mesh_json.as_str().to_owned(),
    )
        .into_response()
}

fn status_value(hub: &ViewHub) -> Value {
    let rate = hub.rate_hz.lock().map(|r| *r).unwrap_or(0.0);
    json!({
        "type": "status",
        "rate_hz": rate,
        "status": hub.page_status(),
        "view": hub.figures(),
        "control": hub.controller().is_some(),
    })
}

async fn status(State(app): State<App>) -> Response {
    axum::Json(status_value(&app.hub)).into_response()
}

/// One control-port request line; the control port's reply (the same parser, validation
/// and dispatch: [`handle_line`]).
async fn control(State(app): State<App>, body: Bytes) -> Response {
    app.hub.counters.control_requests.fetch_add(1, Relaxed);
    let reply = match app.hub.controller() {
        Some(c) => {
            // Operator commands wait for the devices' answers: off the server's thread.
            let line = body.to_vec();
            tokio::task::spawn_blocking(move || handle_line(&c, &line))
                .await
                .unwrap_or_else(|_| json!({"ok": false, "error": "the command's task failed"}))
        }
        None => json!({
            "ok": false,
            "error": "this stream has no performer to command (the page controls `fapstream stream` only)",
        }),
    };
    axum::Json(reply).into_response()
}

async fn ws(State(app): State<App>, upgrade: WebSocketUpgrade) -> Response {
    upgrade.on_upgrade(move |socket| client(socket, app.hub))
}

/// One page: frames and status out, acknowledgements in (see the module doc).
async fn client(mut socket: WebSocket, hub: Arc<ViewHub>) {
    hub.counters.clients.fetch_add(1, Relaxed);
    let mut frames = hub.latest.subscribe();
    let mut closing = hub.closing.subscribe();
    let mut status_at = tokio::time::interval(STATUS_EVERY);
    status_at.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut scratch = Vec::new();
    let mut buffer = Vec::new();
    let mut in_flight = 0u32;
    let mut waiting = true; // a frame came that was not sent yet
    let mut last_tick: Option<u64> = None;
    loop {
        let can_send = in_flight < IN_FLIGHT;
        tokio::select! {
            biased;
            () = async { let _ = closing.wait_for(|c| *c).await; } => break,
            incoming = socket.recv() => match incoming {
                Some(Ok(Message::Text(t))) if t.as_str() == "a" => {
                    in_flight = in_flight.saturating_sub(1);
                }
                Some(Ok(Message::Close(_))) | Some(Err(_)) | None => break,
                Some(Ok(_)) => {}
            },
            changed = frames.changed(), if !waiting => {
                if changed.is_err() {
                    break;
                }
                waiting = true;
            },
            _ = std::future::ready(()), if waiting && can_send => {
                waiting = false;
                let latest = *frames.borrow_and_update();
                let Some(latest) = latest else { continue };
                if let Some(last) = last_tick
                    && latest.tick > last + 1
                {
                    hub.counters.frames_skipped.fetch_add(latest.tick - last - 1, Relaxed);
                }
                last_tick = Some(latest.tick);
                hub.face.write_frame(&latest.values, latest.tick, &mut scratch, &mut buffer);
                in_flight += 1;
                if socket.send(Message::Binary(Bytes::copy_from_slice(&buffer))).await.is_err() {
                    break;
                }
                hub.counters.frames_pushed.fetch_add(1, Relaxed);
            },
            _ = status_at.tick(), if can_send => {
                let text = status_value(&hub).to_string();
                in_flight += 1;
                if socket.send(Message::Text(text.into())).await.is_err() {
                    break;
                }
            },
        }
    }
    hub.counters.clients.fetch_sub(1, Relaxed);
}
