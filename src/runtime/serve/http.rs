//! The HTTP routes: `POST /frame`, `GET /state`, `/health`, `/graph`, and
//! the router that joins them with `GET /ws`.

use super::api_error::ApiError;
use super::auth::{authorize, session_id, Params};
use super::intake::{precheck, read_body};
use super::origin;
use super::replies::{dropped_reason, FrameReply, Outcome};
use super::sessions::{Job, ReplyTo, ServerState};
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
    authorize(&state, &headers, &params)?;
    let id = session_id(&headers, &params)?;
    let bytes = read_body(&state.config, &headers, body).await?;
    precheck(&bytes, state.config.max_frame_bytes)?;
    let (tx, rx) = oneshot::channel();
    let job = Job {
        bytes,
        received: Instant::now(),
        reply: ReplyTo::Http(tx),
    };
    // A session evicted between lookup and queueing gives the frame back:
    // the next lookup makes the session anew.
    if let Err(job) = state.enqueue(&*state.session(&id)?, job) {
        state.enqueue(&*state.session(&id)?, job).map_err(|_| {
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "the session was closed twice while the frame arrived; send it again",
            )
        })?;
    }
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
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            origin::guard,
        ))
        .with_state(state)
}
