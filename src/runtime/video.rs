//! Frames of a video file, a camera or a stream, decoded by the `ffmpeg`
//! command-line tool in a child process.
//!
//! ffmpeg writes each frame as a binary PPM (`P6 W H 255` and raw RGB), so
//! every frame says its own size: rotated phone videos and streams that
//! change resolution need no probing. Its `showinfo` filter logs each
//! frame's presentation time on stderr, in frame order, which gives the
//! events their media timestamps.

use super::frames::{is_frame_file, MAX_DECODE_BYTES, MAX_SIDE};
use image::RgbImage;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// How many of ffmpeg's last log lines an error quotes.
const LOG_TAIL: usize = 4;

/// Why a video gave no (more) frames.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// `ffmpeg` could not be started.
    #[error("cannot run `ffmpeg` to decode {source_name}: {reason}; install it (Debian and Ubuntu: `apt install ffmpeg`) or pass the frames as PNG or JPEG images")]
    NoFfmpeg { source_name: String, reason: String },
    /// ffmpeg stopped with an error: unreadable input, a truncated file, a
    /// stream that went away.
    #[error("ffmpeg cannot read {source_name} (after {frames} frame(s)): {log}")]
    Decode {
        source_name: String,
        frames: u64,
        log: String,
    },
    /// ffmpeg wrote something that is not a frame of a sane size.
    #[error("ffmpeg gave a bad frame {frame} of {source_name}: {reason}")]
    BadFrame {
        source_name: String,
        frame: u64,
        reason: String,
    },
}

/// Whether a frame argument is a video source rather than an image or a
/// folder of images: a URL (`rtsp://…`), a device (`/dev/video0`), or a
/// file that is not a PNG or JPEG.
pub fn is_video_source(arg: &Path) -> bool {
    let text = arg.to_string_lossy();
    if text.contains("://") {
        return true;
    }
    if text.starts_with("/dev/") {
        return true;
    }
    arg.is_file() && !is_frame_file(arg)
}

/// A running ffmpeg and the frames it has not yet given.
pub struct Video {
    source_name: String,
    child: Child,
    frames: BufReader<ChildStdout>,
    times: Receiver<f64>,
    log: Arc<Mutex<VecDeque<String>>>,
    log_reader: Option<JoinHandle<()>>,
    count: u64,
    fps: Option<f64>,
}

impl Video {
    /// Starts decoding `source`; `fps` subsamples to that frame rate.
    pub fn open(source: &Path, fps: Option<f64>) -> Result<Video, VideoError> {
        let source_name = source.display().to_string();
        let mut cmd = Command::new("ffmpeg");
        cmd.args(["-hide_banner", "-nostdin", "-nostats", "-loglevel", "info"]);
        // Stop at the first damaged packet instead of decoding on past it:
        // the run then says where the video broke.
        cmd.arg("-xerror");
        if source_name.starts_with("/dev/video") {
            cmd.args(["-f", "v4l2"]);
        }
        cmd.arg("-i").arg(source);
        let filter = match fps {
            Some(f) => format!("fps={f},showinfo"),
            None => "showinfo".to_string(),
        };
        cmd.args(["-map", "0:v:0", "-vf", &filter, "-fps_mode", "passthrough"]);
        cmd.args(["-f", "image2pipe", "-c:v", "ppm", "-pix_fmt", "rgb24", "-"]);
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut child = cmd.spawn().map_err(|e| VideoError::NoFfmpeg {
            source_name: source_name.clone(),
            reason: e.to_string(),
        })?;
        let (stdout, stderr) = match (child.stdout.take(), child.stderr.take()) {
            (Some(o), Some(e)) => (o, e),
            _ => unreachable!("both pipes were requested"),
        };
        let (tx, times) = std::sync::mpsc::channel();
        let log = Arc::new(Mutex::new(VecDeque::new()));
        let tail = log.clone();
        let log_reader = std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                if line.contains("showinfo") {
                    // One line per frame carries its time; the filter's
                    // other lines (colour, side data) are not the log.
                    if line.contains(" n:") {
                        let _ = tx.send(presentation_time(&line).unwrap_or(f64::NAN));
                    }
                } else if !line.trim().is_empty() {
                    let mut tail = tail.lock().unwrap_or_else(|p| p.into_inner());
                    if tail.len() == LOG_TAIL {
                        tail.pop_front();
                    }
                    tail.push_back(line.trim().to_string());
                }
            }
        });
        Ok(Video {
            source_name,
            child,
            frames: BufReader::new(stdout),
            times,
            log,
            log_reader: Some(log_reader),
            count: 0,
            fps,
        })
    }

    /// The next frame and its media time in milliseconds, `None` at the
    /// end of a video ffmpeg read without error.
    pub fn next_frame(&mut self) -> Option<Result<(RgbImage, f64), VideoError>> {
        match read_ppm(&mut self.frames) {
            Ok(Some(image)) => {
                let frame = self.count;
                self.count += 1;
                // showinfo logs a frame before ffmpeg encodes it, so its time
                // has come by now; without one (a filter that stayed silent)
                // the frame rate gives it.
                let t = self
                    .times
                    .recv()
                    .ok()
                    .filter(|t| t.is_finite())
                    .unwrap_or(frame as f64 / self.fps.unwrap_or(30.0));
                Some(Ok((image, (t * 10_000.0).round() / 10.0)))
            }
            Ok(None) => self.finish().err().map(Err),
            Err(reason) => {
                let _ = self.child.kill();
                Some(Err(VideoError::BadFrame {
                    source_name: self.source_name.clone(),
                    frame: self.count,
                    reason,
                }))
            }
        }
    }

    /// Waits for ffmpeg after its last frame; an exit with an error is the
    /// error of the whole video.
    fn finish(&mut self) -> Result<(), VideoError> {
        let status = self.child.wait();
        if let Some(reader) = self.log_reader.take() {
            let _ = reader.join();
        }
        match status {
            Ok(s) if s.success() => Ok(()),
            other => {
                let log: Vec<String> = self
                    .log
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .iter()
                    .cloned()
                    .collect();
                let log = match (log.is_empty(), other) {
                    (false, _) => log.join(" | "),
                    (true, Ok(s)) => format!("ffmpeg exited with {s}"),
                    (true, Err(e)) => format!("waiting for ffmpeg failed: {e}"),
                };
                Err(VideoError::Decode {
                    source_name: self.source_name.clone(),
                    frames: self.count,
                    log,
                })
            }
        }
    }
}

impl Drop for Video {
    fn drop(&mut self) {
        // A run that stops early (a model error, a closed stdout) must not
        // leave ffmpeg reading a camera.
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The `pts_time:` of a showinfo line, in seconds.
fn presentation_time(line: &str) -> Option<f64> {
    let rest = line.split_once(" pts_time:")?.1;
    rest.split_whitespace().next()?.parse().ok()
}

/// One binary PPM (`P6`, maxval 255) from `r`; `Ok(None)` at a clean end.
fn read_ppm(r: &mut impl BufRead) -> Result<Option<RgbImage>, String> {
    if r.fill_buf().map_err(|e| e.to_string())?.is_empty() {
        return Ok(None);
    }
    let mut fields = Vec::with_capacity(4);
    while fields.len() < 4 {
        fields.push(header_field(r)?);
    }
    if fields[0] != "P6" {
        return Err(format!("expected a P6 header, got `{}`", fields[0]));
    }
    let number = |s: &str| {
        s.parse::<u32>()
            .map_err(|_| format!("`{s}` is not a number in a PPM header"))
    };
    let (w, h, max) = (
        number(&fields[1])?,
        number(&fields[2])?,
        number(&fields[3])?,
    );
    if max != 255 {
        return Err(format!("{max} levels per channel; expected 255"));
    }
    let bytes = u64::from(w) * u64::from(h) * 3;
    if w == 0 || h == 0 || w > MAX_SIDE || h > MAX_SIDE || bytes > MAX_DECODE_BYTES {
        return Err(format!(
            "{w} x {h} pixels; a frame may be at most {MAX_SIDE} pixels a side and {} MiB",
            MAX_DECODE_BYTES >> 20
        ));
    }
    let mut pixels = vec![0; bytes as usize];
    r.read_exact(&mut pixels)
        .map_err(|e| format!("the frame's pixels were cut off: {e}"))?;
    RgbImage::from_raw(w, h, pixels)
        .map(Some)
        .ok_or_else(|| "pixel count does not match the size".to_string())
}

/// A whitespace-separated header field; the one whitespace byte after the
/// last field (maxval) is consumed with it, as the format says.
fn header_field(r: &mut impl BufRead) -> Result<String, String> {
    let mut field = String::new();
    let mut byte = [0u8; 1];
    loop {
        if r.read(&mut byte).map_err(|e| e.to_string())? == 0 {
            return Err("the stream ended inside a frame header".into());
        }
        let c = byte[0];
        if c.is_ascii_whitespace() {
            if field.is_empty() {
                continue;
            }
            return Ok(field);
        }
        if field.len() >= 16 {
            return Err("a PPM header field longer than 16 bytes".into());
        }
        field.push(char::from(c));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ppm_frames_are_read_one_after_another() {
        let mut data = b"P6\n2 1\n255\n".to_vec();
        data.extend_from_slice(&[1, 2, 3, 4, 5, 6]);
        data.extend_from_slice(b"P6 1 1 255\n");
        data.extend_from_slice(&[7, 8, 9]);
        let mut r = std::io::Cursor::new(data);
        let a = read_ppm(&mut r).expect("first").expect("a frame");
        assert_eq!(
            (a.width(), a.height(), a.as_raw().as_slice()),
            (2, 1, &[1, 2, 3, 4, 5, 6][..])
        );
        let b = read_ppm(&mut r).expect("second").expect("a frame");
        assert_eq!(b.as_raw().as_slice(), &[7, 8, 9]);
        assert!(read_ppm(&mut r).expect("end").is_none());
    }

    #[test]
    fn bad_ppm_frames_are_refused() {
        for (data, says) in [
            (&b"P5\n1 1\n255\n\0"[..], "P6"),
            (b"P6\n1 1\n65535\n\0\0", "levels"),
            (b"P6\n99999 1\n255\n", "at most"),
            (b"P6\n2 2\n255\n\0\0\0", "cut off"),
            (b"P6\n2", "ended inside"),
        ] {
            let err = read_ppm(&mut std::io::Cursor::new(data.to_vec())).unwrap_err();
            assert!(err.contains(says), "{err}");
        }
    }

    #[test]
    fn showinfo_lines_give_the_presentation_time() {
        let line = "[Parsed_showinfo_0 @ 0x55d] n:   3 pts:   3072 pts_time:0.2     duration:512";
        assert_eq!(presentation_time(line), Some(0.2));
        assert_eq!(presentation_time("frame=  10 fps=0.0"), None);
    }

    #[test]
    fn urls_devices_and_other_files_are_videos() {
        assert!(is_video_source(Path::new("rtsp://camera.local/stream")));
        assert!(is_video_source(Path::new("/dev/video0")));
        let dir = tempfile::tempdir().expect("tempdir");
        let clip = dir.path().join("clip.mp4");
        std::fs::write(&clip, b"x").expect("write");
        assert!(is_video_source(&clip));
        let frame = dir.path().join("frame.PNG");
        std::fs::write(&frame, b"x").expect("write");
        assert!(!is_video_source(&frame));
        assert!(!is_video_source(dir.path()));
    }
}
