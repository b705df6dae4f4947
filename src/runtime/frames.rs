//! Reading camera frames: PNG/JPEG bytes with size limits, image files, and
//! folders of frames in name order.

use image::{ImageFormat, RgbImage};
use std::io::Cursor;
use std::path::{Path, PathBuf};

/// Largest frame side accepted; a 16k image is far beyond any headset
/// camera and caps what a tiny compressed "image bomb" can expand to.
pub const MAX_SIDE: u32 = 16_384;
/// Most memory the decoder may allocate for one frame.
pub const MAX_DECODE_BYTES: u64 = 256 * 1024 * 1024;
/// The largest frame file read; compressed, a frame is far smaller than
/// its decoded pixels.
pub const MAX_FRAME_FILE_BYTES: u64 = MAX_DECODE_BYTES;

/// Why a frame could not be read.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// Neither PNG nor JPEG.
    #[error("not a PNG or JPEG image{0}")]
    UnknownFormat(String),
    /// Recognised, but the data is broken or truncated.
    #[error("cannot decode the {format} image: {reason}")]
    Corrupt {
        format: &'static str,
        reason: String,
    },
    /// Too large once decoded; refused from the header, before the pixels
    /// are allocated.
    #[error(
        "image too large ({0}): a frame may be at most {side} pixels a side and {mib} MiB decoded",
        side = MAX_SIDE,
        mib = MAX_DECODE_BYTES >> 20
    )]
    TooLarge(String),
    /// The file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A path given as frames yielded nothing.
    #[error("{0}")]
    NoFrames(String),
}

/// The bytes that decoding `bytes` holds at its peak, read from the image
/// header without decoding: the decoder's RGBA pixels and their RGB copy.
pub fn decode_cost(bytes: &[u8]) -> Result<u64, FrameError> {
    let format =
        image::guess_format(bytes).map_err(|_| FrameError::UnknownFormat(String::new()))?;
    let (w, h) = image::ImageReader::with_format(Cursor::new(bytes), format)
        .into_dimensions()
        .map_err(|e| FrameError::Corrupt {
            format: if format == ImageFormat::Png {
                "PNG"
            } else {
                "JPEG"
            },
            reason: e.to_string(),
        })?;
    Ok(u64::from(w) * u64::from(h) * (4 + 3))
}

/// Decodes PNG or JPEG bytes into RGB, refusing other formats and frames
/// beyond the limits.
pub fn decode_frame(bytes: &[u8]) -> Result<RgbImage, FrameError> {
    let format = match image::guess_format(bytes) {
        Ok(f @ (ImageFormat::Png | ImageFormat::Jpeg)) => f,
        Ok(other) => {
            return Err(FrameError::UnknownFormat(format!(
                " (looks like {other:?})"
            )))
        }
        Err(_) if bytes.is_empty() => return Err(FrameError::UnknownFormat(": empty body".into())),
        Err(_) => return Err(FrameError::UnknownFormat(String::new())),
    };
    let name = if format == ImageFormat::Png {
        "PNG"
    } else {
        "JPEG"
    };
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), format);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    reader.limits(limits);
    match reader.decode() {
        Ok(img) => Ok(img.into_rgb8()),
        Err(image::ImageError::Limits(e)) => Err(FrameError::TooLarge(e.to_string())),
        Err(e) => Err(FrameError::Corrupt {
            format: name,
            reason: e.to_string(),
        }),
    }
}

/// Reads and decodes one frame file.
pub fn load_frame(path: &Path) -> Result<RgbImage, FrameError> {
    let bytes =
        crate::input::read_capped(path, MAX_FRAME_FILE_BYTES).map_err(|e| FrameError::Io {
            path: path.to_path_buf(),
            source: e.into(),
        })?;
    decode_frame(&bytes)
}

/// A PNG or JPEG file, by its extension.
pub fn is_frame_file(p: &Path) -> bool {
    p.is_file()
        && p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
}

/// Expands the given paths into frame files: a file stays as given (in the
/// given order), a folder becomes its PNG/JPEG files sorted by name.
pub fn expand_frames(paths: &[PathBuf]) -> Result<Vec<PathBuf>, FrameError> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = std::fs::read_dir(p).map_err(|source| FrameError::Io {
                path: p.clone(),
                source,
            })?;
            let mut files = Vec::new();
            for e in entries {
                let e = e.map_err(|source| FrameError::Io {
                    path: p.clone(),
                    source,
                })?;
                if is_frame_file(&e.path()) {
                    files.push(e.path());
                }
            }
            if files.is_empty() {
                return Err(FrameError::NoFrames(format!(
                    "folder {} holds no .png, .jpg or .jpeg frames",
                    p.display()
                )));
            }
            files.sort();
            out.extend(files);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(FrameError::Io {
                path: p.clone(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            });
        }
    }
    if out.is_empty() {
        return Err(FrameError::NoFrames("no frames given".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32) -> Vec<u8> {
        let img = RgbImage::from_pixel(w, h, image::Rgb([10, 20, 30]));
        let mut buf = Cursor::new(Vec::new());
        img.write_to(&mut buf, ImageFormat::Png).expect("encode");
        buf.into_inner()
    }

    #[test]
    fn decodes_png_and_refuses_garbage_and_truncation() {
        let bytes = png(8, 4);
        let img = decode_frame(&bytes).expect("decodes");
        assert_eq!((img.width(), img.height()), (8, 4));
        assert!(matches!(
            decode_frame(b"hello"),
            Err(FrameError::UnknownFormat(_))
        ));
        assert!(matches!(
            decode_frame(b""),
            Err(FrameError::UnknownFormat(_))
        ));
        let cut = &bytes[..bytes.len() / 2];
        assert!(matches!(decode_frame(cut), Err(FrameError::Corrupt { .. })));
    }

    #[test]
    fn decodes_jpeg() {
        let img = RgbImage::from_pixel(16, 8, image::Rgb([200, 40, 40]));
        let mut buf = Cursor::new(Vec::new());
        img.write_to(&mut buf, ImageFormat::Jpeg).expect("encode");
        let back = decode_frame(buf.get_ref()).expect("decodes");
        assert_eq!((back.width(), back.height()), (16, 8));
        assert!(back.get_pixel(8, 4)[0] > 180);
    }

    /// CRC-32 (IEEE) as PNG chunks use it, so that an edited header is
    /// read as valid and the size limit, not the checksum, rejects it.
    fn crc32(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 == 1 {
                    (crc >> 1) ^ 0xEDB8_8320
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// A 1x1 PNG whose header claims `w` x `h` pixels, checksum fixed.
    fn png_claiming(w: u32, h: u32) -> Vec<u8> {
        let mut bytes = png(1, 1);
        bytes[16..20].copy_from_slice(&w.to_be_bytes());
        bytes[20..24].copy_from_slice(&h.to_be_bytes());
        let crc = crc32(&bytes[12..29]);
        bytes[29..33].copy_from_slice(&crc.to_be_bytes());
        bytes
    }

    #[test]
    fn the_size_limits_refuse_frames_from_their_header() {
        // Wider than MAX_SIDE, a real (and tiny) image.
        let wide = png(MAX_SIDE + 1, 1);
        assert!(wide.len() < 4096, "{} bytes", wide.len());
        let err = decode_frame(&wide).unwrap_err();
        assert!(matches!(err, FrameError::TooLarge(_)), "{err}");
        assert!(err.to_string().contains("16384 pixels a side"), "{err}");
        // Within the side limit, but 768 MB of pixels: the header alone
        // is refused, nothing that size is allocated.
        let err = decode_frame(&png_claiming(16_000, 16_000)).unwrap_err();
        assert!(matches!(err, FrameError::TooLarge(_)), "{err}");
        let err = decode_frame(&png_claiming(20_000, 20_000)).unwrap_err();
        assert!(matches!(err, FrameError::TooLarge(_)), "{err}");
        // The largest frame a headset sends passes.
        assert!(decode_frame(&png(1920, 1080)).is_ok());
    }

    #[test]
    fn refuses_huge_dimensions_before_allocating() {
        // A valid PNG header claiming 20000x20000 pixels.
        let mut bytes = png(1, 1);
        bytes[16..20].copy_from_slice(&20_000u32.to_be_bytes());
        bytes[20..24].copy_from_slice(&20_000u32.to_be_bytes());
        let err = decode_frame(&bytes).unwrap_err();
        assert!(
            matches!(err, FrameError::TooLarge(_) | FrameError::Corrupt { .. }),
            "{err}"
        );
    }

    #[test]
    fn folders_expand_sorted_and_files_keep_order() {
        let dir = tempfile::tempdir().expect("tempdir");
        for name in ["b.png", "a.PNG", "c.jpg", "notes.txt"] {
            std::fs::write(dir.path().join(name), png(1, 1)).expect("write");
        }
        let got = expand_frames(&[dir.path().to_path_buf()]).expect("frames");
        let names: Vec<_> = got
            .iter()
            .map(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .unwrap_or("")
                    .to_string()
            })
            .collect();
        assert_eq!(names, vec!["a.PNG", "b.png", "c.jpg"]);
        let files = vec![dir.path().join("c.jpg"), dir.path().join("a.PNG")];
        assert_eq!(expand_frames(&files).expect("frames"), files);
        assert!(expand_frames(&[dir.path().join("nope.png")]).is_err());
        let empty = tempfile::tempdir().expect("tempdir");
        assert!(expand_frames(&[empty.path().to_path_buf()]).is_err());
    }
}
