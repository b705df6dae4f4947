//! Who is asking: the bearer token and the session a request names.

use super::api_error::ApiError;
use super::config::{DEFAULT_SESSION, SESSION_HEADER};
use super::sessions::ServerState;
use axum::extract::Query;
use axum::http::{HeaderMap, StatusCode};
use base64::engine::general_purpose::URL_SAFE_NO_PAD;
use base64::Engine;
use std::collections::BTreeMap;

pub(super) type Params = Query<BTreeMap<String, String>>;

/// The WebSocket subprotocol of this protocol version; a client that
/// offers subprotocols gets this one selected.
pub(super) const SUBPROTOCOL: &str = "asmc.v2";
/// Browsers cannot set headers on a WebSocket, so a browser's token comes
/// as the subprotocol `asmc.bearer.BASE64URL(TOKEN)`: unlike a query
/// parameter it lands in no log, history or `Referer`.
const TOKEN_SUBPROTOCOL: &str = "asmc.bearer.";

/// Checks the bearer token of a request: the `Authorization` header.
pub(super) fn authorize(state: &ServerState, headers: &HeaderMap) -> Result<(), ApiError> {
    check_token(state, bearer_header(headers))
}

/// Checks the token of a WebSocket handshake: the `Authorization` header,
/// or else the token subprotocol.
pub(super) fn authorize_ws(state: &ServerState, headers: &HeaderMap) -> Result<(), ApiError> {
    let from_subprotocol = || {
        offered_subprotocols(headers)
            .find_map(|p| p.strip_prefix(TOKEN_SUBPROTOCOL).map(str::to_string))
            .map(|encoded| {
                URL_SAFE_NO_PAD
                    .decode(encoded.trim_end_matches('='))
                    .ok()
                    .and_then(|b| String::from_utf8(b).ok())
                    // Undecodable: a wrong token, not a missing one.
                    .unwrap_or_default()
            })
    };
    match bearer_header(headers) {
        Some(t) => check_token(state, Some(t)),
        None => check_token(state, from_subprotocol().as_deref()),
    }
}

/// The subprotocols a WebSocket handshake offers, in order.
fn offered_subprotocols(headers: &HeaderMap) -> impl Iterator<Item = &str> {
    headers
        .get_all(axum::http::header::SEC_WEBSOCKET_PROTOCOL)
        .into_iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(str::trim)
}

fn bearer_header(headers: &HeaderMap) -> Option<&str> {
    headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
}

fn check_token(state: &ServerState, given: Option<&str>) -> Result<(), ApiError> {
    let Some(expected) = &state.config.token else {
        return Ok(());
    };
    match given {
        Some(g) if constant_time_eq(g.as_bytes(), expected.as_bytes()) => Ok(()),
        Some(_) => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "wrong bearer token",
        )),
        None => Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "missing `Authorization: Bearer <token>`",
        )),
    }
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

pub(super) fn session_id(headers: &HeaderMap, params: &Params) -> Result<String, ApiError> {
    let id = match headers.get(SESSION_HEADER) {
        Some(v) => v
            .to_str()
            .map_err(|_| ApiError::new(StatusCode::BAD_REQUEST, "session id is not text"))?
            .to_string(),
        None => params
            .get("session")
            .cloned()
            .unwrap_or_else(|| DEFAULT_SESSION.to_string()),
    };
    let ok = !id.is_empty()
        && id.len() <= 64
        && id
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_' || b == b'.');
    if ok {
        Ok(id)
    } else {
        Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            "session id must be 1-64 characters of letters, digits, `-`, `_` or `.`",
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(pairs: &[(&str, &str)]) -> Params {
        Query(
            pairs
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        )
    }

    #[test]
    fn session_ids_come_from_header_or_query_and_are_checked() {
        let mut h = HeaderMap::new();
        assert_eq!(
            session_id(&h, &params(&[])).expect("default"),
            DEFAULT_SESSION
        );
        assert_eq!(
            session_id(&h, &params(&[("session", "hl2-a")])).expect("query"),
            "hl2-a"
        );
        h.insert(SESSION_HEADER, "from_header".parse().expect("header value"));
        assert_eq!(
            session_id(&h, &params(&[("session", "q")])).expect("header wins"),
            "from_header"
        );
        let long = "x".repeat(65);
        assert!(session_id(&HeaderMap::new(), &params(&[("session", &long)])).is_err());
        assert!(session_id(&HeaderMap::new(), &params(&[("session", "a/b")])).is_err());
    }

    #[test]
    fn tokens_compare_exactly() {
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
    }
}
