//! `asmc serve`: the runtime as a local network service for an AR client.
//!
//! * `POST /frame` — body: one PNG/JPEG frame; answer: the frame's
//!   detections, confirmed state and event (a [`FrameReply`]).
//! * `GET /ws` — WebSocket: binary messages are frames, text messages back
//!   are [`FrameReply`]s, `{"dropped": …}` notices and `{"error": …}`s.
//! * `GET /state`, `GET /health`, `GET /graph` (the runtime tables, for the
//!   client's display of the graph).
//!
//! Each client names its session with the `X-Asmc-Session` header or the
//! `session` query parameter (default `default`); a session owns its
//! tracker, so clients never see each other's state. Frames of a session
//! are processed in order by one worker; at most `queue` frames wait, and
//! under overload the oldest waiting frame is dropped and its sender told
//! (HTTP 429, or a `dropped` notice on the WebSocket). Memory is bounded by
//! sessions x queue x frame limit. Model sessions come from a pool because
//! `Session::run` needs `&mut`.

use super::backend::{Backend, DetectorPool};
use super::cli_args::ServeArgs;
use super::decode::{Detection, PostprocessConfig};
use super::events::FrameRecord;
use super::frames::{decode_frame, FrameError};
use super::pipeline::FramePipeline;
use super::preprocess::BoxXyxy;
use super::tables::RuntimeTables;
use super::tracker::Tracker;
use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{DefaultBodyLimit, Query, State};
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::future::Future;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, Notify};

/// The header naming the client's session.
pub const SESSION_HEADER: &str = "x-asmc-session";
/// The session used when a client names none.
pub const DEFAULT_SESSION: &str = "default";

/// Settings of a running server.
#[derive(Debug, Clone)]
pub struct ServeConfig {
    /// Largest accepted frame in bytes.
    pub max_frame_bytes: usize,
    /// Frames a session may have waiting.
    pub queue: usize,
    /// Most sessions kept at once.
    pub max_sessions: usize,
    /// When all sessions are taken, one idle for this long (no frames
    /// waiting or in the model, no open WebSocket) makes room for a new one.
    pub session_idle: Duration,
    /// Bearer token required on everything but `/health`.
    pub token: Option<String>,
    /// Detection thresholds.
    pub post: PostprocessConfig,
    /// Vote window override.
    pub window: Option<usize>,
    /// Vote agreement override.
    pub min_agreement: Option<f64>,
    /// Time a client has to send a request's headers, and again its body.
    pub request_timeout: Duration,
    /// A WebSocket without a complete message for this long is closed.
    pub ws_idle: Duration,
    /// HTTP connections served at once.
    pub max_connections: usize,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            max_frame_bytes: 8 * 1024 * 1024,
            queue: 2,
            max_sessions: 64,
            session_idle: Duration::from_secs(300),
            token: None,
            post: PostprocessConfig::default(),
            window: None,
            min_agreement: None,
            request_timeout: Duration::from_secs(10),
            ws_idle: Duration::from_secs(60),
            max_connections: 256,
        }
    }
}

/// One detection as a client sees it.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionOut {
    /// Class index.
    pub class: usize,
    /// State id.
    pub state: String,
    /// Score.
    pub conf: f32,
    /// Box in frame pixels.
    #[serde(rename = "box")]
    pub bbox: BoxXyxy,
}

/// The answer to one frame.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReply {
    /// The session the frame belonged to.
    pub session: String,
    /// The event line of the frame, as `asmc run` prints it.
    #[serde(flatten)]
    pub record: FrameRecord,
    /// All detections after NMS, strongest first.
    pub detections: Vec<DetectionOut>,
    /// Frames of this session dropped so far under overload.
    pub dropped_total: u64,
}

/// What became of a queued frame.
#[derive(Debug)]
enum Outcome {
    Done(Box<FrameReply>),
    Dropped { waiting: usize },
    BadFrame(String),
    Failed(String),
}

enum ReplyTo {
    Http(oneshot::Sender<Outcome>),
    Ws(mpsc::Sender<String>),
}

struct Job {
    bytes: Bytes,
    received: Instant,
    reply: ReplyTo,
}

struct Tracking {
    tracker: Tracker,
    pipeline: FramePipeline,
    first_frame: Option<Instant>,
}

/// What `/state` shows; kept apart from [`Tracking`] so that reading it
/// never waits for a frame in the model.
#[derive(Clone)]
struct Snapshot {
    confirmed: usize,
    lost: bool,
    last: Option<FrameRecord>,
}

/// One client's state: its tracker and its queue of waiting frames.
struct ClientSession {
    id: String,
    tracking: Mutex<Tracking>,
    snapshot: Mutex<Snapshot>,
    queue: Mutex<VecDeque<Job>>,
    wake: Notify,
    dropped: AtomicU64,
    processed: AtomicU64,
    last_active: Mutex<Instant>,
    busy: AtomicBool,
    sockets: AtomicUsize,
    closed: AtomicBool,
}

impl ClientSession {
    fn touch(&self) {
        *self.last_active.lock().unwrap_or_else(|p| p.into_inner()) = Instant::now();
    }

    /// Idle for at least `after`, or `None` while it has work or a socket.
    fn idle_for(&self, after: Duration) -> Option<Duration> {
        let waiting = !self
            .queue
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_empty();
        if waiting || self.busy.load(Ordering::Acquire) || self.sockets.load(Ordering::Acquire) > 0
        {
            return None;
        }
        let idle = self
            .last_active
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .elapsed();
        (idle >= after).then_some(idle)
    }
}

/// Shared state of the server.
pub struct ServerState {
    tables: Arc<RuntimeTables>,
    pool: Arc<DetectorPool>,
    config: ServeConfig,
    backend: &'static str,
    sessions: Mutex<BTreeMap<String, Arc<ClientSession>>>,
}

impl ServerState {
    /// State for a server over `pool`; `backend` is reported by `/health`.
    pub fn new(
        tables: Arc<RuntimeTables>,
        pool: Arc<DetectorPool>,
        config: ServeConfig,
        backend: &'static str,
    ) -> Arc<ServerState> {
        Arc::new(ServerState {
            tables,
            pool,
            config,
            backend,
            sessions: Mutex::new(BTreeMap::new()),
        })
    }

    /// The detector pool (tests hold a detector to simulate a busy model).
    pub fn pool(&self) -> &Arc<DetectorPool> {
        &self.pool
    }

    fn lock_sessions(&self) -> std::sync::MutexGuard<'_, BTreeMap<String, Arc<ClientSession>>> {
        self.sessions.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn existing_session(&self, id: &str) -> Option<Arc<ClientSession>> {
        self.lock_sessions().get(id).cloned()
    }

    /// The session `id`, created with its worker on first use.
    fn session(self: &Arc<Self>, id: &str) -> Result<Arc<ClientSession>, ApiError> {
        let mut sessions = self.lock_sessions();
        if let Some(s) = sessions.get(id) {
            return Ok(s.clone());
        }
        if sessions.len() >= self.config.max_sessions {
            let idlest = sessions
                .iter()
                .filter_map(|(k, s)| s.idle_for(self.config.session_idle).map(|d| (d, k.clone())))
                .max();
            if let Some((_, old)) = idlest {
                if let Some(s) = sessions.remove(&old) {
                    s.closed.store(true, Ordering::Release);
                    s.wake.notify_one();
                }
            }
        }
        if sessions.len() >= self.config.max_sessions {
            return Err(ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                format!(
                    "too many sessions ({}); reuse a session id",
                    self.config.max_sessions
                ),
            ));
        }
        let session = Arc::new(ClientSession {
            id: id.to_string(),
            tracking: Mutex::new(Tracking {
                tracker: Tracker::new(
                    self.tables.clone(),
                    self.config.window,
                    self.config.min_agreement,
                ),
                pipeline: FramePipeline::new(self.tables.num_classes(), self.config.post),
                first_frame: None,
            }),
            snapshot: Mutex::new(Snapshot {
                confirmed: self.tables.start,
                lost: false,
                last: None,
            }),
            queue: Mutex::new(VecDeque::new()),
            wake: Notify::new(),
            dropped: AtomicU64::new(0),
            processed: AtomicU64::new(0),
            last_active: Mutex::new(Instant::now()),
            busy: AtomicBool::new(false),
            sockets: AtomicUsize::new(0),
            closed: AtomicBool::new(false),
        });
        sessions.insert(id.to_string(), session.clone());
        tokio::spawn(session_worker(self.clone(), session.clone()));
        Ok(session)
    }

    /// Queues a frame, dropping the oldest waiting one when full. Never
    /// waits: the WebSocket loop calls it and must keep draining replies.
    fn enqueue(&self, session: &ClientSession, job: Job) {
        let dropped = {
            let mut q = session.queue.lock().unwrap_or_else(|p| p.into_inner());
            let dropped = if q.len() >= self.config.queue {
                q.pop_front().map(|old| (old, q.len() + 1))
            } else {
                None
            };
            q.push_back(job);
            dropped
        };
        session.touch();
        session.wake.notify_one();
        if let Some((old, waiting)) = dropped {
            let total = session.dropped.fetch_add(1, Ordering::Relaxed) + 1;
            match old.reply {
                ReplyTo::Http(tx) => {
                    let _ = tx.send(Outcome::Dropped { waiting });
                }
                // A full reply channel loses the notice, but `dropped_total`
                // in the next reply still tells.
                ReplyTo::Ws(tx) => {
                    let _ = tx.try_send(drop_notice(waiting, total));
                }
            }
        }
    }
}

fn drop_notice(waiting: usize, total: u64) -> String {
    serde_json::json!({
        "dropped": { "frames": 1, "total": total, "reason": dropped_reason(waiting) }
    })
    .to_string()
}

fn dropped_reason(waiting: usize) -> String {
    format!(
        "frame dropped: {waiting} newer frame(s) of this session were waiting; send frames no faster than they are processed"
    )
}

async fn deliver(reply: ReplyTo, outcome: Outcome, dropped_total: u64) {
    match reply {
        ReplyTo::Http(tx) => {
            // The client may have hung up; nothing to tell it then.
            let _ = tx.send(outcome);
        }
        ReplyTo::Ws(tx) => {
            let text = match outcome {
                Outcome::Done(r) => serde_json::to_string(&r),
                Outcome::Dropped { waiting } => Ok(drop_notice(waiting, dropped_total)),
                Outcome::BadFrame(e) | Outcome::Failed(e) => {
                    serde_json::to_string(&serde_json::json!({ "error": e }))
                }
            };
            if let Ok(text) = text {
                let _ = tx.send(text).await;
            }
        }
    }
}

/// Processes a session's frames in arrival order, one at a time.
async fn session_worker(state: Arc<ServerState>, session: Arc<ClientSession>) {
    while !session.closed.load(Ordering::Acquire) {
        let job = {
            let mut q = session.queue.lock().unwrap_or_else(|p| p.into_inner());
            let job = q.pop_front();
            // Set under the queue lock so eviction never sees an empty
            // queue and an idle worker while a frame changes hands.
            session.busy.store(job.is_some(), Ordering::Release);
            job
        };
        let Some(job) = job else {
            session.wake.notified().await;
            continue;
        };
        let st = state.clone();
        let se = session.clone();
        let bytes = job.bytes;
        let received = job.received;
        let outcome = tokio::task::spawn_blocking(move || process(&st, &se, &bytes, received))
            .await
            .unwrap_or_else(|e| Outcome::Failed(format!("frame processing panicked: {e}")));
        let total = session.dropped.load(Ordering::Relaxed);
        session.touch();
        session.busy.store(false, Ordering::Release);
        deliver(job.reply, outcome, total).await;
    }
}

fn process(
    state: &ServerState,
    session: &ClientSession,
    bytes: &[u8],
    received: Instant,
) -> Outcome {
    let image = match decode_frame(bytes) {
        Ok(i) => i,
        Err(e) => return Outcome::BadFrame(e.to_string()),
    };
    // The detector first: waiting for it must not hold the session's lock.
    let mut detector = state.pool.checkout();
    let mut tracking = session.tracking.lock().unwrap_or_else(|p| p.into_inner());
    let t = &mut *tracking;
    let prev = t.tracker.prev_state_one_hot();
    let dets = match t.pipeline.detect(&mut detector, &image, &prev) {
        Ok(d) => d,
        Err(e) => return Outcome::Failed(e.to_string()),
    };
    drop(detector);
    let first = *t.first_frame.get_or_insert(received);
    let t_ms = (received.duration_since(first).as_secs_f64() * 10_000.0).round() / 10.0;
    let record = t
        .tracker
        .step(dets.first().map(|d| (d.class, d.conf)), t_ms);
    *session.snapshot.lock().unwrap_or_else(|p| p.into_inner()) = Snapshot {
        confirmed: t.tracker.confirmed(),
        lost: t.tracker.is_lost(),
        last: Some(record.clone()),
    };
    session.processed.fetch_add(1, Ordering::Relaxed);
    Outcome::Done(Box::new(FrameReply {
        session: session.id.clone(),
        record,
        detections: dets
            .iter()
            .map(|d| detection_out(&state.tables, d))
            .collect(),
        dropped_total: session.dropped.load(Ordering::Relaxed),
    }))
}

fn detection_out(tables: &RuntimeTables, d: &Detection) -> DetectionOut {
    DetectionOut {
        class: d.class,
        state: tables
            .class(d.class)
            .map_or_else(|| format!("#{}", d.class), |c| c.state.clone()),
        conf: d.conf,
        bbox: d.bbox,
    }
}

/// An error answer: a status and a reason, as `{"error": reason}`.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    reason: String,
}

impl ApiError {
    fn new(status: StatusCode, reason: impl Into<String>) -> Self {
        ApiError {
            status,
            reason: reason.into(),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (
            self.status,
            Json(serde_json::json!({ "error": self.reason })),
        )
            .into_response()
    }
}

type Params = Query<BTreeMap<String, String>>;

fn authorize(state: &ServerState, headers: &HeaderMap, params: &Params) -> Result<(), ApiError> {
    let Some(expected) = &state.config.token else {
        return Ok(());
    };
    // Browsers cannot set headers on a WebSocket, hence `access_token`.
    let given = headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .or_else(|| params.get("access_token").map(String::as_str));
    match given {
        Some(g) if constant_time_eq(g.as_bytes(), expected.as_bytes()) => Ok(()),
        Some(_) => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "wrong bearer token",
        )),
        None => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "missing `Authorization: Bearer <token>`",
        )),
    }
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn session_id(headers: &HeaderMap, params: &Params) -> Result<String, ApiError> {
    let id = match headers.get(SESSION_HEADER) {
        Some(v) => v
            .to_str()
            .map_err(|_| ApiError::new(StatusCode::BAD_REQUEST, "session id is not text"))?
            .to_string(),
        None => params
            .get("session")
            .cloned()
            .unwrap_or_else(|| DEFAULT_SESSION.to_string()),
    };
    let ok = !id.is_empty()
        && id.len() <= 64
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_' || b == b'.');
    if ok {
        Ok(id)
    } else {
        Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            "session id must be 1-64 characters of letters, digits, `-`, `_` or `.`",
        ))
    }
}

/// The request body, refused when it is declared or turns out larger than
/// a frame may be, and cut off when it arrives too slowly (a slow upload
/// must not hold a connection for ever).
async fn read_body(
    config: &ServeConfig,
    headers: &HeaderMap,
    body: axum::body::Body,
) -> Result<Bytes, ApiError> {
    let limit = config.max_frame_bytes;
    let too_large = || {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("frame exceeds the limit of {limit} bytes"),
        )
    };
    let declared = headers
        .get(axum::http::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    let read = async {
        let mut body = body;
        let mut buf: Vec<u8> = Vec::with_capacity(declared.map_or(0, |n| n as usize));
        while let Some(frame) = std::future::poll_fn(|cx| {
            axum::body::HttpBody::poll_frame(std::pin::Pin::new(&mut body), cx)
        })
        .await
        {
            let frame = frame.map_err(|e| {
                ApiError::new(
                    StatusCode::BAD_REQUEST,
                    format!("cannot read the frame: {e}"),
                )
            })?;
            if let Ok(data) = frame.into_data() {
                if buf.len() + data.len() > limit {
                    return Err(too_large());
                }
                buf.extend_from_slice(&data);
            }
        }
        Ok(Bytes::from(buf))
    };
    tokio::time::timeout(config.request_timeout, read)
        .await
        .unwrap_or_else(|_| {
            Err(ApiError::new(
                StatusCode::REQUEST_TIMEOUT,
                format!(
                    "the frame did not arrive within {} s",
                    config.request_timeout.as_secs_f64()
                ),
            ))
        })
}

/// A quick check before a frame takes a queue slot; the full decode runs
/// in the worker.
fn precheck(bytes: &[u8], limit: usize) -> Result<(), ApiError> {
    if bytes.len() > limit {
        return Err(ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "frame of {} bytes exceeds the limit of {limit} bytes",
                bytes.len()
            ),
        ));
    }
    match image::guess_format(bytes) {
        Ok(image::ImageFormat::Png | image::ImageFormat::Jpeg) => Ok(()),
        _ => Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            FrameError::UnknownFormat(if bytes.is_empty() {
                ": empty body".into()
            } else {
                String::new()
            })
            .to_string(),
        )),
    }
}

async fn post_frame(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
    body: axum::body::Body,
) -> Result<Json<FrameReply>, ApiError> {
    authorize(&state, &headers, &params)?;
    let id = session_id(&headers, &params)?;
    let bytes = read_body(&state.config, &headers, body).await?;
    precheck(&bytes, state.config.max_frame_bytes)?;
    let session = state.session(&id)?;
    let (tx, rx) = oneshot::channel();
    state.enqueue(
        &session,
        Job {
            bytes,
            received: Instant::now(),
            reply: ReplyTo::Http(tx),
        },
    );
    match rx.await {
        Ok(Outcome::Done(r)) => Ok(Json(*r)),
        Ok(Outcome::Dropped { waiting }) => Err(ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            dropped_reason(waiting),
        )),
        Ok(Outcome::BadFrame(e)) => Err(ApiError::new(StatusCode::BAD_REQUEST, e)),
        Ok(Outcome::Failed(e)) => Err(ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e)),
        Err(_) => Err(ApiError::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the session worker stopped",
        )),
    }
}

async fn ws_handler(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
    ws: WebSocketUpgrade,
) -> Result<Response, ApiError> {
    authorize(&state, &headers, &params)?;
    let id = session_id(&headers, &params)?;
    let guard = SocketGuard::new(state.session(&id)?);
    // Messages up to twice the limit are read so that an oversized frame
    // gets an explanation instead of a dropped connection.
    let limit = state.config.max_frame_bytes;
    Ok(ws
        .max_message_size(limit.saturating_mul(2))
        .on_upgrade(move |socket| ws_session(state, guard, socket)))
}

/// Counts an open WebSocket on its session from the request on, so that
/// the session is never evicted between handshake and first frame; the
/// count drops with the guard, also when the upgrade never happens.
struct SocketGuard(Arc<ClientSession>);

impl SocketGuard {
    fn new(session: Arc<ClientSession>) -> Self {
        session.sockets.fetch_add(1, Ordering::AcqRel);
        SocketGuard(session)
    }
}

impl Drop for SocketGuard {
    fn drop(&mut self) {
        self.0.touch();
        self.0.sockets.fetch_sub(1, Ordering::AcqRel);
    }
}

async fn ws_session(state: Arc<ServerState>, guard: SocketGuard, socket: WebSocket) {
    ws_loop(&state, &guard.0, socket).await;
}

async fn ws_loop(state: &ServerState, session: &ClientSession, mut socket: WebSocket) {
    // Bounded: a client that stops reading stalls its own worker, its queue
    // fills, and its frames are dropped — memory stays bounded.
    let (tx, mut rx) = mpsc::channel::<String>(16);
    let limit = state.config.max_frame_bytes;
    let idle = tokio::time::sleep(state.config.ws_idle);
    tokio::pin!(idle);
    loop {
        tokio::select! {
            () = &mut idle => {
                // Also ends a message that trickles in too slowly.
                let reason = format!(
                    "no complete message for {} s; send frames or pings",
                    state.config.ws_idle.as_secs()
                );
                let _ = socket
                    .send(Message::Close(Some(axum::extract::ws::CloseFrame {
                        code: axum::extract::ws::close_code::POLICY,
                        reason: reason.into(),
                    })))
                    .await;
                break;
            }
            incoming = socket.recv() => {
                let Some(Ok(msg)) = incoming else { break };
                idle.as_mut().reset(tokio::time::Instant::now() + state.config.ws_idle);
                match msg {
                    Message::Binary(bytes) => match precheck(&bytes, limit) {
                        Ok(()) => {
                            let job = Job { bytes, received: Instant::now(), reply: ReplyTo::Ws(tx.clone()) };
                            state.enqueue(session, job);
                        }
                        Err(e) => {
                            let text = serde_json::json!({ "error": e.reason }).to_string();
                            if socket.send(Message::Text(text.into())).await.is_err() {
                                break;
                            }
                        }
                    },
                    Message::Text(_) => {
                        let text = serde_json::json!({ "error": "send frames as binary messages (PNG or JPEG)" }).to_string();
                        if socket.send(Message::Text(text.into())).await.is_err() {
                            break;
                        }
                    }
                    Message::Close(_) => break,
                    Message::Ping(_) | Message::Pong(_) => {}
                }
            }
            Some(text) = rx.recv() => {
                if socket.send(Message::Text(text.into())).await.is_err() {
                    break;
                }
            }
        }
    }
}

#[derive(Serialize)]
struct StateReply {
    session: String,
    confirmed: String,
    confirmed_class: usize,
    lost: bool,
    frames: u64,
    dropped: u64,
    queued: usize,
    last: Option<FrameRecord>,
}

async fn get_state(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
) -> Result<Json<StateReply>, ApiError> {
    authorize(&state, &headers, &params)?;
    let id = session_id(&headers, &params)?;
    let session = state.existing_session(&id).ok_or_else(|| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no session `{id}`; it starts with its first frame"),
        )
    })?;
    let queued = session
        .queue
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .len();
    let snap = session
        .snapshot
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    let c = snap.confirmed;
    Ok(Json(StateReply {
        session: id,
        confirmed: state.tables.classes[c].state.clone(),
        confirmed_class: c,
        lost: snap.lost,
        frames: session.processed.load(Ordering::Relaxed),
        dropped: session.dropped.load(Ordering::Relaxed),
        queued,
        last: snap.last,
    }))
}

async fn get_health(State(state): State<Arc<ServerState>>) -> Json<serde_json::Value> {
    let sessions = state.lock_sessions().len();
    Json(serde_json::json!({
        "status": "ok",
        "backend": state.backend,
        "assembly": state.tables.assembly,
        "classes": state.tables.num_classes(),
        "workers": state.pool.size(),
        "sessions": sessions,
        "max_frame_bytes": state.config.max_frame_bytes,
        "queue": state.config.queue,
    }))
}

async fn get_graph(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
) -> Result<Json<RuntimeTables>, ApiError> {
    authorize(&state, &headers, &params)?;
    Ok(Json((*state.tables).clone()))
}

/// The HTTP routes over `state`.
pub fn router(state: Arc<ServerState>) -> Router {
    // Headroom over the frame limit so that the handler, not the body
    // layer, answers most oversized frames with the exact figure.
    let body_limit = state.config.max_frame_bytes.saturating_add(1);
    Router::new()
        .route("/frame", post(post_frame))
        .route("/ws", get(ws_handler))
        .route("/state", get(get_state))
        .route("/health", get(get_health))
        .route("/graph", get(get_graph))
        .layer(DefaultBodyLimit::max(body_limit))
        .with_state(state)
}

/// Serves `state` on `listener` until `shutdown` completes. Each
/// connection has `request_timeout` to send its request headers (hyper's
/// header timer) and the body reader has it again for the body; at most
/// `max_connections` are served at once, the rest wait in the backlog.
pub async fn serve_on(
    listener: tokio::net::TcpListener,
    state: Arc<ServerState>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
    use hyper_util::server::conn::auto::Builder;
    use hyper_util::service::TowerToHyperService;

    let header_timeout = state.config.request_timeout;
    let permits = Arc::new(tokio::sync::Semaphore::new(state.config.max_connections));
    let app = router(state);
    let (closing_tx, closing_rx) = tokio::sync::watch::channel(false);
    let mut connections = tokio::task::JoinSet::new();
    tokio::pin!(shutdown);
    loop {
        let permit = tokio::select! {
            p = permits.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => break,
            },
            () = &mut shutdown => break,
        };
        let stream = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, _)) => stream,
                // Out of descriptors and the like: wait instead of spinning.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let _ = stream.set_nodelay(true);
        let service = TowerToHyperService::new(app.clone());
        let mut closing = closing_rx.clone();
        connections.spawn(async move {
            let _permit = permit;
            let mut builder = Builder::new(TokioExecutor::new());
            builder
                .http1()
                .timer(TokioTimer::new())
                .header_read_timeout(header_timeout);
            builder.http2().timer(TokioTimer::new());
            let conn = builder.serve_connection_with_upgrades(TokioIo::new(stream), service);
            tokio::pin!(conn);
            tokio::select! {
                _ = conn.as_mut() => {}
                _ = closing.changed() => {
                    conn.as_mut().graceful_shutdown();
                    let _ = conn.await;
                }
            }
        });
        while connections.try_join_next().is_some() {}
    }
    let _ = closing_tx.send(true);
    while connections.join_next().await.is_some() {}
    Ok(())
}

/// `asmc serve`: exit 0 after Ctrl-C, 1 when the model does not fit the
/// tables, 2 for usage, I/O or a missing backend.
pub fn serve_command(args: &ServeArgs) -> u8 {
    match serve_main(args) {
        Ok(()) => 0,
        Err((code, msg)) => {
            eprintln!("error: {msg}");
            code
        }
    }
}

fn serve_main(args: &ServeArgs) -> Result<(), (u8, String)> {
    if !args.listen.ip().is_loopback() && !args.allow_remote {
        return Err((
            2,
            format!(
                "{} is not a loopback address; pass --allow-remote to listen beyond this machine (and set a --token)",
                args.listen
            ),
        ));
    }
    let d = &args.detector;
    let tables = Arc::new(RuntimeTables::load(&d.tables).map_err(|e| (2, e.to_string()))?);
    let backend = Backend::init(d.backend).map_err(|e| (2, e.to_string()))?;
    let pool = DetectorPool::load(backend, &d.model, &tables, args.workers).map_err(|e| {
        let code = if matches!(e, super::backend::BackendError::Mismatch { .. }) {
            1
        } else {
            2
        };
        (code, e.to_string())
    })?;
    let token = args.token.clone().or_else(|| {
        std::env::var("ASMC_SERVE_TOKEN")
            .ok()
            .filter(|t| !t.is_empty())
    });
    let config = ServeConfig {
        max_frame_bytes: args.max_frame_bytes,
        queue: args.queue,
        max_sessions: args.max_sessions,
        session_idle: Duration::from_secs(args.session_idle_secs),
        token,
        post: PostprocessConfig {
            conf_threshold: d.conf,
            iou_threshold: d.iou,
            ..PostprocessConfig::default()
        },
        window: d.window,
        min_agreement: d.min_agreement,
        request_timeout: Duration::from_secs(args.request_timeout_secs),
        ws_idle: Duration::from_secs(args.ws_idle_secs),
        max_connections: args.max_connections,
    };
    let state = ServerState::new(tables, Arc::new(pool), config, backend.kind().as_str());
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| (2, format!("cannot start the async runtime: {e}")))?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(args.listen)
            .await
            .map_err(|e| (2, format!("cannot listen on {}: {e}", args.listen)))?;
        let addr = listener.local_addr().map_err(|e| (2, e.to_string()))?;
        eprintln!("asmc serve: listening on http://{addr} (POST /frame, GET /ws, /state, /health, /graph)");
        let shutdown = async {
            // If the signal cannot be installed, serve until killed.
            if tokio::signal::ctrl_c().await.is_err() {
                std::future::pending::<()>().await;
            }
        };
        serve_on(listener, state, shutdown)
            .await
            .map_err(|e| (2, format!("server failed: {e}")))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::backend::BackendKind;
    use crate::runtime::cli_args::DetectorArgs;
    use std::path::PathBuf;

    fn params(pairs: &[(&str, &str)]) -> Params {
        Query(
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    }

    #[test]
    fn session_ids_come_from_header_or_query_and_are_checked() {
        let mut h = HeaderMap::new();
        assert_eq!(
            session_id(&h, &params(&[])).expect("default"),
            DEFAULT_SESSION
        );
        assert_eq!(
            session_id(&h, &params(&[("session", "hl2-a")])).expect("query"),
            "hl2-a"
        );
        h.insert(SESSION_HEADER, "from_header".parse().expect("header value"));
        assert_eq!(
            session_id(&h, &params(&[("session", "q")])).expect("header wins"),
            "from_header"
        );
        let long = "x".repeat(65);
        assert!(session_id(&HeaderMap::new(), &params(&[("session", &long)])).is_err());
        assert!(session_id(&HeaderMap::new(), &params(&[("session", "a/b")])).is_err());
    }

    #[test]
    fn tokens_compare_exactly() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
    }

    #[test]
    fn precheck_refuses_non_images_and_oversized_frames() {
        let png = b"\x89PNG\r\n\x1a\n0000";
        assert!(precheck(png, 100).is_ok());
        assert_eq!(
            precheck(png, 4).unwrap_err().status,
            StatusCode::PAYLOAD_TOO_LARGE
        );
        assert_eq!(
            precheck(b"GIF89a", 100).unwrap_err().status,
            StatusCode::BAD_REQUEST
        );
    }

    #[test]
    fn a_non_loopback_address_needs_allow_remote() {
        let args = ServeArgs {
            detector: DetectorArgs {
                tables: PathBuf::from("/nonexistent/runtime.json"),
                model: PathBuf::from("/nonexistent/model.onnx"),
                backend: BackendKind::Tract,
                conf: 0.25,
                iou: 0.45,
                window: None,
                min_agreement: None,
            },
            listen: "0.0.0.0:0".parse().expect("addr"),
            allow_remote: false,
            token: None,
            max_frame_bytes: 1024,
            queue: 2,
            workers: 1,
            max_sessions: 4,
            session_idle_secs: 300,
            request_timeout_secs: 10,
            ws_idle_secs: 60,
            max_connections: 16,
        };
        let err = serve_main(&args).unwrap_err();
        assert_eq!(err.0, 2);
        assert!(err.1.contains("--allow-remote"), "{}", err.1);
        // With the flag it gets as far as the (missing) tables.
        let err = serve_main(&ServeArgs {
            allow_remote: true,
            ..args
        })
        .unwrap_err();
        assert!(err.1.contains("runtime.json"), "{}", err.1);
    }
}
