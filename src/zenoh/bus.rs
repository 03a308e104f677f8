//! [`Bus`]: one Zenoh session on a thread of its own, shared by the links, sources and heads of
//! one configuration.
//!
//! Zenoh panics when called from a tokio current-thread runtime (the sinks' worker runtimes),
//! and closing a session blocks on Zenoh's own runtime; so only the bus thread touches the
//! session. Users hand it commands over a bounded channel: declare a publisher, subscriber or
//! queryable (answered at once), publish (never waits: a full channel drops the message and
//! says so), undeclare (when the user's [`Declared`] guard drops), and query. Messages that
//! arrive go to the subscriber's callback, on Zenoh's threads; callbacks must not block.
//! The thread closes the session and ends when the last [`Bus`] handle is dropped.

use std::collections::HashMap;
use std::sync::mpsc as std_mpsc;
use std::sync::{Arc, Mutex, Weak};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, TrySendError, bounded};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

use super::ZenohError;
use super::address::BusConfig;

/// Commands waiting for the bus thread, at most (publications beyond it are dropped).
const COMMAND_QUEUE: usize = 1024;

/// One message taken off the bus.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Delivery {
    /// The key it was published on.
    pub key: String,
    /// Its bytes.
    pub bytes: Vec<u8>,
    /// The publishing link's sender id (its attachment), when it sent one.
    pub sender: Option<u64>,
}

/// Called on Zenoh's threads for every message of a subscription; must not block.
pub type Deliver = Box<dyn Fn(Delivery) + Send + Sync>;

/// Answers one query: the query's payload in, the reply's bytes out. Runs on a thread of the
/// queryable's own, one query at a time, so it may take its time (up to [`QUERY_BACKLOG`]
/// queries wait; more are answered with an error at once).
pub type Answer = Box<dyn FnMut(&[u8]) -> Vec<u8> + Send>;

/// Queries waiting for their [`Answer`], at most.
pub const QUERY_BACKLOG: usize = 16;
/// The error reply of a query beyond [`QUERY_BACKLOG`].
const BUSY_REPLY: &[u8] = br#"{"ok":false,"error":"busy: too many queries waiting","busy":true}"#;

enum Command {
    Publisher(String, bool, std_mpsc::Sender<Result<u32, ZenohError>>),
    Subscriber(String, Deliver, std_mpsc::Sender<Result<u32, ZenohError>>),
    Queryable(String, Answer, std_mpsc::Sender<Result<u32, ZenohError>>),
    Put {
        id: u32,
        bytes: Vec<u8>,
        sender: u64,
    },
    Undeclare(u32),
    Get(GetRequest),
}

struct GetRequest {
    key: String,
    payload: Vec<u8>,
    timeout: Duration,
    reply: std_mpsc::Sender<Result<Replies, ZenohError>>,
}

/// The replies of a query, as they come ([`Bus::query`]).
pub struct Replies(zenoh::handlers::FifoChannelHandler<zenoh::query::Reply>);

impl std::fmt::Debug for Replies {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Replies")
    }
}

impl Replies {
    /// The next reply's bytes (an error reply's too, as `Err`), or `None` once every
    /// queryable has answered or the query's timeout has passed.
    pub fn next_reply(&self) -> Option<Result<Vec<u8>, Vec<u8>>> {
        let reply = self.0.recv().ok()?;
        Some(match reply.result() {
            Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
            Err(e) => Err(e.payload().to_bytes().into_owned()),
        })
    }
}

struct Inner {
    tx: Option<Sender<Command>>,
    thread: Option<JoinHandle<()>>,
    zid: String,
}

impl Drop for Inner {
    fn drop(&mut self) {
        // The thread ends when its channel closes; it closes the session first.
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A handle on one Zenoh session (cheap to clone; the session closes when the last clone
/// drops).
#[derive(Clone)]
pub struct Bus {
    inner: Arc<Inner>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").field("zid", &self.inner.zid).finish()
    }
}

/// A declared publisher, subscriber or queryable: undeclared when dropped.
#[derive(Debug)]
pub struct Declared {
    bus: Bus,
    id: u32,
}

impl Drop for Declared {
    fn drop(&mut self) {
        // A full queue at shutdown: the session's close undeclares it all the same.
        let _ = self.bus.send(Command::Undeclare(self.id));
    }
}

/// Why a publication was not handed to the session.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PutError {
    /// The bus thread is behind by its whole command queue (1024): the message is dropped.
    #[error("the zenoh bus is congested: message dropped")]
    Congested,
    /// The bus thread has ended.
    #[error("the zenoh bus thread has ended")]
    Gone,
}

impl Declared {
    /// Publishes `bytes` on this publisher, tagged with `sender` (never waits).
    pub fn put(&self, bytes: Vec<u8>, sender: u64) -> Result<(), PutError> {
        let tx = self.bus.inner.tx.as_ref().ok_or(PutError::Gone)?;
        match tx.try_send(Command::Put {
            id: self.id,
            bytes,
            sender,
        }) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => Err(PutError::Congested),
            Err(TrySendError::Disconnected(_)) => Err(PutError::Gone),
        }
    }
}

impl Bus {
    /// Opens a session with `config` on a new bus thread (waits until it is open).
    pub fn open(config: &BusConfig) -> Result<Bus, ZenohError> {
        let zconfig = config.to_zenoh()?;
        let (tx, rx) = bounded(COMMAND_QUEUE);
        let (opened_tx, opened_rx) = std_mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("fapstream-zenoh".into())
            .spawn(move || match zenoh::open(zconfig).wait() {
                Ok(session) => {
                    let _ = opened_tx.send(Ok(session.zid().to_string()));
                    run(session, rx);
                }
                Err(e) => {
                    let _ = opened_tx.send(Err(ZenohError::Open(e.to_string())));
                }
            })
            .map_err(|e| ZenohError::Open(format!("starting the bus thread: {e}")))?;
        let zid = match opened_rx.recv() {
            Ok(Ok(zid)) => zid,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => {
                let _ = thread.join();
                return Err(ZenohError::BusGone);
            }
        };
        Ok(Bus {
            inner: Arc::new(Inner {
                tx: Some(tx),
                thread: Some(thread),
                zid,
            }),
        })
    }

    /// The session's Zenoh id.
    pub fn zid(&self) -> &str {
        &self.inner.zid
    }

    fn send(&self, command: Command) -> Result<(), ZenohError> {
        let tx = self.inner.tx.as_ref().ok_or(ZenohError::BusGone)?;
        tx.send(command).map_err(|_| ZenohError::BusGone)
    }

    fn declare(
        &self,
        make: impl FnOnce(std_mpsc::Sender<Result<u32, ZenohError>>) -> Command,
    ) -> Result<Declared, ZenohError> {
        let (tx, rx) = std_mpsc::channel();
        self.send(make(tx))?;
        let id = rx.recv().map_err(|_| ZenohError::BusGone)??;
        Ok(Declared {
            bus: self.clone(),
            id,
        })
    }

    /// Declares a publisher on `key` (wildcards allowed): real-time priority, `express`
    /// (each message sent at once in a batch of its own) or batched under back-pressure,
    /// dropped rather than queued when the network is congested.
    pub fn publisher(&self, key: &str, express: bool) -> Result<Declared, ZenohError> {
        self.declare(|tx| Command::Publisher(key.to_string(), express, tx))
    }

    /// Subscribes to `key`; `deliver` gets every message (on Zenoh's threads).
    pub fn subscribe(&self, key: &str, deliver: Deliver) -> Result<Declared, ZenohError> {
        self.declare(|tx| Command::Subscriber(key.to_string(), deliver, tx))
    }

    /// Declares a queryable on `key`, answered by `answer` (on Zenoh's threads).
    pub fn queryable(&self, key: &str, answer: Answer) -> Result<Declared, ZenohError> {
        self.declare(|tx| Command::Queryable(key.to_string(), answer, tx))
    }

    /// Sends a query with `payload` to `key`; the replies come within `timeout`.
    pub fn query(
        &self,
        key: &str,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> Result<Replies, ZenohError> {
        let (tx, rx) = std_mpsc::channel();
        self.send(Command::Get(GetRequest {
            key: key.to_string(),
            payload,
            timeout,
            reply: tx,
        }))?;
        rx.recv().map_err(|_| ZenohError::BusGone)?
    }
}

/// What the bus thread holds (a subscriber or queryable only to be undeclared when dropped).
enum Entity {
    Publisher(zenoh::pubsub::Publisher<'static>),
    Subscriber(
        #[expect(dead_code, reason = "held until undeclared")] zenoh::pubsub::Subscriber<()>,
    ),
    Queryable(#[expect(dead_code, reason = "held until undeclared")] QueryableEntity),
}

/// A queryable and the thread answering its queries.
struct QueryableEntity {
    queryable: Option<zenoh::query::Queryable<()>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Drop for QueryableEntity {
    fn drop(&mut self) {
        self.queryable.take();
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Declares a queryable on `key` whose queries `answer` takes on a thread of its own.
fn declare_queryable(
    session: &zenoh::Session,
    key: &str,
    mut answer: Answer,
) -> Result<QueryableEntity, ZenohError> {
    let (tx, rx) = bounded::<zenoh::query::Query>(QUERY_BACKLOG);
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let thread_stop = stop.clone();
    let thread = std::thread::Builder::new()
        .name("fapstream-zenoh-query".into())
        .spawn(move || {
            while !thread_stop.load(std::sync::atomic::Ordering::Relaxed) {
                let Ok(query) = rx.recv_timeout(Duration::from_millis(50)) else {
                    continue;
                };
                let payload = query
                    .payload()
                    .map(|p| p.to_bytes().into_owned())
                    .unwrap_or_default();
                let reply = answer(&payload);
                let _ = query.reply(query.key_expr().clone(), reply).wait();
            }
        })
        .map_err(|e| declare_error("a queryable", key, e))?;
    let mut entity = QueryableEntity {
        queryable: None,
        stop,
        thread: Some(thread),
    };
    let queryable = session
        .declare_queryable(key.to_string())
        .callback(move |query| {
            if let Err(TrySendError::Full(query)) = tx.try_send(query) {
                let _ = query.reply(query.key_expr().clone(), BUSY_REPLY).wait();
            }
        })
        .wait()
        .map_err(|e| declare_error("a queryable", key, e))?;
    entity.queryable = Some(queryable);
    Ok(entity)
}

fn declare_error(what: &'static str, key: &str, e: impl std::fmt::Display) -> ZenohError {
    ZenohError::Declare {
        what,
        key: key.to_string(),
        reason: e.to_string(),
    }
}

/// The bus thread: runs commands until every handle is gone, then closes the session.
fn run(session: zenoh::Session, rx: Receiver<Command>) {
    let mut entities: HashMap<u32, Entity> = HashMap::new();
    let mut next_id = 0u32;
    let mut add = |entities: &mut HashMap<u32, Entity>, e: Entity| {
        next_id = next_id.wrapping_add(1);
        entities.insert(next_id, e);
        next_id
    };
    while let Ok(command) = rx.recv() {
        match command {
            Command::Put { id, bytes, sender } => {
                if let Some(Entity::Publisher(p)) = entities.get(&id) {
                    // Drop on congestion: a failed put is a lost message, as on UDP.
                    let _ = p
                        .put(bytes)
                        .attachment(sender.to_le_bytes().to_vec())
                        .wait();
                }
            }
            Command::Publisher(key, express, reply) => {
                let r = session
                    .declare_publisher(key.clone())
                    .priority(Priority::RealTime)
                    // Express: a batch each, never held back; a stall of Zenoh's sending
                    // task is absorbed by the real-time queue and the wait before a drop
                    // (BusConfig::to_zenoh).
                    .express(express)
                    .congestion_control(CongestionControl::Drop)
                    .wait()
                    .map(|p| add(&mut entities, Entity::Publisher(p)))
                    .map_err(|e| declare_error("a publisher", &key, e));
                let _ = reply.send(r);
            }
            Command::Subscriber(key, deliver, reply) => {
                let r = session
                    .declare_subscriber(key.clone())
                    .callback(move |sample| {
                        let sender = sample.attachment().and_then(|a| {
                            let b = a.to_bytes();
                            <[u8; 8]>::try_from(&b[..]).ok().map(u64::from_le_bytes)
                        });
                        deliver(Delivery {
                            key: sample.key_expr().as_str().to_string(),
                            bytes: sample.payload().to_bytes().into_owned(),
                            sender,
                        });
                    })
                    .wait()
                    .map(|s| add(&mut entities, Entity::Subscriber(s)))
                    .map_err(|e| declare_error("a subscriber", &key, e));
                let _ = reply.send(r);
            }
            Command::Queryable(key, answer, reply) => {
                let r = declare_queryable(&session, &key, answer)
                    .map(|q| add(&mut entities, Entity::Queryable(q)));
                let _ = reply.send(r);
            }
            Command::Undeclare(id) => {
                entities.remove(&id);
            }
            Command::Get(g) => {
                let r = session
                    .get(g.key.clone())
                    .payload(g.payload)
                    .timeout(g.timeout)
                    .wait()
                    .map(Replies)
                    .map_err(|e| ZenohError::Query {
                        key: g.key.clone(),
                        reason: e.to_string(),
                    });
                let _ = g.reply.send(r);
            }
        }
    }
    drop(entities);
    let _ = session.close().wait();
}

/// Sessions by configuration, so that links of one configuration share one (several heads on
/// one session). A session closes when its last user is gone.
#[derive(Default)]
pub struct BusPool {
    buses: Mutex<HashMap<BusConfig, Weak<Inner>>>,
}

impl std::fmt::Debug for BusPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("BusPool")
    }
}

/// The process's sessions by configuration: the sinks, sources, heads and control queryables
/// of one process that name the same bus parameters share one session (two sessions could
/// not both listen on one endpoint). Holds no session itself: each closes with its last user.
static SHARED: std::sync::LazyLock<BusPool> = std::sync::LazyLock::new(BusPool::default);

impl BusPool {
    /// The process's pool: sinks, sources, heads and control queryables of one process with
    /// the same bus parameters share one session (two could not listen on one endpoint).
    pub fn shared() -> &'static BusPool {
        &SHARED
    }

    /// The open session of `config`, or a new one.
    pub fn get(&self, config: &BusConfig) -> Result<Bus, ZenohError> {
        let mut buses = self.buses.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(inner) = buses.get(config).and_then(Weak::upgrade) {
            return Ok(Bus { inner });
        }
        let bus = Bus::open(config)?;
        buses.retain(|_, w| w.strong_count() > 0);
        buses.insert(config.clone(), Arc::downgrade(&bus.inner));
        Ok(bus)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_configuration_shares_one_session_until_its_last_user_goes() {
        let pool = BusPool::default();
        let config = BusConfig::listening("tcp/127.0.0.1:0");
        let a = pool.get(&config).unwrap();
        let b = pool.get(&config).unwrap();
        assert_eq!(a.zid(), b.zid());
        let other = pool.get(&BusConfig::listening("tcp/127.0.0.2:0")).unwrap();
        assert_ne!(a.zid(), other.zid());
        let zid = a.zid().to_string();
        drop((a, b));
        // Closed with its last user: the next get opens a new session.
        assert_ne!(pool.get(&config).unwrap().zid(), zid);
    }
}
