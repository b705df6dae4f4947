//! Client sessions: each owns its tracker and a bounded queue of waiting
//! frames, drained in order by one worker task.

use super::api_error::ApiError;
use super::config::ServeConfig;
use super::decode_budget::DecodeBudget;
use super::replies::{
    detection_out, drop_notice, dropped_reason, FrameReply, Outcome, RESET_REASON,
};
use crate::runtime::backend::DetectorPool;
use crate::runtime::events::FrameRecord;
use crate::runtime::frames::{decode_cost, decode_frame};
use crate::runtime::pipeline::FramePipeline;
use crate::runtime::tables::RuntimeTables;
use crate::runtime::tracker::Tracker;
use axum::body::Bytes;
use axum::http::StatusCode;
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot, Notify};

pub(super) enum ReplyTo {
    Http(oneshot::Sender<Outcome>),
    Ws(mpsc::Sender<String>),
}

/// What a client queued: a frame, or a reset of its session, which takes
/// its turn after the frames before it.
pub(super) enum Payload {
    Frame(Bytes),
    Reset,
}

pub(super) struct Job {
    pub(super) payload: Payload,
    pub(super) received: Instant,
    pub(super) reply: ReplyTo,
}

pub(super) struct Tracking {
    tracker: Tracker,
    pipeline: FramePipeline,
    first_frame: Option<Instant>,
}

/// What `/state` shows; kept apart from [`Tracking`] so that reading it
/// never waits for a frame in the model.
#[derive(Clone)]
pub(super) struct Snapshot {
    pub(super) confirmed: usize,
    pub(super) lost: bool,
    pub(super) last: Option<FrameRecord>,
}

/// One client's state: its tracker and its queue of waiting frames.
pub(super) struct ClientSession {
    pub(super) id: String,
    pub(super) tracking: Mutex<Tracking>,
    pub(super) snapshot: Mutex<Snapshot>,
    pub(super) queue: Mutex<VecDeque<Job>>,
    pub(super) wake: Notify,
    pub(super) dropped: AtomicU64,
    pub(super) processed: AtomicU64,
    pub(super) last_active: Mutex<Instant>,
    pub(super) busy: AtomicBool,
    pub(super) sockets: AtomicUsize,
    pub(super) closed: AtomicBool,
}

impl ClientSession {
    pub(super) fn touch(&self) {
        *self.last_active.lock().unwrap_or_else(|p| p.into_inner()) = Instant::now();
    }

    pub(super) fn lock_queue(&self) -> std::sync::MutexGuard<'_, VecDeque<Job>> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// How long the session has been idle, given its locked `queue`; `None`
    /// while a frame waits or is in the model, or a WebSocket is open.
    fn idle_time(&self, queue: &VecDeque<Job>) -> Option<Duration> {
        if !queue.is_empty()
            || self.busy.load(Ordering::Acquire)
            || self.sockets.load(Ordering::Acquire) > 0
        {
            return None;
        }
        Some(
            self.last_active
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .elapsed(),
        )
    }

    /// Idle for at least `after`, or `None` while it has work or a socket.
    pub(super) fn idle_for(&self, after: Duration) -> Option<Duration> {
        self.idle_time(&self.lock_queue())
            .filter(|idle| *idle >= after)
    }

    /// Frames of the session waiting or in the model.
    pub(super) fn in_flight(&self) -> bool {
        self.busy.load(Ordering::Acquire) || !self.lock_queue().is_empty()
    }

    /// Closes the session if it is still idle for `after`. Decided under
    /// its queue lock, which [`ServerState::enqueue`] takes too: a frame is
    /// either queued before (and the session stays) or refused after, never
    /// left in the queue of a session whose worker has gone.
    fn close_if_idle(&self, after: Duration) -> bool {
        let queue = self.lock_queue();
        let idle = self.idle_time(&queue).is_some_and(|idle| idle >= after);
        if idle {
            self.closed.store(true, Ordering::Release);
        }
        drop(queue);
        if idle {
            self.wake.notify_one();
        }
        idle
    }
}

/// Shared state of the server.
pub struct ServerState {
    pub(super) tables: Arc<RuntimeTables>,
    pub(super) pool: Arc<DetectorPool>,
    pub(super) config: ServeConfig,
    pub(super) backend: &'static str,
    pub(super) sessions: Mutex<BTreeMap<String, Arc<ClientSession>>>,
    /// Set when the server stops: open WebSockets finish their frames and
    /// close.
    pub(super) stopping: tokio::sync::watch::Sender<bool>,
    /// Decoded pixels of all frames together.
    pub(super) decoding: DecodeBudget,
    /// HTTP connections and open WebSockets.
    pub(super) connections: Arc<tokio::sync::Semaphore>,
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
            decoding: DecodeBudget::new(config.decode_budget),
            connections: Arc::new(tokio::sync::Semaphore::new(config.max_connections)),
            config,
            backend,
            sessions: Mutex::new(BTreeMap::new()),
            stopping: tokio::sync::watch::Sender::new(false),
        })
    }

    /// The detector pool (tests hold a detector to simulate a busy model).
    pub fn pool(&self) -> &Arc<DetectorPool> {
        &self.pool
    }

    /// WebSockets open on any session.
    pub(super) fn open_sockets(&self) -> usize {
        self.lock_sessions()
            .values()
            .map(|s| s.sockets.load(Ordering::Acquire))
            .sum()
    }

    pub(super) fn lock_sessions(
        &self,
    ) -> std::sync::MutexGuard<'_, BTreeMap<String, Arc<ClientSession>>> {
        self.sessions.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub(super) fn existing_session(&self, id: &str) -> Option<Arc<ClientSession>> {
        self.lock_sessions().get(id).cloned()
    }

    /// The session `id`, created with its worker on first use.
    pub(super) fn session(self: &Arc<Self>, id: &str) -> Result<Arc<ClientSession>, ApiError> {
        let mut sessions = self.lock_sessions();
        if let Some(s) = sessions.get(id) {
            return Ok(s.clone());
        }
        if sessions.len() >= self.config.max_sessions {
            // The least recently used idle session makes room.
            let after = self.config.session_idle;
            let mut idle: Vec<(Duration, String)> = sessions
                .iter()
                .filter_map(|(k, s)| s.idle_for(after).map(|d| (d, k.clone())))
                .collect();
            idle.sort_by(|a, b| b.cmp(a));
            if let Some(old) = idle
                .into_iter()
                .map(|(_, k)| k)
                .find(|k| sessions[k].close_if_idle(after))
            {
                sessions.remove(&old);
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
            tracking: Mutex::new(self.fresh_tracking()),
            snapshot: Mutex::new(self.fresh_snapshot()),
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

    /// A tracker at the tables' start, as a new or reset session has.
    fn fresh_tracking(&self) -> Tracking {
        Tracking {
            tracker: Tracker::new(
                self.tables.clone(),
                self.config.window,
                self.config.min_agreement,
            ),
            pipeline: FramePipeline::new(self.tables.num_classes(), self.config.post),
            first_frame: None,
        }
    }

    fn fresh_snapshot(&self) -> Snapshot {
        Snapshot {
            confirmed: self.tables.start,
            lost: false,
            last: None,
        }
    }

    /// Queues a frame, dropping the oldest waiting one when full (a reset
    /// drops every waiting frame: they belong to the assembly before it);
    /// gives the
    /// job back when the session was closed meanwhile. Never waits: the
    /// WebSocket loop calls it and must keep draining replies.
    pub(super) fn enqueue(&self, session: &ClientSession, job: Job) -> Result<(), Job> {
        let dropped = {
            let mut q = session.lock_queue();
            if session.closed.load(Ordering::Acquire) {
                return Err(job);
            }
            let dropped: Vec<(Job, String)> = match job.payload {
                Payload::Reset => q
                    .drain(..)
                    .map(|old| (old, RESET_REASON.to_string()))
                    .collect(),
                Payload::Frame(_) if q.len() >= self.config.queue => q
                    .pop_front()
                    .map(|old| (old, dropped_reason(q.len() + 1)))
                    .into_iter()
                    .collect(),
                Payload::Frame(_) => Vec::new(),
            };
            q.push_back(job);
            dropped
        };
        session.touch();
        session.wake.notify_one();
        for (old, reason) in dropped {
            let total = session.dropped.fetch_add(1, Ordering::Relaxed) + 1;
            match old.reply {
                ReplyTo::Http(tx) => {
                    let _ = tx.send(Outcome::Dropped(reason));
                }
                // A full reply channel loses the notice, but `dropped_total`
                // in the next reply still tells.
                ReplyTo::Ws(tx) => {
                    let _ = tx.try_send(drop_notice(&reason, total));
                }
            }
        }
        Ok(())
    }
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
                Outcome::Dropped(reason) => Ok(drop_notice(&reason, dropped_total)),
                Outcome::Reset { session, confirmed } => serde_json::to_string(
                    &serde_json::json!({ "reset": { "session": session, "confirmed": confirmed } }),
                ),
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
            let mut q = session.lock_queue();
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
        let outcome = match job.payload {
            Payload::Frame(bytes) => {
                let st = state.clone();
                let se = session.clone();
                let received = job.received;
                tokio::task::spawn_blocking(move || process(&st, &se, &bytes, received))
                    .await
                    .unwrap_or_else(|e| Outcome::Failed(format!("frame processing panicked: {e}")))
            }
            Payload::Reset => reset(&state, &session),
        };
        let total = session.dropped.load(Ordering::Relaxed);
        session.touch();
        session.busy.store(false, Ordering::Release);
        deliver(job.reply, outcome, total).await;
    }
}

/// Starts the session again from the tables' start: a new assembly on the
/// bench. Frame numbers and times count from 0 again.
fn reset(state: &ServerState, session: &ClientSession) -> Outcome {
    *session.tracking.lock().unwrap_or_else(|p| p.into_inner()) = state.fresh_tracking();
    *session.snapshot.lock().unwrap_or_else(|p| p.into_inner()) = state.fresh_snapshot();
    session.processed.store(0, Ordering::Relaxed);
    session.dropped.store(0, Ordering::Relaxed);
    Outcome::Reset {
        session: session.id.clone(),
        confirmed: state.tables.classes[state.tables.start].state.clone(),
    }
}

fn process(
    state: &ServerState,
    session: &ClientSession,
    bytes: &[u8],
    received: Instant,
) -> Outcome {
    let cost = match decode_cost(bytes) {
        Ok(c) => c,
        Err(e) => return Outcome::BadFrame(e.to_string()),
    };
    // Held until the frame's detection is done: its pixels live that long.
    let Some(_pixels) = state.decoding.take(cost) else {
        return Outcome::BadFrame(format!(
            "this frame would take {} MiB decoded, more than the server's decode budget of {} MiB",
            cost >> 20,
            state.config.decode_budget >> 20
        ));
    };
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
    let novelty = dets.first().and_then(|d| detector.judge(d.class));
    drop(detector);
    let first = *t.first_frame.get_or_insert(received);
    let t_ms = (received.duration_since(first).as_secs_f64() * 10_000.0).round() / 10.0;
    let record = t
        .tracker
        .step_judged(dets.first().map(|d| (d.class, d.conf)), novelty, t_ms);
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
