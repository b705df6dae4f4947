//! The settings of a running server and the names clients use.

use crate::runtime::decode::PostprocessConfig;
use std::path::PathBuf;
use std::time::Duration;

/// The protocol version `/health` reports (docs/protocol.md#versioning).
pub const PROTOCOL_VERSION: u32 = 2;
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
    /// HTTP connections and WebSockets served at once.
    pub max_connections: usize,
    /// Bytes of decoded pixels all frames together may hold at once.
    pub decode_budget: u64,
    /// How long a stopping server waits for frames in flight (and their
    /// replies) before it closes what is left.
    pub grace: Duration,
    /// Host names besides addresses and `localhost` that requests may name
    /// (what a DNS name of this machine resolves to).
    pub allowed_hosts: Vec<String>,
    /// Origins of web pages, besides the service's own, that may send
    /// frames and open WebSockets (`https://app.example:8443`); they get
    /// CORS headers.
    pub allowed_origins: Vec<String>,
    /// The folder holding `pictures/`, when the tables name pictures.
    pub pictures: Option<PathBuf>,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            max_frame_bytes: 8 * 1024 * 1024,
            queue: 2,
            max_sessions: 64,
            session_idle: Duration::ZERO,
            token: None,
            post: PostprocessConfig::default(),
            window: None,
            min_agreement: None,
            request_timeout: Duration::from_secs(10),
            ws_idle: Duration::from_secs(60),
            max_connections: 256,
            decode_budget: 512 << 20,
            grace: Duration::from_secs(5),
            allowed_hosts: Vec::new(),
            allowed_origins: Vec::new(),
            pictures: None,
        }
    }
}
