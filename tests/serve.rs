//! `asmc serve` over real sockets on 127.0.0.1: sessions, bad frames,
//! overload, tokens. HTTP is spoken by a small raw HTTP/1.1 helper, the
//! WebSocket by tungstenite's blocking client.

use asmc::runtime::backend::{Backend, BackendKind, DetectorPool};
use asmc::runtime::serve::{serve_on, ServeConfig, ServerState};
use asmc::runtime::tables::RuntimeTables;
use serde_json::Value;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/runtime")
}

fn frame(i: usize) -> Vec<u8> {
    std::fs::read(fixtures().join(format!("frames/{i:03}.png"))).expect("fixture frame")
}

// Fixture frames by state: 0 S0, 3 E0, 6 S1, 9 S3, 12 S2.
const S0: usize = 0;
const E0: usize = 3;
const S1: usize = 6;

struct Server {
    addr: SocketAddr,
    state: Arc<ServerState>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn start(config: ServeConfig, workers: usize) -> Server {
    let backend = Backend::init(BackendKind::Tract).expect("tract");
    let tables = Arc::new(RuntimeTables::load(&fixtures().join("runtime.json")).expect("tables"));
    let pool = DetectorPool::load(
        backend,
        &fixtures().join("colour_stateyolo.onnx"),
        &tables,
        workers,
    )
    .expect("pool");
    let state = ServerState::new(tables, Arc::new(pool), config, "tract");
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let st = state.clone();
    let thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime");
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
                .await
                .expect("bind");
            addr_tx
                .send(listener.local_addr().expect("addr"))
                .expect("send addr");
            serve_on(listener, st, None, async {
                let _ = stop_rx.await;
            })
            .await
            .expect("serve");
        });
        // Session workers wait forever; don't wait for them on shutdown.
        rt.shutdown_background();
    });
    let addr = addr_rx
        .recv_timeout(Duration::from_secs(30))
        .expect("server starts");
    Server {
        addr,
        state,
        stop: Some(stop_tx),
        thread: Some(thread),
    }
}

struct Reply {
    status: u16,
    /// The response head, header names lower-cased.
    head: String,
    body: Value,
}

/// One HTTP/1.1 request on a fresh connection; `declared_len` overrides
/// Content-Length to send a truncated body.
fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
    declared_len: Option<usize>,
) -> Reply {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nConnection: close\r\nContent-Length: {}\r\n",
        declared_len.unwrap_or(body.len())
    );
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        head.push_str(&format!("Host: {addr}\r\n"));
    }
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    // One write, so that the server has the whole request before it can
    // answer early (413) and close: unread data would reset the connection.
    let mut bytes = head.into_bytes();
    bytes.extend_from_slice(body);
    let _ = s.write_all(&bytes);
    if declared_len.is_some() {
        let _ = s.shutdown(std::net::Shutdown::Write);
    }
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    parse_response(&raw)
}

fn parse_response(raw: &[u8]) -> Reply {
    let text = String::from_utf8_lossy(raw);
    let (head, body) = text
        .split_once("\r\n\r\n")
        .unwrap_or_else(|| panic!("no response: {text:?}"));
    let status: u16 = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("bad status line: {head}"));
    let chunked = head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked");
    let body = if chunked {
        dechunk(body)
    } else {
        body.to_string()
    };
    let body = if body.is_empty() {
        Value::Null
    } else {
        serde_json::from_str(&body).unwrap_or(Value::String(body))
    };
    Reply {
        status,
        head: head.to_ascii_lowercase(),
        body,
    }
}

fn dechunk(mut s: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = s.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        s = rest[n..].trim_start_matches("\r\n");
    }
    out
}

fn post_frame(addr: SocketAddr, session: &str, bytes: &[u8]) -> Reply {
    request(
        addr,
        "POST",
        "/frame",
        &[("X-Asmc-Session", session)],
        bytes,
        None,
    )
}

#[test]
fn concurrent_clients_own_their_state() {
    let server = start(ServeConfig::default(), 2);
    let addr = server.addr;
    // Client a makes the error, client b progresses, at the same time.
    let a = std::thread::spawn(move || {
        for i in [S0, S0, E0, E0] {
            let r = post_frame(addr, "a", &frame(i));
            assert_eq!(r.status, 200, "{:?}", r.body);
        }
    });
    let b = std::thread::spawn(move || {
        let mut last = Value::Null;
        for i in [S0, S1, S1, S1] {
            let r = post_frame(addr, "b", &frame(i));
            assert_eq!(r.status, 200, "{:?}", r.body);
            last = r.body;
        }
        last
    });
    a.join().expect("client a");
    let last_b = b.join().expect("client b");
    assert_eq!(last_b["session"], "b");
    assert_eq!(last_b["confirmed"], "S1");
    assert_eq!(last_b["detections"].as_array().map(Vec::len), Some(4));

    let sa = request(addr, "GET", "/state?session=a", &[], b"", None);
    assert_eq!(sa.status, 200);
    assert_eq!(sa.body["confirmed"], "E0");
    assert_eq!(sa.body["frames"], 4);
    let sb = request(addr, "GET", "/state", &[("X-Asmc-Session", "b")], b"", None);
    assert_eq!(sb.body["confirmed"], "S1");
    let missing = request(addr, "GET", "/state?session=zzz", &[], b"", None);
    assert_eq!(missing.status, 404);

    let health = request(addr, "GET", "/health", &[], b"", None);
    assert_eq!(health.status, 200);
    assert_eq!(health.body["sessions"], 2);
    assert_eq!(health.body["backend"], "tract");
    let graph = request(addr, "GET", "/graph", &[], b"", None);
    assert_eq!(graph.body["classes"].as_array().map(Vec::len), Some(5));
}

#[test]
fn an_error_event_reaches_the_client_with_its_repair() {
    let server = start(ServeConfig::default(), 1);
    let mut events = Vec::new();
    for i in [S0, S0, E0, E0, S1, S1] {
        let r = post_frame(server.addr, "x", &frame(i));
        assert_eq!(r.status, 200);
        if let Some(e) = r.body.get("event") {
            events.push((e.clone(), r.body.clone()));
        }
    }
    assert_eq!(events.len(), 2);
    assert_eq!(events[0].0, "error");
    assert_eq!(
        events[0].1["repair"][0],
        "take red off base.b and mount it on base.a"
    );
    assert_eq!(events[1].0, "repaired");
}

#[test]
fn bad_frames_get_4xx_and_the_server_keeps_serving() {
    let config = ServeConfig {
        max_frame_bytes: 4096,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;

    let r = post_frame(addr, "s", b"this is not an image");
    assert_eq!(r.status, 400);
    assert!(
        r.body["error"]
            .as_str()
            .unwrap_or("")
            .contains("not a PNG or JPEG"),
        "{:?}",
        r.body
    );

    let good = frame(S0);
    let r = post_frame(addr, "s", &good[..good.len() / 2]);
    assert_eq!(r.status, 400);
    assert!(
        r.body["error"]
            .as_str()
            .unwrap_or("")
            .contains("cannot decode the PNG"),
        "{:?}",
        r.body
    );

    let mut big = good.clone();
    big.resize(4096 + 200, 0);
    let r = post_frame(addr, "s", &big);
    assert_eq!(r.status, 413);
    assert!(
        r.body["error"].as_str().unwrap_or("").contains("4096"),
        "{:?}",
        r.body
    );

    // The connection ends before the declared length.
    let r = request(addr, "POST", "/frame", &[], &good[..20], Some(good.len()));
    assert!((400..500).contains(&r.status), "{}", r.status);

    let r = post_frame(addr, "bad id!", &good);
    assert_eq!(r.status, 400);

    let r = post_frame(addr, "s", b"");
    assert_eq!(r.status, 400);

    let r = post_frame(addr, "s", &good);
    assert_eq!(r.status, 200, "{:?}", r.body);
    assert_eq!(r.body["frame"], 0, "bad frames do not count as frames");
    assert_eq!(request(addr, "GET", "/health", &[], b"", None).status, 200);
}

#[test]
fn the_token_guards_everything_but_health() {
    let config = ServeConfig {
        token: Some("s3cret".into()),
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let r = post_frame(addr, "t", &frame(S0));
    assert_eq!(r.status, 401);
    assert!(r.body["error"].as_str().unwrap_or("").contains("Bearer"));
    let r = request(
        addr,
        "GET",
        "/graph",
        &[("Authorization", "Bearer nope")],
        b"",
        None,
    );
    assert_eq!(r.status, 401);
    let r = request(
        addr,
        "POST",
        "/frame",
        &[("Authorization", "Bearer s3cret")],
        &frame(S0),
        None,
    );
    assert_eq!(r.status, 200, "{:?}", r.body);
    assert_eq!(r.body["session"], "default");
    assert_eq!(request(addr, "GET", "/health", &[], b"", None).status, 200);
    // A token in the URL lands in logs and history: it is not taken.
    let r = request(addr, "GET", "/state?access_token=s3cret", &[], b"", None);
    assert_eq!(r.status, 401);
}

fn ws_handshake(
    addr: SocketAddr,
    protocols: Option<&str>,
) -> Result<(Ws, tungstenite::handshake::client::Response), u16> {
    use tungstenite::client::IntoClientRequest;
    let stream = TcpStream::connect(addr).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    let mut req = format!("ws://{addr}/ws?session=browser")
        .into_client_request()
        .expect("request");
    if let Some(p) = protocols {
        req.headers_mut()
            .insert("Sec-WebSocket-Protocol", p.parse().expect("header"));
    }
    match tungstenite::client::client(req, tungstenite::stream::MaybeTlsStream::Plain(stream)) {
        Ok(pair) => Ok(pair),
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(r))) => {
            Err(r.status().as_u16())
        }
        Err(e) => panic!("handshake failed: {e}"),
    }
}

/// A browser cannot set headers on a WebSocket: its token comes as the
/// subprotocol `asmc.bearer.BASE64URL`, and the server picks `asmc.v2`.
#[test]
fn a_browser_sends_its_token_as_a_websocket_subprotocol() {
    let server = start(
        ServeConfig {
            token: Some("s3cret/+token".into()),
            ..ServeConfig::default()
        },
        1,
    );
    let addr = server.addr;
    // base64url("s3cret/+token") without padding.
    let good = "asmc.v2, asmc.bearer.czNjcmV0Lyt0b2tlbg";
    let (mut ws, resp) = ws_handshake(addr, Some(good)).expect("the right token opens");
    assert_eq!(
        resp.headers()
            .get("sec-websocket-protocol")
            .and_then(|v| v.to_str().ok()),
        Some("asmc.v2")
    );
    ws.send(tungstenite::Message::Binary(frame(S0).into()))
        .expect("send");
    assert_eq!(read_json(&mut ws)["session"], "browser");
    assert_eq!(
        ws_handshake(addr, Some("asmc.v2, asmc.bearer.d3Jvbmc")).err(),
        Some(401),
        "a wrong token"
    );
    assert_eq!(
        ws_handshake(addr, Some("asmc.v2, asmc.bearer.!!!")).err(),
        Some(401),
        "an undecodable token"
    );
    assert_eq!(
        ws_handshake(addr, Some("asmc.v2")).err(),
        Some(401),
        "no token"
    );
}

/// "Start over": a reset puts the session back at the tables' start and
/// counts its frames from 0 again, over HTTP and on the WebSocket.
#[test]
fn a_reset_starts_the_session_over() {
    let server = start(ServeConfig::default(), 1);
    let addr = server.addr;
    for _ in 0..3 {
        post_frame(addr, "bench", &frame(S1));
    }
    let state = request(addr, "GET", "/state?session=bench", &[], b"", None);
    assert_eq!(state.body["confirmed"], "S1");
    let r = request(addr, "POST", "/reset?session=bench", &[], b"", None);
    assert_eq!(r.status, 200, "{:?}", r.body);
    assert_eq!(
        r.body,
        serde_json::json!({"session": "bench", "confirmed": "S0", "reset": true})
    );
    let state = request(addr, "GET", "/state?session=bench", &[], b"", None);
    assert_eq!(state.body["confirmed"], "S0");
    assert_eq!(state.body["frames"], 0);
    assert_eq!(post_frame(addr, "bench", &frame(S1)).body["frame"], 0);

    let mut ws = connect_ws(addr, "bench");
    ws.send(tungstenite::Message::Binary(frame(S1).into()))
        .expect("send");
    assert_eq!(read_json(&mut ws)["frame"], 1);
    ws.send(tungstenite::Message::Text(r#"{"type":"reset"}"#.into()))
        .expect("send reset");
    assert_eq!(
        read_json(&mut ws),
        serde_json::json!({"reset": {"session": "bench", "confirmed": "S0"}})
    );
    ws.send(tungstenite::Message::Binary(frame(S1).into()))
        .expect("send");
    let after = read_json(&mut ws);
    assert_eq!(
        (after["frame"].clone(), after["confirmed"].clone()),
        (0.into(), "S0".into())
    );
    ws.send(tungstenite::Message::Text("hello".into()))
        .expect("send text");
    assert!(read_json(&mut ws)["error"]
        .as_str()
        .unwrap_or("")
        .contains("reset"));
}

/// The web client is served at `/` with a policy that keeps it to its own
/// files, and the pictures the tables name are served behind the token.
#[test]
fn the_client_and_the_state_pictures_are_served() {
    let server = start(
        ServeConfig {
            token: Some("s3cret".into()),
            pictures: Some(fixtures()),
            ..ServeConfig::default()
        },
        1,
    );
    let addr = server.addr;
    let page = request(addr, "GET", "/", &[], b"", None);
    assert_eq!(page.status, 200);
    assert!(
        page.head.contains("content-type: text/html"),
        "{}",
        page.head
    );
    assert!(
        page.head
            .contains("content-security-policy: default-src 'self'"),
        "{}",
        page.head
    );
    let page = page.body.as_str().unwrap_or("").to_string();
    for asset in ["/client/app.js", "/client/app.css"] {
        assert!(page.contains(asset), "the page loads {asset}");
        let r = request(addr, "GET", asset, &[], b"", None);
        assert_eq!(r.status, 200, "{asset}");
        assert!(r.head.contains("x-content-type-options: nosniff"));
    }
    assert_eq!(
        request(addr, "GET", "/client/other.js", &[], b"", None).status,
        404
    );
    let health = request(addr, "GET", "/health", &[], b"", None).body;
    assert_eq!(health["protocol"], 2);
    assert_eq!(health["auth"], true);
    assert_eq!(health["pictures"], true);
    assert_eq!(
        health["input"],
        serde_json::json!({"width": 64, "height": 64})
    );

    let bearer = [("Authorization", "Bearer s3cret")];
    assert_eq!(
        request(addr, "GET", "/pictures/E0.png", &[], b"", None).status,
        401
    );
    let mut s = TcpStream::connect(addr).expect("connect");
    write!(
        s,
        "GET /pictures/E0.png HTTP/1.1\r\nHost: {addr}\r\nAuthorization: Bearer s3cret\r\nConnection: close\r\n\r\n"
    )
    .expect("request");
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("answer");
    let on_disk = std::fs::read(fixtures().join("pictures/E0.png")).expect("fixture picture");
    assert!(raw.starts_with(b"HTTP/1.1 200"));
    assert!(raw.ends_with(&on_disk), "the picture's bytes");
    for other in [
        "/pictures/E9.png",
        "/pictures/..%2Fruntime.json",
        "/pictures/runtime.json",
    ] {
        assert_eq!(
            request(addr, "GET", other, &bearer, b"", None).status,
            404,
            "{other}"
        );
    }
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn connect_ws(addr: SocketAddr, session: &str) -> Ws {
    let stream = TcpStream::connect(addr).expect("connect");
    stream
        .set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    let url = format!("ws://{addr}/ws?session={session}");
    let (ws, _) =
        tungstenite::client::client(url, tungstenite::stream::MaybeTlsStream::Plain(stream))
            .expect("websocket handshake");
    ws
}

fn read_json(ws: &mut Ws) -> Value {
    loop {
        match ws.read().expect("message") {
            tungstenite::Message::Text(t) => return serde_json::from_str(&t).expect("json"),
            tungstenite::Message::Close(_) => panic!("closed"),
            _ => continue,
        }
    }
}

#[test]
fn websocket_streams_events_and_overload_drops_the_oldest_frames() {
    let config = ServeConfig {
        queue: 2,
        max_frame_bytes: 4096,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let mut ws = connect_ws(server.addr, "w");

    // Normal streaming: every frame answered in order.
    for (n, i) in [S0, S0, E0, E0].into_iter().enumerate() {
        ws.send(tungstenite::Message::Binary(frame(i).into()))
            .expect("send");
        let r = read_json(&mut ws);
        assert_eq!(r["frame"], n as u64, "{r}");
        if n == 3 {
            assert_eq!(r["event"], "error");
        }
    }
    ws.send(tungstenite::Message::Text("hello".into()))
        .expect("send");
    assert!(read_json(&mut ws)["error"]
        .as_str()
        .unwrap_or("")
        .contains("binary"));
    let mut big = frame(S0);
    big.resize(5000, 0);
    ws.send(tungstenite::Message::Binary(big.into()))
        .expect("send");
    assert!(read_json(&mut ws)["error"]
        .as_str()
        .unwrap_or("")
        .contains("exceeds"));

    // Overload: the only model session is busy, so frames pile up.
    let held = server.state.pool().checkout();
    let sent = 10;
    for _ in 0..sent {
        ws.send(tungstenite::Message::Binary(frame(S1).into()))
            .expect("send");
    }
    let mut drops = 0;
    // At most `queue` frames wait and one is in the worker: the rest drop.
    while drops < sent - 3 {
        let m = read_json(&mut ws);
        assert!(m.get("dropped").is_some(), "{m}");
        drops += 1;
    }
    let st = request(server.addr, "GET", "/state?session=w", &[], b"", None);
    assert!(
        st.body["queued"].as_u64().unwrap_or(99) <= 2,
        "{:?}",
        st.body
    );
    drop(held);
    let mut answered = 0;
    while drops + answered < sent {
        let m = read_json(&mut ws);
        if m.get("dropped").is_some() {
            drops += 1;
        } else {
            assert_eq!(m["session"], "w", "{m}");
            answered += 1;
        }
    }
    assert!(
        (2..=3).contains(&answered),
        "answered {answered}, dropped {drops}"
    );
    let st = request(server.addr, "GET", "/state?session=w", &[], b"", None);
    assert_eq!(st.body["dropped"], drops as u64);
    assert_eq!(st.body["confirmed"], "S1");
    // Still serving after the overload.
    ws.send(tungstenite::Message::Binary(frame(S1).into()))
        .expect("send");
    assert_eq!(read_json(&mut ws)["confirmed"], "S1");
}

#[test]
fn http_overload_answers_429() {
    let config = ServeConfig {
        queue: 1,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let held = server.state.pool().checkout();
    let clients: Vec<_> = (0..5)
        .map(|_| std::thread::spawn(move || post_frame(addr, "h", &frame(S0)).status))
        .collect();
    // Wait until the session exists and the queue is full, then release.
    let mut dropped = 0;
    for _ in 0..300 {
        let st = request(addr, "GET", "/state?session=h", &[], b"", None);
        dropped = st.body["dropped"].as_u64().unwrap_or(0);
        if dropped >= 3 {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(held);
    let statuses: Vec<u16> = clients
        .into_iter()
        .map(|c| c.join().expect("client"))
        .collect();
    let ok = statuses.iter().filter(|&&s| s == 200).count();
    let too_many = statuses.iter().filter(|&&s| s == 429).count();
    assert_eq!(ok + too_many, 5, "{statuses:?}");
    assert!(too_many >= 3, "{statuses:?} dropped={dropped}");
}

#[test]
fn idle_sessions_make_room_and_busy_ones_do_not() {
    let config = ServeConfig {
        max_sessions: 1,
        session_idle: Duration::ZERO,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    assert_eq!(post_frame(addr, "one", &frame(S0)).status, 200);
    // "one" is idle: "two" takes its place.
    assert_eq!(post_frame(addr, "two", &frame(S0)).status, 200);
    assert_eq!(
        request(addr, "GET", "/state?session=one", &[], b"", None).status,
        404
    );
    // An open WebSocket keeps "two" alive, so "three" is refused.
    let _ws = connect_ws(addr, "two");
    let r = post_frame(addr, "three", &frame(S0));
    assert_eq!(r.status, 503);
    assert!(r.body["error"]
        .as_str()
        .unwrap_or("")
        .contains("too many sessions"));
}

/// Slowloris: headers or a body that trickle in are cut off after the
/// request timeout, a silent WebSocket after its idle time, and a normal
/// client is served meanwhile.
#[test]
fn slow_clients_are_cut_off_and_others_are_served() {
    let config = ServeConfig {
        request_timeout: Duration::from_secs(1),
        ws_idle: Duration::from_secs(1),
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let trickle = |first: &[u8]| {
        let mut s = TcpStream::connect(addr).expect("connect");
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .expect("timeout");
        s.write_all(first).expect("write");
        let started = std::time::Instant::now();
        let mut answer = Vec::new();
        while started.elapsed() < Duration::from_secs(10) {
            let mut buf = [0u8; 1024];
            match s.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => answer.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(_) => break,
            }
            // One more byte now and then, as a slowloris client does.
            if s.write_all(b"a").is_err() {
                break;
            }
        }
        (
            started.elapsed(),
            String::from_utf8_lossy(&answer).into_owned(),
        )
    };
    let (took, _) = trickle(b"POST /frame HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ");
    assert!(took < Duration::from_secs(4), "headers: open for {took:?}");
    let (took, answer) =
        trickle(b"POST /frame HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 100000\r\n\r\n");
    assert!(took < Duration::from_secs(4), "body: open for {took:?}");
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    // Meanwhile and after, frames are served.
    assert_eq!(post_frame(addr, "ok", &frame(S0)).status, 200);

    let mut ws = connect_ws(addr, "quiet");
    let started = std::time::Instant::now();
    loop {
        match ws.read() {
            Ok(tungstenite::Message::Close(Some(c))) => {
                assert!(c.reason.contains("no complete message"), "{c:?}");
                break;
            }
            Ok(_) => continue,
            Err(e) => panic!("expected a close frame, got {e}"),
        }
    }
    assert!(started.elapsed() < Duration::from_secs(4));
}

/// DNS rebinding: a page whose domain name now resolves to 127.0.0.1 sends
/// its own name as `Host`; the service answers only to its addresses,
/// `localhost` and the names it was given.
#[test]
fn requests_naming_a_foreign_host_are_refused() {
    let config = ServeConfig {
        allowed_hosts: vec!["bench.local".into()],
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let port = addr.port();
    let rebound = format!("evil.example:{port}");
    for path in ["/health", "/graph", "/state"] {
        let r = request(addr, "GET", path, &[("Host", &rebound)], b"", None);
        assert_eq!(r.status, 421, "{path}: {:?}", r.body);
        assert!(r.body["error"]
            .as_str()
            .unwrap_or("")
            .contains("evil.example"));
    }
    for ok in [format!("localhost:{port}"), format!("bench.local:{port}")] {
        let r = request(addr, "GET", "/health", &[("Host", &ok)], b"", None);
        assert_eq!(r.status, 200, "{ok}");
    }
}

/// Cross-site requests: any page can make the browser POST to loopback or
/// open a WebSocket there; only the service's own page and listed origins
/// may, and only listed ones get CORS headers.
#[test]
fn foreign_pages_cannot_send_frames_or_open_websockets() {
    let config = ServeConfig {
        allowed_origins: vec!["https://app.example".into()],
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let post = |origin: &str| {
        request(
            addr,
            "POST",
            "/frame",
            &[("Origin", origin), ("Content-Type", "text/plain")],
            &frame(S0),
            None,
        )
    };
    let r = post("http://evil.example");
    assert_eq!(r.status, 403, "{:?}", r.body);
    assert!(!r.head.contains("access-control-allow-origin"));
    let own = format!("http://{addr}");
    assert_eq!(post(&own).status, 200);
    let r = post("https://app.example");
    assert_eq!(r.status, 200, "{:?}", r.body);
    assert!(r
        .head
        .contains("access-control-allow-origin: https://app.example"));
    // The preflight of a listed origin is answered; others are refused.
    let pre = |origin: &str| request(addr, "OPTIONS", "/frame", &[("Origin", origin)], b"", None);
    let r = pre("https://app.example");
    assert_eq!(r.status, 204);
    assert!(r.head.contains("access-control-allow-methods: get, post"));
    assert_eq!(pre("http://evil.example").status, 403);
    // Reading is not refused, but a foreign page gets no CORS header, so
    // its browser keeps the answer from it.
    let r = request(
        addr,
        "GET",
        "/health",
        &[("Origin", "http://evil.example")],
        b"",
        None,
    );
    assert_eq!(r.status, 200);
    assert!(!r.head.contains("access-control-allow-origin"));
    // A WebSocket from a foreign page never opens.
    let stream = TcpStream::connect(addr).expect("connect");
    let mut req = tungstenite::client::IntoClientRequest::into_client_request(format!(
        "ws://{addr}/ws?session=evil"
    ))
    .expect("request");
    req.headers_mut()
        .insert("Origin", "http://evil.example".parse().expect("header"));
    let refused =
        tungstenite::client::client(req, tungstenite::stream::MaybeTlsStream::Plain(stream));
    match refused {
        Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(resp))) => {
            assert_eq!(resp.status(), 403)
        }
        other => panic!("a foreign page's WebSocket opened: {:?}", other.map(|_| ())),
    }
}

/// SIGTERM (a service manager) and Ctrl-C stop the service the same way:
/// no new connections, the frame in flight answered, WebSockets closed
/// with "going away", exit 0.
#[test]
fn signals_stop_the_service_gracefully() {
    use std::io::BufRead;
    use std::process::{Command, Stdio};
    for signal in ["TERM", "INT"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args([
                "serve",
                "--listen",
                "127.0.0.1:0",
                "--grace-secs",
                "5",
                "--tables",
            ])
            .arg(fixtures().join("runtime.json"))
            .arg("--model")
            .arg(fixtures().join("colour_stateyolo.onnx"))
            .stderr(Stdio::piped())
            .spawn()
            .expect("asmc serve starts");
        let mut stderr = std::io::BufReader::new(child.stderr.take().expect("stderr"));
        let mut line = String::new();
        stderr.read_line(&mut line).expect("the listening line");
        let addr: SocketAddr = line
            .split("http://")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|a| a.parse().ok())
            .unwrap_or_else(|| panic!("no address in {line:?}"));
        let mut ws = connect_ws(addr, "stopping");
        ws.send(tungstenite::Message::Binary(frame(S0).into()))
            .expect("send a frame");
        let reply = read_json(&mut ws);
        assert_eq!(reply["session"], "stopping", "{reply}");
        let killed = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status()
            .expect("kill runs");
        assert!(killed.success());
        let close = loop {
            match ws.read() {
                Ok(tungstenite::Message::Close(frame)) => break frame,
                Ok(_) => continue,
                Err(e) => panic!("SIG{signal}: the socket ended without a close frame: {e}"),
            }
        };
        let close = close.expect("a close frame with a code");
        assert_eq!(u16::from(close.code), 1001, "SIG{signal}: {close:?}");
        let started = std::time::Instant::now();
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break status;
            }
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "SIG{signal}: still running"
            );
            std::thread::sleep(Duration::from_millis(50));
        };
        assert_eq!(status.code(), Some(0), "SIG{signal}");
        assert!(
            TcpStream::connect(addr).is_err(),
            "SIG{signal}: still accepting"
        );
    }
}

/// New session ids must not lock clients out: when all sessions are in
/// use, the least recently used idle one makes room at once.
#[test]
fn the_least_recently_used_idle_session_makes_room() {
    let config = ServeConfig {
        max_sessions: 2,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    for id in ["a", "b", "a"] {
        assert_eq!(post_frame(addr, id, &frame(S0)).status, 200, "{id}");
    }
    // "b" is now the least recently used: "c" takes its place, not "a".
    assert_eq!(post_frame(addr, "c", &frame(S0)).status, 200);
    let state =
        |id: &str| request(addr, "GET", &format!("/state?session={id}"), &[], b"", None).status;
    assert_eq!((state("a"), state("b"), state("c")), (200, 404, 200));
    // Sixty-three new ids in a row each get a session.
    for i in 0..63 {
        assert_eq!(
            post_frame(addr, &format!("n{i}"), &frame(S0)).status,
            200,
            "n{i}"
        );
    }
}

/// One session slot, two clients taking it from each other as fast as they
/// can: a frame queued to a session that is being closed must still be
/// answered (it once waited for ever, 6 times in 12,000 requests).
#[test]
fn a_frame_racing_an_eviction_is_answered() {
    let config = ServeConfig {
        max_sessions: 1,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let clients: Vec<_> = (0..2)
        .map(|c| {
            std::thread::spawn(move || {
                let mut statuses = std::collections::BTreeMap::new();
                for i in 0..150 {
                    // `request` panics when no answer comes within 30 s.
                    let r = post_frame(addr, &format!("c{c}-{}", i % 3), &frame(S0));
                    *statuses.entry(r.status).or_insert(0) += 1;
                }
                statuses
            })
        })
        .collect();
    for client in clients {
        let statuses = client.join().expect("every frame was answered");
        assert!(
            statuses.keys().all(|s| [200, 503].contains(s)),
            "{statuses:?}"
        );
        assert!(statuses.get(&200).copied().unwrap_or(0) > 0, "{statuses:?}");
    }
}

fn png(width: u32, height: u32) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    image::RgbImage::new(width, height)
        .write_to(&mut out, image::ImageFormat::Png)
        .expect("encode");
    out.into_inner()
}

/// A small PNG can expand to hundreds of MB: decoded pixels count against
/// one budget for the whole server, taken from the header before decoding.
#[test]
fn decoded_pixels_are_bounded_for_the_whole_server() {
    let config = ServeConfig {
        decode_budget: 8 << 20,
        ..ServeConfig::default()
    };
    let server = start(config, 2);
    let addr = server.addr;
    // 2000 x 2000 takes 28 MB decoded: more than the budget, refused.
    let bomb = png(2000, 2000);
    assert!(bomb.len() < 200_000, "{} bytes", bomb.len());
    let r = post_frame(addr, "bomb", &bomb);
    assert_eq!(r.status, 400, "{:?}", r.body);
    assert!(r.body["error"]
        .as_str()
        .unwrap_or("")
        .contains("decode budget"));
    // 600 x 600 takes 2.5 MB: six in parallel share the budget (three at a
    // time) and all are answered.
    let frames: Vec<_> = (0..6)
        .map(|i| {
            std::thread::spawn(move || post_frame(addr, &format!("p{i}"), &png(600, 600)).status)
        })
        .collect();
    for f in frames {
        assert_eq!(f.join().expect("answered"), 200);
    }
}

/// WebSockets count against --max-connections (they once did not, and
/// each could buffer 16 MiB of an unfinished message): a socket holds a
/// permit while open, and the accept loop holds one for the next client.
/// Whether the last free permit goes to the accept loop or to a new
/// socket's handler is a race, so the test counts how many sockets open
/// before one is refused (503) or left waiting to be accepted.
#[test]
fn websockets_count_as_connections() {
    let config = ServeConfig {
        max_connections: 4,
        ..ServeConfig::default()
    };
    let server = start(config, 1);
    let addr = server.addr;
    let settle = || std::thread::sleep(Duration::from_millis(200));
    let mut open = Vec::new();
    for _ in 0..6 {
        let stream = TcpStream::connect(addr).expect("connect");
        stream
            .set_read_timeout(Some(Duration::from_secs(2)))
            .expect("timeout");
        match tungstenite::client::client(
            format!("ws://{addr}/ws?session=same"),
            tungstenite::stream::MaybeTlsStream::Plain(stream),
        ) {
            Ok((ws, _)) => open.push(ws),
            Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Http(resp))) => {
                assert_eq!(resp.status(), 503);
                break;
            }
            // Not accepted: the connection waits in the backlog.
            Err(tungstenite::HandshakeError::Failure(tungstenite::Error::Io(e)))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                break
            }
            Err(e) => panic!("unexpected handshake failure: {e}"),
        }
        settle();
    }
    assert!(
        (2..=3).contains(&open.len()),
        "{} WebSockets opened with --max-connections 4",
        open.len()
    );
    drop(open.pop());
    // The server frees the slot once it sees the close; on a loaded
    // machine that can take longer than one settle.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    let mut again = loop {
        settle();
        let stream = TcpStream::connect(addr).expect("connect");
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .expect("timeout");
        match tungstenite::client::client(
            format!("ws://{addr}/ws?session=same"),
            tungstenite::stream::MaybeTlsStream::Plain(stream),
        ) {
            Ok((ws, _)) => break ws,
            Err(e) if std::time::Instant::now() < deadline => eprintln!("not yet: {e}"),
            Err(e) => panic!("no WebSocket 10 s after one closed: {e}"),
        }
    };
    again
        .send(tungstenite::Message::Binary(frame(S0).into()))
        .expect("send");
    assert_eq!(read_json(&mut again)["session"], "same");
}
