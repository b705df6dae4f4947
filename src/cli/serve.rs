//! `asmc serve`: exit 0 after Ctrl-C or SIGTERM (frames in flight
//! finished, WebSockets closed with "going away"), 1 when the model does
//! not fit the tables, 2 for usage, I/O or a missing backend.

use super::detector_args::{parse_positive, DetectorArgs};
use super::exit_codes::{EXIT_FAILED, EXIT_OK, EXIT_USAGE};
use asmc::runtime::backend::BackendError;
use asmc::runtime::serve::tls::{self, TlsSource};
use asmc::runtime::serve::{serve, Listening, ServeConfig, ServeError, ServeOptions};
use std::net::SocketAddr;
use std::path::PathBuf;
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
    /// on the LAN); it needs a token (--token-file or ASMC_SERVE_TOKEN),
    /// and serves HTTPS (a browser grants the camera only to a secure page).
    #[arg(long)]
    pub allow_remote: bool,
    /// Serve HTTPS also on loopback. Without --tls-cert, a self-signed
    /// certificate is made on first start and kept in
    /// `$XDG_CONFIG_HOME/asmc/tls` (else `~/.config/asmc/tls`).
    #[arg(long)]
    pub tls: bool,
    /// The certificate chain (PEM) to serve HTTPS with, e.g. from your CA.
    #[arg(long, value_name = "PEM", requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// The private key (PEM) of --tls-cert.
    #[arg(long, value_name = "PEM", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Serve plain HTTP even with --allow-remote: only behind a TLS proxy,
    /// since other devices' browsers refuse the camera to a plain page.
    #[arg(long, conflicts_with_all = ["tls", "tls_cert"])]
    pub plain_http: bool,
    /// Require `Authorization: Bearer TOKEN` on every request but
    /// `/health`. Prefer --token-file or ASMC_SERVE_TOKEN: an argument
    /// shows in the process list.
    #[arg(long, value_parser = parse_token, conflicts_with = "token_file")]
    pub token: Option<String>,
    /// Read the token from this file (its first line).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// A host name of this machine that clients may use in URLs (besides
    /// its addresses and `localhost`); repeat for several. Requests naming
    /// any other host are refused (DNS rebinding).
    #[arg(long, value_name = "NAME")]
    pub allowed_host: Vec<String>,
    /// The origin of a web page, besides the service's own, that may send
    /// frames and open WebSockets, e.g. `https://app.example:8443`; it gets
    /// CORS headers. Repeat for several.
    #[arg(long, value_name = "ORIGIN")]
    pub allow_origin: Vec<String>,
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
    /// When all sessions are in use, the least recently used idle one (no
    /// frames in flight, no open WebSocket) makes room for a new client;
    /// this many seconds of idleness are needed first (default: none).
    #[arg(long, default_value_t = 0)]
    pub session_idle_secs: u64,
    /// Seconds a client may take to send a request's headers, and again
    /// its body; slower connections are closed (slowloris).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    pub request_timeout_secs: u64,
    /// Seconds a WebSocket may go without a complete message (frames or
    /// pings) before it is closed.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..))]
    pub ws_idle_secs: u64,
    /// HTTP connections and WebSockets served at once; more connections
    /// wait to be accepted, more WebSockets get 503.
    #[arg(long, default_value_t = 256, value_parser = parse_positive)]
    pub max_connections: usize,
    /// MiB of decoded pixels all frames together may hold; a frame waits
    /// for its share, and one larger than the whole budget is refused.
    #[arg(long, default_value_t = 512, value_parser = parse_positive)]
    pub decode_budget_mb: usize,
    /// On Ctrl-C or SIGTERM: seconds to finish the frames in flight (and
    /// send their replies) before the WebSockets are closed.
    #[arg(long, default_value_t = 5)]
    pub grace_secs: u64,
}

fn parse_token(s: &str) -> Result<String, String> {
    if s.trim().is_empty() {
        Err("the token is empty; an empty token guards nothing".into())
    } else {
        Ok(s.to_string())
    }
}

impl ServeArgs {
    /// The token from the flag, the file or the environment.
    fn token(&self) -> Result<Option<String>, String> {
        if let Some(path) = &self.token_file {
            let text = std::fs::read_to_string(path)
                .map_err(|e| format!("cannot read the token file `{}`: {e}", path.display()))?;
            let line = text.lines().next().unwrap_or("").trim().to_string();
            return parse_token(&line)
                .map(Some)
                .map_err(|e| format!("`{}`: {e}", path.display()));
        }
        if self.token.is_some() {
            return Ok(self.token.clone());
        }
        Ok(std::env::var("ASMC_SERVE_TOKEN")
            .ok()
            .filter(|t| !t.trim().is_empty()))
    }

    /// The certificate to serve HTTPS with, or `None` for plain HTTP.
    fn tls(&self) -> Result<Option<TlsSource>, String> {
        if let (Some(cert), Some(key)) = (&self.tls_cert, &self.tls_key) {
            return Ok(Some(TlsSource::Files {
                cert: cert.clone(),
                key: key.clone(),
            }));
        }
        if self.plain_http || !(self.tls || self.allow_remote) {
            return Ok(None);
        }
        tls::default_dir()
            .map(|dir| Some(TlsSource::SelfSigned { dir }))
            .ok_or_else(|| {
                "no configuration folder for the self-signed certificate (neither XDG_CONFIG_HOME nor HOME is set); pass --tls-cert and --tls-key".to_string()
            })
    }

    fn options(&self, token: Option<String>, tls: Option<TlsSource>) -> ServeOptions {
        let d = &self.detector;
        ServeOptions {
            tables: d.tables_path(),
            model: d.model.clone(),
            backend: d.backend,
            listen: self.listen,
            allow_remote: self.allow_remote,
            workers: self.workers,
            tls,
            strict: d.strict,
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
                decode_budget: (self.decode_budget_mb as u64) << 20,
                grace: Duration::from_secs(self.grace_secs),
                allowed_hosts: self.allowed_host.clone(),
                allowed_origins: self
                    .allow_origin
                    .iter()
                    .map(|o| o.trim_end_matches('/').to_string())
                    .collect(),
                pictures: None,
            },
        }
    }
}

/// What a person at the terminal needs once the service runs: where to
/// point the device, and how to know the certificate is this server's.
fn announce(l: &Listening) {
    for note in &l.notes {
        eprintln!("warning: {note}");
    }
    let scheme = if l.tls.is_some() { "https" } else { "http" };
    eprintln!(
        "asmc serve: listening on {scheme}://{} (the web client at /; POST /frame, GET /ws, /state, /health, /graph)",
        l.addr
    );
    if let Some(tls) = &l.tls {
        if let Some(dir) = &tls.created {
            eprintln!(
                "asmc serve: made a self-signed certificate in {} (kept for the next starts)",
                dir.display()
            );
        }
        eprintln!("asmc serve: certificate SHA-256 {}", tls.fingerprint);
    }
    eprintln!("asmc serve: open {} on the device with the camera", l.url);
    if !l.addr.ip().is_loopback() {
        if let Ok(code) = qrcode::QrCode::new(l.url.as_bytes()) {
            eprintln!(
                "{}",
                // Terminals draw light text on dark: the code's light
                // modules are the glyphs, so scanners see dark on light.
                code.render::<qrcode::render::unicode::Dense1x2>()
                    .dark_color(qrcode::render::unicode::Dense1x2::Light)
                    .light_color(qrcode::render::unicode::Dense1x2::Dark)
                    .quiet_zone(true)
                    .build()
            );
        }
    }
}

pub fn serve_command(args: ServeArgs) -> u8 {
    let (token, tls) = match (args.token(), args.tls()) {
        (Ok(t), Ok(tls)) => (t, tls),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            return EXIT_USAGE;
        }
    };
    match serve(&args.options(token, tls), announce) {
        Ok(()) => EXIT_OK,
        Err(e) => {
            eprintln!("error: {e}");
            match e {
                ServeError::NotLoopback(_) => {
                    eprintln!("  pass --allow-remote to listen beyond this machine, with a token");
                    EXIT_USAGE
                }
                ServeError::RemoteWithoutToken(_) => {
                    eprintln!(
                        "  set one that stays out of the process list: --token-file FILE, or ASMC_SERVE_TOKEN=… in the environment"
                    );
                    EXIT_USAGE
                }
                ServeError::Backend(
                    BackendError::Mismatch { .. } | BackendError::OtherBuild { .. },
                ) => EXIT_FAILED,
                _ => EXIT_USAGE,
            }
        }
    }
}
