//! `asmc serve`: exit 0 after Ctrl-C, 1 when the model does not fit the
//! tables, 2 for usage, I/O or a missing backend.

use super::detector_args::{parse_positive, DetectorArgs};
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::runtime::backend::BackendError;
use asmc::runtime::serve::{serve, ServeConfig, ServeError, ServeOptions};
use std::net::SocketAddr;
use std::time::Duration;

/// `asmc serve --tables T --model M [--listen 127.0.0.1:PORT]`
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Address to listen on; loopback unless `--allow-remote`.
    #[arg(long, default_value = "127.0.0.1:8765")]
    pub listen: SocketAddr,
    /// Allow a non-loopback `--listen` address (e.g. 0.0.0.0 for a headset
    /// on the LAN); use it with `--token`.
    #[arg(long)]
    pub allow_remote: bool,
    /// Require `Authorization: Bearer TOKEN` on every request but
    /// `/health`. Read from ASMC_SERVE_TOKEN when not given, which keeps it
    /// out of the process list.
    #[arg(long)]
    pub token: Option<String>,
    /// Largest accepted frame in bytes.
    #[arg(long, default_value_t = 8 * 1024 * 1024, value_parser = parse_positive)]
    pub max_frame_bytes: usize,
    /// Frames a session may have waiting; beyond that the oldest is dropped.
    #[arg(long, default_value_t = 2, value_parser = parse_positive)]
    pub queue: usize,
    /// Model sessions running in parallel.
    #[arg(long, default_value_t = 1, value_parser = parse_positive)]
    pub workers: usize,
    /// Most client sessions kept at once.
    #[arg(long, default_value_t = 64, value_parser = parse_positive)]
    pub max_sessions: usize,
    /// Seconds a session must be idle before a new client may take its
    /// place when all sessions are in use.
    #[arg(long, default_value_t = 300)]
    pub session_idle_secs: u64,
    /// Seconds a client may take to send a request's headers, and again
    /// its body; slower connections are closed (slowloris).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub request_timeout_secs: u64,
    /// Seconds a WebSocket may go without a complete message (frames or
    /// pings) before it is closed.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..))]
    pub ws_idle_secs: u64,
    /// HTTP connections served at once; more wait to be accepted.
    #[arg(long, default_value_t = 256, value_parser = parse_positive)]
    pub max_connections: usize,
}

impl ServeArgs {
    fn options(&self) -> ServeOptions {
        let d = &self.detector;
        // The environment keeps the token out of the process list.
        let token = self.token.clone().or_else(|| {
            std::env::var("ASMC_SERVE_TOKEN")
                .ok()
                .filter(|t| !t.is_empty())
        });
        ServeOptions {
            tables: d.tables.clone(),
            model: d.model.clone(),
            backend: d.backend,
            listen: self.listen,
            allow_remote: self.allow_remote,
            workers: self.workers,
            config: ServeConfig {
                max_frame_bytes: self.max_frame_bytes,
                queue: self.queue,
                max_sessions: self.max_sessions,
                session_idle: Duration::from_secs(self.session_idle_secs),
                token,
                post: d.post(),
                window: d.window,
                min_agreement: d.min_agreement,
                request_timeout: Duration::from_secs(self.request_timeout_secs),
                ws_idle: Duration::from_secs(self.ws_idle_secs),
                max_connections: self.max_connections,
            },
        }
    }
}

pub fn serve_command(args: ServeArgs) -> u8 {
    let listening = |addr: SocketAddr| {
        eprintln!(
            "asmc serve: listening on http://{addr} (POST /frame, GET /ws, /state, /health, /graph)"
        );
    };
    match serve(&args.options(), listening) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                ServeError::NotLoopback(_) => {
                    eprintln!(
                        "  pass --allow-remote to listen beyond this machine (and set a --token)"
                    );
                    EXIT_USAGE
                }
                ServeError::Backend(BackendError::Mismatch { .. }) => EXIT_FAILED,
                _ => EXIT_USAGE,
            }
        }
    }
}
