//! The HTTP routes: `POST /frame`, `POST /reset`, `GET /state`, `/health`,
//! `/graph`, and the router that joins them with `GET /ws` and the web
//! client's files.

use super::api_error::ApiError;
use super::auth::{authorize, session_id, Params};
use super::client;
use super::config::PROTOCOL_VERSION;
use super::intake::{precheck, read_body};
use super::origin;
use super::replies::{FrameReply, Outcome};
use super::sessions::{Job, Payload, ReplyTo, ServerState};
use super::ws::ws_handler;
use crate::runtime::events::FrameRecord;
use crate::runtime::tables::RuntimeTables;
use axum::extract::{DefaultBodyLimit, State};
use axum::http::{HeaderMap, StatusCode};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::oneshot;

async fn post_frame(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
    body: axum::body::Body,
) -> Result<Json<FrameReply>, ApiError> {
    authorize(&state, &headers)?;
    let id = session_id(&headers, &params)?;
    let bytes = read_body(&state.config, &headers, body).await?;
    precheck(&bytes, state.config.max_frame_bytes)?;
    match queued(&state, &id, Payload::Frame(bytes)).await? {
        Outcome::Done(r) => Ok(Json(*r)),
        Outcome::Dropped(reason) => Err(ApiError::new(StatusCode::TOO_MANY_REQUESTS, reason)),
        Outcome::BadFrame(e) => Err(ApiError::new(StatusCode::BAD_REQUEST, e)),
        Outcome::Failed(e) => Err(ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e)),
        Outcome::Reset { .. } => Err(worker_stopped()),
    }
}

/// `POST /reset`: the session starts again from the tables' start, after
/// the frames before it; frames still waiting are dropped.
async fn post_reset(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
) -> Result<Json<serde_json::Value>, ApiError> {
    authorize(&state, &headers)?;
    let id = session_id(&headers, &params)?;
    match queued(&state, &id, Payload::Reset).await? {
        Outcome::Reset { session, confirmed } => Ok(Json(serde_json::json!({
            "session": session, "confirmed": confirmed, "reset": true,
        }))),
        _ => Err(worker_stopped()),
    }
}

fn worker_stopped() -> ApiError {
    ApiError::new(
        StatusCode::INTERNAL_SERVER_ERROR,
        "the session worker stopped",
    )
}

/// Queues `payload` on the session `id` and waits for what became of it.
async fn queued(state: &Arc<ServerState>, id: &str, payload: Payload) -> Result<Outcome, ApiError> {
    let (tx, rx) = oneshot::channel();
    let job = Job {
        payload,
        received: Instant::now(),
        reply: ReplyTo::Http(tx),
    };
    // A session evicted between lookup and queueing gives the job back:
    // the next lookup makes the session anew.
    if let Err(job) = state.enqueue(&*state.session(id)?, job) {
        state.enqueue(&*state.session(id)?, job).map_err(|_| {
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "the session was closed twice while the request arrived; send it again",
            )
        })?;
    }
    rx.await.map_err(|_| worker_stopped())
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
    authorize(&state, &headers)?;
    let id = session_id(&headers, &params)?;
    let session = state.existing_session(&id).ok_or_else(|| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no session `{id}`; it starts with its first frame"),
        )
    })?;
    let queued = session.lock_queue().len();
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
        "protocol": PROTOCOL_VERSION,
        "asmc": env!("CARGO_PKG_VERSION"),
        "auth": state.config.token.is_some(),
        "input": { "width": state.pool.input_size().0, "height": state.pool.input_size().1 },
        "pictures": state.config.pictures.is_some(),
    }))
}

async fn get_graph(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
) -> Result<Json<RuntimeTables>, ApiError> {
    authorize(&state, &headers)?;
    Ok(Json((*state.tables).clone()))
}

/// The HTTP routes over `state`.
pub fn router(state: Arc<ServerState>) -> Router {
    // Headroom over the frame limit so that the handler, not the body
    // layer, answers most oversized frames with the exact figure.
    let body_limit = state.config.max_frame_bytes.saturating_add(1);
    Router::new()
        .route("/", get(client::index))
        .route("/client/{asset}", get(client::asset))
        .route("/pictures/{name}", get(client::picture))
        .route("/reset", post(post_reset))
        .route("/frame", post(post_frame))
        .route("/ws", get(ws_handler))
        .route("/state", get(get_state))
        .route("/health", get(get_health))
        .route("/graph", get(get_graph))
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            origin::guard,
        ))
        .with_state(state)
}
