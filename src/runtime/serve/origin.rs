//! What a browser may do: a page of any site can make the user's browser
//! send requests to a service on the user's machine. Two checks close
//! that: the `Host` a request names must be this service's (a page that
//! rebinds its own domain name to 127.0.0.1 sends its own name), and a
//! request that changes something — a WebSocket upgrade or anything but
//! GET — must come from the service's own page or an origin the operator
//! allowed. CORS headers go to allowed origins only.

use super::api_error::ApiError;
use super::sessions::ServerState;
use axum::extract::{Request, State};
use axum::http::header::{HeaderValue, HOST, ORIGIN, UPGRADE, VARY};
use axum::http::{HeaderMap, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::net::{Ipv4Addr, Ipv6Addr};
use std::sync::Arc;

/// The name of `host` (a `Host` header value) without its port.
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    host.rsplit_once(':').map_or(host, |(name, _)| name)
}

/// An address, `localhost`, or a name the operator listed: never a name
/// that an attacker's DNS could point at this machine.
pub(super) fn host_allowed(host: &str, allowed: &[String]) -> bool {
    let name = host_name(host.trim());
    name.eq_ignore_ascii_case("localhost")
        || name.parse::<Ipv4Addr>().is_ok()
        || name.parse::<Ipv6Addr>().is_ok()
        || allowed.iter().any(|a| a.eq_ignore_ascii_case(name))
}

/// The page's origin is the service's own: `http(s)://` and the `Host`
/// the request was sent to.
fn same_origin(origin: &str, host: Option<&str>) -> bool {
    let authority = origin
        .strip_prefix("http://")
        .or_else(|| origin.strip_prefix("https://"));
    matches!((authority, host), (Some(a), Some(h)) if a.eq_ignore_ascii_case(h.trim()))
}

fn changes_something(method: &Method, headers: &HeaderMap) -> bool {
    let upgrade = headers
        .get(UPGRADE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.eq_ignore_ascii_case("websocket"));
    upgrade || !(method == Method::GET || method == Method::HEAD)
}

fn refused(origin: &str) -> Response {
    ApiError::new(
        StatusCode::FORBIDDEN,
        format!(
            "requests from the page at `{origin}` are refused: only the service's own page and the origins it was started with (--allow-origin) may send frames"
        ),
    )
    .into_response()
}

/// The checks above, before any route.
pub(super) async fn guard(
    State(state): State<Arc<ServerState>>,
    request: Request,
    next: Next,
) -> Response {
    let config = &state.config;
    let headers = request.headers();
    let host = headers
        .get(HOST)
        .and_then(|v| v.to_str().ok())
        .map(str::to_owned)
        .or_else(|| request.uri().authority().map(|a| a.to_string()));
    if let Some(h) = &host {
        if !host_allowed(h, &config.allowed_hosts) {
            return ApiError::new(
                StatusCode::MISDIRECTED_REQUEST,
                format!(
                    "this service does not answer to the name `{}`",
                    host_name(h)
                ),
            )
            .into_response();
        }
    }
    let origin = headers
        .get(ORIGIN)
        .and_then(|v| v.to_str().ok())
        .map(str::to_owned);
    let listed = origin
        .as_deref()
        .is_some_and(|o| config.allowed_origins.iter().any(|a| a == o));
    if request.method() == Method::OPTIONS {
        return match (&origin, listed) {
            (Some(o), true) => preflight(o),
            (Some(o), false) => refused(o),
            (None, _) => StatusCode::NO_CONTENT.into_response(),
        };
    }
    if let Some(o) = &origin {
        if changes_something(request.method(), headers)
            && !listed
            && !same_origin(o, host.as_deref())
        {
            return refused(o);
        }
    }
    let mut response = next.run(request).await;
    if let (Some(o), true) = (&origin, listed) {
        allow(response.headers_mut(), o);
    }
    response
}

fn allow(headers: &mut HeaderMap, origin: &str) {
    if let Ok(v) = HeaderValue::from_str(origin) {
        headers.insert("access-control-allow-origin", v);
        headers.insert(VARY, HeaderValue::from_static("Origin"));
    }
}

fn preflight(origin: &str) -> Response {
    let mut response = StatusCode::NO_CONTENT.into_response();
    let headers = response.headers_mut();
    allow(headers, origin);
    headers.insert(
        "access-control-allow-methods",
        HeaderValue::from_static("GET, POST"),
    );
    headers.insert(
        "access-control-allow-headers",
        HeaderValue::from_static("authorization, content-type, x-asmc-session"),
    );
    headers.insert("access-control-max-age", HeaderValue::from_static("600"));
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hosts_are_addresses_localhost_or_listed_names() {
        let none: Vec<String> = Vec::new();
        for ok in [
            "127.0.0.1:8765",
            "localhost:8765",
            "[::1]:8765",
            "192.168.1.20:8765",
            "LOCALHOST",
        ] {
            assert!(host_allowed(ok, &none), "{ok}");
        }
        for bad in [
            "evil.example:8765",
            "127.0.0.1.evil.example",
            "localhost.evil:80",
            "",
        ] {
            assert!(!host_allowed(bad, &none), "{bad}");
        }
        assert!(host_allowed("bench.local:8765", &["bench.local".into()]));
    }

    #[test]
    fn the_own_origin_is_the_host_the_request_went_to() {
        assert!(same_origin("http://127.0.0.1:8765", Some("127.0.0.1:8765")));
        assert!(same_origin(
            "https://bench.local:8765",
            Some("bench.local:8765")
        ));
        assert!(!same_origin("http://evil.example", Some("127.0.0.1:8765")));
        assert!(!same_origin("null", Some("127.0.0.1:8765")));
        assert!(!same_origin("http://127.0.0.1:8765", None));
    }
}
