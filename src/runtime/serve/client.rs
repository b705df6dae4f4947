//! The web client, compiled into the binary (`GET /`, `/client/*`), and
//! the state pictures it shows beside an error (`GET /pictures/NAME.png`).

use super::api_error::ApiError;
use super::auth::authorize;
use super::sessions::ServerState;
use crate::runtime::tables::PICTURES_DIR;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;

const INDEX_HTML: &str = include_str!("client/index.html");
const APP_JS: &str = include_str!("client/app.js");
const APP_CSS: &str = include_str!("client/app.css");

/// The page may load only its own files and talk only to this service
/// (`connect-src 'self'` covers its WebSocket); the camera's stream and
/// the pictures' blob URLs are the only other sources.
const CONTENT_SECURITY_POLICY: &str = "default-src 'self'; img-src 'self' blob: data:; \
media-src 'self' blob: mediastream:; connect-src 'self'; style-src 'self'; script-src 'self'; \
object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'self'";

/// A state picture is a thumbnail of a few kB; this bounds a damaged one.
const MAX_PICTURE_BYTES: u64 = 16 << 20;

/// `body` as `content_type`, never sniffed as anything else, with the
/// given caching and no `Referer` sent from the page.
fn typed(body: impl IntoResponse, content_type: &'static str, cache: &'static str) -> Response {
    let mut r = body.into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static(cache));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    r
}

/// A file of the page: always asked again, so that a new asmc never runs
/// an old cached page.
fn file(body: &'static str, content_type: &'static str) -> Response {
    typed(body, content_type, "no-cache")
}

/// `GET /`: the page. It needs no token: it holds no data, and asks for
/// the token itself when the service wants one.
pub(super) async fn index() -> Response {
    let mut r = file(INDEX_HTML, "text/html; charset=utf-8");
    r.headers_mut().insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(CONTENT_SECURITY_POLICY),
    );
    r
}

/// `GET /client/{asset}`: the page's script and style sheet.
pub(super) async fn asset(Path(asset): Path<String>) -> Response {
    match asset.as_str() {
        "app.js" => file(APP_JS, "text/javascript; charset=utf-8"),
        "app.css" => file(APP_CSS, "text/css; charset=utf-8"),
        _ => StatusCode::NOT_FOUND.into_response(),
    }
}

/// `GET /pictures/{name}`: a picture the tables name, read from beside
/// them. Only names listed in the tables are served, so no request can
/// reach another file.
pub(super) async fn picture(
    State(state): State<Arc<ServerState>>,
    headers: HeaderMap,
    Path(name): Path<String>,
) -> Result<Response, ApiError> {
    authorize(&state, &headers)?;
    let wanted = format!("{PICTURES_DIR}/{name}");
    let not_found = || {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no picture `{name}`; the tables name each state's picture"),
        )
    };
    let dir = state.config.pictures.as_ref().ok_or_else(not_found)?;
    if !state
        .tables
        .classes
        .iter()
        .any(|c| c.picture.as_deref() == Some(wanted.as_str()))
    {
        return Err(not_found());
    }
    let path = dir.join(&wanted);
    let bytes = tokio::task::spawn_blocking(move || {
        crate::input::read_capped(&path, MAX_PICTURE_BYTES).map_err(|e| e.to_string())
    })
    .await
    .map_err(|e| ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, e.to_string()))?
    .map_err(|e| {
        ApiError::new(
            StatusCode::NOT_FOUND,
            format!("the picture `{name}` cannot be read: {e}"),
        )
    })?;
    Ok(typed(bytes, "image/png", "private, max-age=300"))
}
