//! Who is asking: the bearer token and the session a request names.

use super::api_error::ApiError;
use super::config::{DEFAULT_SESSION, SESSION_HEADER};
use super::sessions::ServerState;
use axum::extract::Query;
use axum::http::{HeaderMap, StatusCode};
use std::collections::BTreeMap;

pub(super) type Params = Query<BTreeMap<String, String>>;

pub(super) fn authorize(
    state: &ServerState,
    headers: &HeaderMap,
    params: &Params,
) -> Result<(), ApiError> {
    let Some(expected) = &state.config.token else {
        return Ok(());
    };
    // Browsers cannot set headers on a WebSocket, hence `access_token`.
    let given = headers
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .or_else(|| params.get("access_token").map(String::as_str));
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
