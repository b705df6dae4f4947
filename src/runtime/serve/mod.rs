//! `asmc serve`: the runtime as a local network service for an AR client
//! (the routes and messages: `docs/protocol.md`).
//!
//! * `POST /frame` — body: one PNG/JPEG frame; answer: the frame's
//!   detections, confirmed state and event (a [`FrameReply`]).
//! * `GET /ws` — WebSocket: binary messages are frames, text messages back
//!   are [`FrameReply`]s, `{"dropped": …}` notices and `{"error": …}`s.
//! * `GET /state`, `GET /health`, `GET /graph` (the runtime tables, for the
//!   client's display of the graph), `POST /reset` (start a session over).
//! * `GET /` — the web client (`client/`), and `GET /pictures/NAME.png`,
//!   the state pictures of the build it shows beside an error.
//!
//! Each client names its session with the `X-Asmc-Session` header or the
//! `session` query parameter (default `default`); a session owns its
//! tracker, so clients never see each other's state. Frames of a session
//! are processed in order by one worker; at most `queue` frames wait, and
//! under overload the oldest waiting frame is dropped and its sender told
//! (HTTP 429, or a `dropped` notice on the WebSocket). Memory is bounded by
//! the formula in SECURITY.md (decode budget, connections, queued frames).
//! Model sessions come from a pool because
//! `Session::run` needs `&mut`.

mod api_error;
mod auth;
mod client;
mod config;
mod decode_budget;
mod http;
mod intake;
mod origin;
mod replies;
mod server;
mod sessions;
pub mod tls;
mod ws;

pub use api_error::ApiError;
pub use config::{ServeConfig, DEFAULT_SESSION, PROTOCOL_VERSION, SESSION_HEADER};
pub use http::router;
pub use replies::{DetectionOut, FrameReply};
pub use server::{serve, serve_on, Listening, ServeError, ServeOptions};
pub use sessions::ServerState;
