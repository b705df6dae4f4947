//! A frame's way in: the request body read within its limits, and the
//! quick check before a frame takes a queue slot.

use super::api_error::ApiError;
use super::config::ServeConfig;
use crate::runtime::frames::FrameError;
use axum::body::Bytes;
use axum::http::{HeaderMap, StatusCode};

/// The request body, refused when it is declared or turns out larger than
/// a frame may be, and cut off when it arrives too slowly (a slow upload
/// must not hold a connection for ever).
pub(super) async fn read_body(
    config: &ServeConfig,
    headers: &HeaderMap,
    body: axum::body::Body,
) -> Result<Bytes, ApiError> {
    let limit = config.max_frame_bytes;
    let too_large = || {
        ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("frame exceeds the limit of {limit} bytes"),
        )
    };
    let declared = headers
        .get(axum::http::header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    let read = async {
        let mut body = body;
        let mut buf: Vec<u8> = Vec::with_capacity(declared.map_or(0, |n| n as usize));
        while let Some(frame) = std::future::poll_fn(|cx| {
            axum::body::HttpBody::poll_frame(std::pin::Pin::new(&mut body), cx)
        })
        .await
        {
            let frame = frame.map_err(|e| {
                ApiError::new(
                    StatusCode::BAD_REQUEST,
                    format!("cannot read the frame: {e}"),
                )
            })?;
            if let Ok(data) = frame.into_data() {
                if buf.len() + data.len() > limit {
                    return Err(too_large());
                }
                buf.extend_from_slice(&data);
            }
        }
        Ok(Bytes::from(buf))
    };
    tokio::time::timeout(config.request_timeout, read)
        .await
        .unwrap_or_else(|_| {
            Err(ApiError::new(
                StatusCode::REQUEST_TIMEOUT,
                format!(
                    "the frame did not arrive within {} s",
                    config.request_timeout.as_secs_f64()
                ),
            ))
        })
}

/// A quick check before a frame takes a queue slot; the full decode runs
/// in the worker.
pub(super) fn precheck(bytes: &[u8], limit: usize) -> Result<(), ApiError> {
    if bytes.len() > limit {
        return Err(ApiError::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!(
                "frame of {} bytes exceeds the limit of {limit} bytes",
                bytes.len()
            ),
        ));
    }
    match image::guess_format(bytes) {
        Ok(image::ImageFormat::Png | image::ImageFormat::Jpeg) => Ok(()),
        _ => Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            FrameError::UnknownFormat(if bytes.is_empty() {
                ": empty body".into()
            } else {
                String::new()
            })
            .to_string(),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precheck_refuses_non_images_and_oversized_frames() {
        let png = b"\x89PNG\r\n\x1a\n0000";
        assert!(precheck(png, 100).is_ok());
        assert_eq!(
            precheck(png, 4).unwrap_err().status,
            StatusCode::PAYLOAD_TOO_LARGE
        );
        assert_eq!(
            precheck(b"GIF89a", 100).unwrap_err().status,
            StatusCode::BAD_REQUEST
        );
    }
}
