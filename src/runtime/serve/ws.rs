//! `GET /ws`: frames as binary messages in, replies as text messages out.

use super::api_error::ApiError;
use super::auth::{authorize_ws, session_id, Params, SUBPROTOCOL};
use super::intake::precheck;
use super::sessions::{ClientSession, Job, Payload, ReplyTo, ServerState};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode};
use axum::response::Response;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;
use tokio::sync::mpsc;

pub(super) async fn ws_handler(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    params: Params,
    ws: WebSocketUpgrade,
) -> Result<Response, ApiError> {
    authorize_ws(&state, &headers)?;
    let id = session_id(&headers, &params)?;
    // An open WebSocket is a connection: its HTTP connection gives its
    // permit back at the upgrade, so the socket takes one of its own and
    // holds it until it closes.
    let permit = state.connections.clone().try_acquire_owned().map_err(|_| {
        ApiError::new(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "too many connections ({}); close another WebSocket or try again later",
                state.config.max_connections
            ),
        )
    })?;
    let guard = SocketGuard::new(state.session(&id)?);
    // Messages (and single WebSocket frames) up to twice the limit are
    // read, so that an oversized frame gets an explanation; beyond that
    // the reader stops before buffering more.
    let limit = state.config.max_frame_bytes.saturating_mul(2);
    Ok(ws
        .protocols([SUBPROTOCOL])
        .max_message_size(limit)
        .max_frame_size(limit)
        .on_upgrade(move |socket| async move {
            ws_session(state, guard, socket).await;
            drop(permit);
        }))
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
    let mut stopping = state.stopping.subscribe();
    loop {
        if *stopping.borrow_and_update() {
            finish(state, session, &mut socket, &mut rx).await;
            break;
        }
        tokio::select! {
            // The sender lives in `state`, which outlives this loop.
            _ = stopping.changed() => {}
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
                            let job = Job { payload: Payload::Frame(bytes), received: Instant::now(), reply: ReplyTo::Ws(tx.clone()) };
                            // An open socket keeps its session from being
                            // closed, so the frame is always taken.
                            let _ = state.enqueue(session, job);
                        }
                        Err(e) => {
                            let text = serde_json::json!({ "error": e.reason }).to_string();
                            if socket.send(Message::Text(text.into())).await.is_err() {
                                break;
                            }
                        }
                    },
                    Message::Text(text) if is_reset(&text) => {
                        let job = Job { payload: Payload::Reset, received: Instant::now(), reply: ReplyTo::Ws(tx.clone()) };
                        let _ = state.enqueue(session, job);
                    }
                    Message::Text(_) => {
                        let text = serde_json::json!({ "error": "send frames as binary messages (PNG or JPEG); the only text message is {\"type\":\"reset\"}" }).to_string();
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

/// `{"type":"reset"}`: the one command a client sends as text.
fn is_reset(text: &str) -> bool {
    serde_json::from_str::<serde_json::Value>(text)
        .is_ok_and(|v| v.get("type").and_then(|t| t.as_str()) == Some("reset"))
}

/// The server stops: no new frames are taken, the replies of those in
/// flight are sent within the grace period, then a close frame ("going
/// away") tells the client to reconnect later.
async fn finish(
    state: &ServerState,
    session: &ClientSession,
    socket: &mut WebSocket,
    replies: &mut mpsc::Receiver<String>,
) {
    let deadline = tokio::time::Instant::now() + state.config.grace;
    loop {
        while let Ok(text) = replies.try_recv() {
            if socket.send(Message::Text(text.into())).await.is_err() {
                return;
            }
        }
        if !session.in_flight() || tokio::time::Instant::now() >= deadline {
            break;
        }
        tokio::select! {
            Some(text) = replies.recv() => {
                if socket.send(Message::Text(text.into())).await.is_err() {
                    return;
                }
            }
            () = tokio::time::sleep_until(deadline) => {}
            () = tokio::time::sleep(std::time::Duration::from_millis(20)) => {}
        }
    }
    let _ = socket
        .send(Message::Close(Some(axum::extract::ws::CloseFrame {
            code: axum::extract::ws::close_code::AWAY,
            reason: "the server is shutting down".into(),
        })))
        .await;
}
