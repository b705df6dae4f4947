//! Accepting connections: the request-header timeout, the connection
//! limit, and a graceful stop.

use super::config::ServeConfig;
use super::http::router;
use super::sessions::ServerState;
use super::tls::{load as load_tls, reachable_address, Tls, TlsError, TlsSource};
use crate::runtime::backend::{Backend, BackendError, BackendKind, DetectorPool};
use crate::runtime::tables::{RuntimeTables, TablesError};
use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// Serves `state` on `listener` (over TLS with `tls`) until `shutdown`
/// completes. Each
/// connection has `request_timeout` to send its request headers (hyper's
/// header timer) and the body reader has it again for the body; at most
/// `max_connections` are served at once, the rest wait in the backlog.
pub async fn serve_on(
    listener: tokio::net::TcpListener,
    state: Arc<ServerState>,
    tls: Option<Arc<rustls::ServerConfig>>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
    use hyper_util::server::conn::auto::Builder;
    use hyper_util::service::TowerToHyperService;

    let header_timeout = state.config.request_timeout;
    // Shared with the WebSockets, which take a permit of their own when
    // their upgrade ends the HTTP connection.
    let permits = state.connections.clone();
    let app = router(state.clone());
    let acceptor = tls.map(tokio_rustls::TlsAcceptor::from);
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
        let acceptor = acceptor.clone();
        connections.spawn(async move {
            let _permit = permit;
            // The handshake counts against the header timeout too: a client
            // that stalls in it is a slowloris as well.
            let stream: Box<dyn Io> = match acceptor {
                None => Box::new(stream),
                Some(a) => match tokio::time::timeout(header_timeout, a.accept(stream)).await {
                    Ok(Ok(tls)) => Box::new(tls),
                    _ => return,
                },
            };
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
    // Stop accepting; requests in flight and WebSockets finish their
    // frames within the grace period, then what is left is closed.
    drop(listener);
    state.stopping.send_replace(true);
    let _ = closing_tx.send(true);
    let deadline = tokio::time::Instant::now() + state.config.grace + Duration::from_secs(1);
    let drained = async {
        while connections.join_next().await.is_some() {}
        while state.open_sockets() > 0 {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    let _ = tokio::time::timeout_at(deadline, drained).await;
    Ok(())
}

/// A connection's byte stream, plain or TLS.
trait Io: tokio::io::AsyncRead + tokio::io::AsyncWrite + Send + Unpin {}
impl<T: tokio::io::AsyncRead + tokio::io::AsyncWrite + Send + Unpin> Io for T {}

/// Everything [`serve`] needs, independent of any command line.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// `runtime.json`.
    pub tables: PathBuf,
    /// The ONNX model.
    pub model: PathBuf,
    /// The backend to initialise for this process.
    pub backend: BackendKind,
    /// Address to listen on.
    pub listen: SocketAddr,
    /// Whether a non-loopback `listen` address is allowed.
    pub allow_remote: bool,
    /// Model sessions running in parallel.
    pub workers: usize,
    /// The running server's settings.
    pub config: ServeConfig,
    /// Serve HTTPS with this certificate; plain HTTP without.
    pub tls: Option<TlsSource>,
    /// Refuse a model of another build than the tables, or one that
    /// cannot be checked ([`provenance`](crate::runtime::provenance)).
    pub strict: bool,
}

/// Why the service did not start, or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A non-loopback address without `allow_remote`.
    #[error("{0} is not a loopback address, and listening beyond this machine was not allowed")]
    NotLoopback(SocketAddr),
    /// A non-loopback address without a token: anyone on the network
    /// could read and feed every session.
    #[error("listening on {0} beyond this machine needs a token")]
    RemoteWithoutToken(SocketAddr),
    /// A token that is empty (or only white space) guards nothing.
    #[error("the token is empty")]
    EmptyToken,
    /// Tables unreadable or invalid.
    #[error(transparent)]
    Tables(#[from] TablesError),
    /// Backend setup or model loading failed, or the model does not fit.
    #[error(transparent)]
    Backend(#[from] BackendError),
    /// The async runtime could not start.
    #[error("cannot start the async runtime: {0}")]
    Runtime(std::io::Error),
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        addr: SocketAddr,
        source: std::io::Error,
    },
    /// The server failed while running.
    #[error("server failed: {0}")]
    Server(std::io::Error),
    /// No certificate for HTTPS.
    #[error(transparent)]
    Tls(#[from] TlsError),
}

/// What a started server tells its caller.
#[derive(Debug, Clone)]
pub struct Listening {
    /// The bound address.
    pub addr: SocketAddr,
    /// One-line warnings about the setup (a model of another input size).
    pub notes: Vec<String>,
    /// The address of the web client for a person to open (the LAN
    /// address when listening on every interface).
    pub url: String,
    /// The certificate, when serving HTTPS.
    pub tls: Option<Tls>,
}

/// Loads tables and model, listens on `opts.listen`, calls `listening`
/// once it listens, and serves until Ctrl-C.
pub fn serve(opts: &ServeOptions, listening: impl FnOnce(&Listening)) -> Result<(), ServeError> {
    let remote = !opts.listen.ip().is_loopback();
    if remote && !opts.allow_remote {
        return Err(ServeError::NotLoopback(opts.listen));
    }
    match opts.config.token.as_deref() {
        Some(t) if t.trim().is_empty() => return Err(ServeError::EmptyToken),
        None if remote => return Err(ServeError::RemoteWithoutToken(opts.listen)),
        _ => {}
    }
    // Before the model loads: a bad certificate is found at once.
    let reachable = reachable_address(opts.listen);
    let tls = match &opts.tls {
        Some(source) => Some(load_tls(source, &[reachable.ip().to_string()])?),
        None => None,
    };
    let tables = Arc::new(RuntimeTables::load(&opts.tables)?);
    let backend = Backend::init(opts.backend)?;
    let pool = DetectorPool::load(backend, &opts.model, &tables, opts.workers)?;
    let mut config = opts.config.clone();
    // Tables copied away from their build (asmc-train keeps one beside the
    // model) name pictures that are not there: then there are none.
    let beside = opts.tables.parent().unwrap_or(std::path::Path::new("."));
    if tables.classes.iter().any(|c| c.picture.is_some())
        && beside.join(crate::runtime::tables::PICTURES_DIR).is_dir()
    {
        config.pictures = Some(beside.to_path_buf());
    }
    let notes = pool
        .provenance_note(&tables, opts.strict)?
        .into_iter()
        .chain(pool.input_size_note(&tables))
        .chain(pool.novelty_note().map(str::to_owned))
        .collect();
    let state = ServerState::new(tables, Arc::new(pool), config, backend.kind().as_str());
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(ServeError::Runtime)?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(opts.listen)
            .await
            .map_err(|source| ServeError::Listen {
                addr: opts.listen,
                source,
            })?;
        let addr = listener.local_addr().map_err(ServeError::Server)?;
        let shown = SocketAddr::new(reachable.ip(), addr.port());
        let scheme = if tls.is_some() { "https" } else { "http" };
        listening(&Listening {
            addr,
            notes,
            url: format!("{scheme}://{shown}/"),
            tls: tls.clone(),
        });
        let shutdown = stop_signal();
        serve_on(listener, state, tls.map(|t| t.config), shutdown)
            .await
            .map_err(ServeError::Server)
    })
}

/// Ctrl-C (SIGINT) or SIGTERM, the signal a service manager or a
/// container runtime stops a service with. A signal that cannot be
/// installed never comes: the server then runs until killed.
async fn stop_signal() {
    let interrupt = async {
        if tokio::signal::ctrl_c().await.is_err() {
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let terminate = async {
            match signal(SignalKind::terminate()) {
                Ok(mut s) => {
                    s.recv().await;
                }
                Err(_) => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            () = interrupt => {}
            () = terminate => {}
        }
    }
    #[cfg(not(unix))]
    interrupt.await;
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn a_non_loopback_address_needs_allow_remote() {
        let opts = ServeOptions {
            tables: PathBuf::from("/nonexistent/runtime.json"),
            model: PathBuf::from("/nonexistent/model.onnx"),
            backend: BackendKind::Tract,
            listen: "0.0.0.0:0".parse().expect("addr"),
            allow_remote: false,
            workers: 1,
            config: ServeConfig::default(),
            tls: None,
            strict: false,
        };
        let err = serve(&opts, |_| {}).unwrap_err();
        assert!(matches!(err, ServeError::NotLoopback(_)), "{err}");
        // Allowed, it needs a token, not an empty one.
        let remote = ServeOptions {
            allow_remote: true,
            ..opts
        };
        let err = serve(&remote, |_| {}).unwrap_err();
        assert!(matches!(err, ServeError::RemoteWithoutToken(_)), "{err}");
        let mut empty = remote.clone();
        empty.config.token = Some(" ".into());
        assert!(matches!(
            serve(&empty, |_| {}).unwrap_err(),
            ServeError::EmptyToken
        ));
        // With one it gets as far as the (missing) tables.
        let mut with_token = remote;
        with_token.config.token = Some("s3cret".into());
        let err = serve(&with_token, |_| {}).unwrap_err();
        assert!(err.to_string().contains("runtime.json"), "{err}");
        // A certificate that cannot be read stops it before the model loads.
        let mut bad_tls = with_token;
        bad_tls.tls = Some(TlsSource::Files {
            cert: PathBuf::from("/nonexistent/cert.pem"),
            key: PathBuf::from("/nonexistent/key.pem"),
        });
        let err = serve(&bad_tls, |_| {}).unwrap_err();
        assert!(matches!(err, ServeError::Tls(_)), "{err}");
        assert!(err.to_string().contains("cert.pem"), "{err}");
    }
}
