#!/usr/bin/env python3
"""Stream images or a video to `asmc serve` and print its replies.

INPUT is a folder of PNG/JPEG images (sent in name order) or anything the
`ffmpeg` command-line tool opens: a video file, a camera (/dev/video0), a
stream URL (rtsp://...). The frames go to the server's WebSocket (GET /ws,
docs/protocol.md); every frame reply is printed on stdout as one JSON line,
with the fields the server sent, as `asmc run` prints its events. Drop
notices, refused frames and errors go to stderr. Standard library only.

examples:
  # the server, on the runtime test fixture
  asmc serve --tables tests/fixtures/runtime/runtime.json \\
             --model tests/fixtures/runtime/colour_stateyolo.onnx
  # a folder of frames; the state changes only
  python3 tools/asmc_client.py --events-only tests/fixtures/runtime/frames
  #   {"session":"default","frame":4,"t_ms":7.5,...,"confirmed":"E0","event":"error",
  #    "from":"S0","to":"E0",...,"message":"red mounted on base.b instead of base.a",...}
  # a video at 10 frames a second, on a server that wants a token
  ASMC_SERVE_TOKEN=s3cret python3 tools/asmc_client.py \\
      --url http://192.168.1.20:8765 --session bench --fps 10 assembly.mp4
  # start the session over, then stream the camera
  python3 tools/asmc_client.py --session bench --reset /dev/video0

token: --token-file FILE (its first line), else $ASMC_SERVE_TOKEN; sent as
the `Authorization: Bearer` header of the WebSocket handshake, never in
the URL. --url https://... connects with TLS (wss://); --cacert FILE
trusts a self-signed certificate, --insecure accepts any.

exit status:
  0  every frame was sent and answered
  1  server or connection error: refused handshake (the HTTP status and
     the server's reason are printed), lost connection, no answer, a frame
     the server refused
  2  usage or input error: bad arguments, unreadable token file, empty
     folder, a file that is not PNG/JPEG, no ffmpeg, a video ffmpeg cannot
     read, a stream that breaks off or stalls
The replies printed before an error are kept.
"""

import argparse
import base64
import hashlib
import json
import os
import queue
import re
import shutil
import socket
import ssl
import struct
import subprocess
import sys
import threading
import time
import urllib.parse

EXIT_OK, EXIT_SERVER, EXIT_INPUT = 0, 1, 2
SUBPROTOCOL = "asmc.v2"
WS_GUID = "258EAFA5-E914-47DA-95CA-C5AB0DC85B11"
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
PNG_MAGIC, JPEG_MAGIC = b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff"
MAX_FRAME_BYTES = 64 << 20  # a frame from ffmpeg, or a message from the server
PING_EVERY_S = 20.0  # below the server's --ws-idle-secs (60)

OP_CONT, OP_TEXT, OP_BINARY, OP_CLOSE, OP_PING, OP_PONG = 0x0, 0x1, 0x2, 0x8, 0x9, 0xA


class ClientError(Exception):
    """A failure to report in one line and exit with `code`."""

    def __init__(self, message, code):
        super().__init__(message)
        self.code = code


def server_error(message):
    return ClientError(message, EXIT_SERVER)


def input_error(message):
    return ClientError(message, EXIT_INPUT)


# ---------------------------------------------------------------- WebSocket


class HandshakeError(ConnectionError):
    """The server answered the upgrade with an HTTP status other than 101."""

    def __init__(self, status, phrase, reason):
        self.status, self.phrase, self.reason = status, phrase, reason
        text = f"HTTP {status} {phrase}".rstrip()
        super().__init__(f"{text}: {reason}" if reason else text)


def read_head(sock, limit=1 << 16):
    """Bytes up to and including the blank line that ends HTTP headers, and
    what came after them."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = sock.recv(4096)
        if not chunk:
            raise ConnectionError("the server closed the connection during the handshake")
        buf += chunk
        if len(buf) > limit:
            raise ConnectionError("the server's handshake answer is too long")
    head, rest = buf.split(b"\r\n\r\n", 1)
    return head, rest


def parse_head(head):
    """(status, phrase, {lower-case name: value}) of an HTTP answer head."""
    lines = head.decode("latin-1").split("\r\n")
    parts = lines[0].split(" ", 2)
    if len(parts) < 2 or not parts[1].isdigit():
        raise ConnectionError(f"not an HTTP answer: {lines[0][:80]!r}")
    headers = {}
    for line in lines[1:]:
        name, _, value = line.partition(":")
        headers[name.strip().lower()] = value.strip()
    return int(parts[1]), parts[2] if len(parts) > 2 else "", headers


def error_reason(body):
    """The `error` text of an asmc error body, else the body as text."""
    text = body.decode("utf-8", "replace").strip()
    try:
        msg = json.loads(text)
    except ValueError:
        return text[:300]
    if isinstance(msg, dict) and isinstance(msg.get("error"), str):
        return msg["error"]
    return text[:300]


class WebSocket:
    """A minimal RFC 6455 client: masked frames out, messages in.

    `send` is safe from several threads; `recv` belongs to one reader."""

    def __init__(self, sock, buf=b"", protocol=None):
        self.sock = sock
        self.buf = bytearray(buf)
        self.protocol = protocol
        self.send_lock = threading.Lock()
        self.close_sent = False
        self.close_code = None
        self.close_reason = ""

    @classmethod
    def connect(cls, host, port, path, headers=None, protocols=(), ssl_context=None, timeout=30.0):
        """Opens the connection and does the handshake; raises HandshakeError
        when the server refuses it, OSError/ConnectionError otherwise."""
        sock = socket.create_connection((host, port), timeout=timeout)
        try:
            if ssl_context is not None:
                sock = ssl_context.wrap_socket(sock, server_hostname=host)
            key = base64.b64encode(os.urandom(16)).decode()
            netloc = f"[{host}]" if ":" in host else host
            lines = [
                f"GET {path} HTTP/1.1",
                f"Host: {netloc}:{port}",
                "Upgrade: websocket",
                "Connection: Upgrade",
                f"Sec-WebSocket-Key: {key}",
                "Sec-WebSocket-Version: 13",
            ]
            if protocols:
                lines.append("Sec-WebSocket-Protocol: " + ", ".join(protocols))
            lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
            sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode("latin-1"))
            head, rest = read_head(sock)
            status, phrase, answer = parse_head(head)
            if status != 101:
                raise HandshakeError(status, phrase, error_reason(cls._body(sock, rest, answer)))
            expected = base64.b64encode(hashlib.sha1((key + WS_GUID).encode()).digest()).decode()
            if answer.get("sec-websocket-accept") != expected:
                raise ConnectionError("the server's Sec-WebSocket-Accept does not match the key")
            protocol = answer.get("sec-websocket-protocol") or None
            if protocol is not None and protocol not in protocols:
                raise ConnectionError(f"the server chose the subprotocol `{protocol}`, which was not offered")
            return cls(sock, rest, protocol)
        except BaseException:
            sock.close()
            raise

    @staticmethod
    def _body(sock, rest, headers, limit=1 << 16):
        """The body of a refusal, as far as it comes within the timeout."""
        try:
            want = min(int(headers.get("content-length", "")), limit)
        except ValueError:
            want = limit
        body = rest
        try:
            while len(body) < want:
                chunk = sock.recv(4096)
                if not chunk:
                    break
                body += chunk
        except OSError:
            pass
        return body[:want]

    def send(self, opcode, data=b""):
        n = len(data)
        mask = os.urandom(4)
        if n < 126:
            head = struct.pack("!BB", 0x80 | opcode, 0x80 | n)
        elif n < 1 << 16:
            head = struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
        else:
            head = struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, n)
        # XOR of the payload with the repeated mask, on big integers: fast
        # without numpy even for megabyte frames.
        key = (mask * (n // 4 + 1))[:n]
        masked = (int.from_bytes(data, "big") ^ int.from_bytes(key, "big")).to_bytes(n, "big") if n else b""
        with self.send_lock:
            if opcode == OP_CLOSE:
                if self.close_sent:
                    return
                self.close_sent = True
            self.sock.sendall(head + mask + masked)

    def send_binary(self, data):
        self.send(OP_BINARY, data)

    def send_text(self, text):
        self.send(OP_TEXT, text.encode("utf-8"))

    def ping(self):
        self.send(OP_PING)

    def _fill(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("the server closed the connection")
            self.buf += chunk

    def _frame(self):
        """(fin, opcode, payload) of the next frame. Nothing is taken from
        the buffer until the whole frame is there, so a receive that times
        out part-way can be tried again."""
        self._fill(2)
        b0, b1 = self.buf[0], self.buf[1]
        n, at = b1 & 0x7F, 2
        if n == 126:
            self._fill(4)
            (n,), at = struct.unpack("!H", self.buf[2:4]), 4
        elif n == 127:
            self._fill(10)
            (n,), at = struct.unpack("!Q", self.buf[2:10]), 10
        if n > MAX_FRAME_BYTES:
            raise ConnectionError(f"a WebSocket frame of {n} bytes from the server")
        masked = b1 & 0x80
        self._fill(at + (4 if masked else 0) + n)
        if masked:
            mask, at = bytes(self.buf[at:at + 4]), at + 4
        payload = bytes(self.buf[at:at + n])
        del self.buf[:at + n]
        if masked:
            payload = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        return bool(b0 & 0x80), b0 & 0x0F, payload

    def recv(self):
        """(opcode, payload) of the next data message, or (OP_CLOSE,
        payload) when the server closes (answered with a close). Pings are
        answered, pongs skipped, fragments joined."""
        opcode, parts = None, []
        while True:
            fin, op, payload = self._frame()
            if op == OP_PING:
                self.send(OP_PONG, payload)
                continue
            if op == OP_PONG:
                continue
            if op == OP_CLOSE:
                if len(payload) >= 2:
                    (self.close_code,) = struct.unpack("!H", payload[:2])
                    self.close_reason = payload[2:].decode("utf-8", "replace")
                try:
                    self.send(OP_CLOSE, payload[:2])
                except OSError:
                    pass
                return OP_CLOSE, payload
            if op != OP_CONT:
                opcode, parts = op, []
            parts.append(payload)
            if sum(map(len, parts)) > MAX_FRAME_BYTES:
                raise ConnectionError("a message from the server is too large")
            if fin:
                return opcode, b"".join(parts)

    def close(self, code=1000, wait=2.0):
        """Sends a close and waits briefly for the server's."""
        try:
            self.send(OP_CLOSE, struct.pack("!H", code))
            self.sock.settimeout(wait)
            while True:
                op, _ = self.recv()
                if op == OP_CLOSE:
                    break
        except (OSError, ConnectionError):
            pass
        finally:
            self.sock.close()


# ------------------------------------------------------------------ frames


class JpegSplitter:
    """Cuts a stream of concatenated JPEG images (ffmpeg's image2pipe) into
    images. It walks the marker segments by their lengths and the
    entropy-coded data by its byte stuffing, so bytes FF D9 inside a
    segment (an EXIF thumbnail) do not end an image early."""

    def __init__(self, limit=MAX_FRAME_BYTES):
        self.buf = bytearray()
        self.limit = limit
        self.started = False  # an SOI was found at buf[0]
        self.pos = 0  # where parsing goes on
        self.in_scan = False

    def feed(self, data):
        """The images that `data` completes."""
        self.buf += data
        out = []
        while True:
            image = self._next()
            if image is None:
                break
            out.append(image)
        if len(self.buf) > self.limit:
            raise ValueError(f"a frame from ffmpeg is larger than {self.limit} bytes")
        return out

    def pending(self):
        """Bytes of an unfinished image."""
        return len(self.buf) if self.started else 0

    def _next(self):
        b = self.buf
        if not self.started:
            i = b.find(b"\xff\xd8")
            if i < 0:
                del b[: max(0, len(b) - 1)]
                return None
            del b[:i]
            self.started, self.pos, self.in_scan = True, 2, False
        while True:
            if self.in_scan:
                i = self.pos
                while True:
                    j = b.find(b"\xff", i)
                    if j < 0 or j + 1 >= len(b):
                        self.pos = len(b) - 1 if j >= 0 else len(b)
                        return None
                    nxt = b[j + 1]
                    if nxt == 0x00 or 0xD0 <= nxt <= 0xD7:
                        i = j + 2  # stuffed FF, or a restart marker
                    elif nxt == 0xFF:
                        i = j + 1  # fill byte
                    else:
                        self.pos, self.in_scan = j, False
                        break
            p = self.pos
            if p + 2 > len(b):
                return None
            if b[p] != 0xFF:
                raise ValueError("the frames from ffmpeg are not JPEG images")
            m = b[p + 1]
            if m == 0xFF:
                self.pos = p + 1
            elif m == 0xD9:
                image = bytes(b[: p + 2])
                del b[: p + 2]
                self.started = False
                return image
            elif m == 0xD8 or m == 0x01 or 0xD0 <= m <= 0xD7:
                self.pos = p + 2
            else:
                if p + 4 > len(b):
                    return None
                length = (b[p + 2] << 8) | b[p + 3]
                if length < 2:
                    raise ValueError("the frames from ffmpeg are not JPEG images")
                if p + 2 + length > len(b):
                    return None
                self.pos = p + 2 + length
                self.in_scan = m == 0xDA


def folder_frames(folder):
    """The folder's PNG/JPEG files in name order, checked before anything
    is sent; yields (name, bytes) while reading them one at a time."""
    try:
        names = sorted(n for n in os.listdir(folder) if n.lower().endswith(IMAGE_SUFFIXES))
    except OSError as e:
        raise input_error(f"cannot list `{folder}`: {e.strerror}")
    if not names:
        raise input_error(f"`{folder}` holds no .png, .jpg or .jpeg files")

    def frames():
        for name in names:
            path = os.path.join(folder, name)
            try:
                with open(path, "rb") as f:
                    data = f.read(MAX_FRAME_BYTES + 1)
            except OSError as e:
                raise input_error(f"cannot read `{path}`: {e.strerror}")
            if len(data) > MAX_FRAME_BYTES:
                raise input_error(f"`{path}` is larger than {MAX_FRAME_BYTES} bytes")
            if not (data.startswith(PNG_MAGIC) or data.startswith(JPEG_MAGIC)):
                raise input_error(f"`{path}` is not a PNG or JPEG image")
            yield data

    return len(names), frames()


def stop_child(proc, grace=10.0):
    """Ends a child process: SIGTERM, then SIGKILL after `grace` seconds."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def find_ffmpeg(source):
    exe = shutil.which("ffmpeg")
    if exe is None:
        raise input_error(
            f"ffmpeg is not on PATH: install it (apt-get install ffmpeg) to read `{source}`, "
            "or give a folder of PNG/JPEG images"
        )
    return exe


FFMPEG_PREFIX = re.compile(r"^\[[^\]]* @ 0x[0-9a-fA-F]+\]\s*")


class FfmpegFrames:
    """Frames decoded by an `ffmpeg` child process.

    ffmpeg re-encodes them as JPEG (image2pipe, mjpeg, -q:v 3) rather than
    raw pixels to be wrapped in PNG here: JPEG images delimit themselves in
    the pipe (no frame size to learn first), are what the server recommends
    for camera frames, are some twenty times smaller on the wire than PNG,
    and cost ffmpeg's C encoder instead of a Python PNG encoder. At -q:v 3
    the colours move by a level or two at most."""

    def __init__(self, source, fps=None, input_format=None, stall_secs=15.0):
        exe = find_ffmpeg(source)
        cmd = [exe, "-hide_banner", "-nostdin", "-loglevel", "error"]
        if input_format:
            cmd += ["-f", input_format]
        cmd += ["-i", source, "-map", "0:v:0"]
        if fps:
            cmd += ["-vf", f"fps={fps:g}"]
        cmd += ["-f", "image2pipe", "-c:v", "mjpeg", "-q:v", "3", "-"]
        self.source, self.stall_secs = source, stall_secs
        self.count = 0
        try:
            self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        except OSError as e:
            raise input_error(f"cannot run `{exe}`: {e.strerror}")
        self.frames = queue.Queue(maxsize=4)  # ffmpeg waits while the server is busy
        self.log = []
        self.broken = None  # why the pipe's bytes were not JPEG images
        threading.Thread(target=self._read, daemon=True).start()
        self.log_reader = threading.Thread(target=self._read_log, daemon=True)
        self.log_reader.start()

    def _read(self):
        splitter = JpegSplitter()
        try:
            while True:
                chunk = self.proc.stdout.read1(65536)
                if not chunk:
                    break
                for image in splitter.feed(chunk):
                    self.frames.put(image)
            if splitter.pending():
                self.broken = "the video ended inside a frame"
        except ValueError as e:
            self.broken = str(e)
            self.proc.kill()
        except OSError:
            pass
        self.frames.put(None)

    def _read_log(self):
        for raw in self.proc.stderr:
            line = FFMPEG_PREFIX.sub("", raw.decode("utf-8", "replace").strip())
            if line and len(self.log) < 50:
                self.log.append(line)

    def __iter__(self):
        while True:
            try:
                image = self.frames.get(timeout=self.stall_secs)
            except queue.Empty:
                self.stop()
                raise input_error(
                    f"no frame from `{self.source}` for {self.stall_secs:g} s after {self.count} frame(s): "
                    "the stream stalled"
                )
            if image is None:
                break
            self.count += 1
            yield image
        rc = self.proc.wait()
        self.log_reader.join(timeout=5)
        problem = self.broken
        if problem is None and self.log:
            # The first message says what went wrong, the last where ffmpeg gave up.
            problem = self.log[0] if len(self.log) == 1 else f"{self.log[0]} … {self.log[-1]}"
        if rc != 0 and problem is None:
            problem = f"exit status {rc}"
        if problem is not None:
            if self.count == 0:
                raise input_error(f"ffmpeg cannot read `{self.source}`: {problem}")
            raise input_error(f"`{self.source}` broke off after {self.count} frame(s): ffmpeg: {problem}")
        if self.count == 0:
            raise input_error(f"ffmpeg found no video frames in `{self.source}`")

    def stop(self):
        stop_child(self.proc, grace=2.0)


def paced(frames, fps, ws):
    """The frames no faster than `fps` a second, pinging the server while
    a long wait keeps it without a message."""
    start = time.monotonic()
    for i, frame in enumerate(frames):
        due = start + i / fps
        while True:
            delay = due - time.monotonic()
            if delay <= 0:
                break
            time.sleep(min(delay, PING_EVERY_S))
            if due - time.monotonic() > 0:
                ws.ping()
        yield frame


# ------------------------------------------------------------------ client


def parse_url(url):
    """(host, port, base path, TLS?) of --url: http(s):// or ws(s)://."""
    u = urllib.parse.urlsplit(url)
    if u.scheme not in ("http", "https", "ws", "wss") or not u.hostname:
        raise input_error(f"--url `{url}`: give http://HOST:PORT or https://HOST:PORT")
    secure = u.scheme in ("https", "wss")
    try:
        port = u.port or (443 if secure else 80)
    except ValueError:
        raise input_error(f"--url `{url}`: the port is not a number from 1 to 65535")
    if u.query or u.fragment or u.username:
        raise input_error(f"--url `{url}`: give the server's address only (the session goes in --session)")
    base = u.path.rstrip("/")
    if base.endswith("/ws"):
        base = base[: -len("/ws")]
    return u.hostname, port, base, secure


def read_token(token_file):
    """The token: the first line of --token-file, else $ASMC_SERVE_TOKEN,
    else None. The server reads its token file the same way."""
    if token_file:
        try:
            with open(token_file, encoding="utf-8") as f:
                line = f.readline().strip()
        except (OSError, UnicodeDecodeError) as e:
            raise input_error(f"cannot read the token file `{token_file}`: {getattr(e, 'strerror', None) or e}")
        if not line:
            raise input_error(f"the token file `{token_file}` is empty")
        return line
    token = os.environ.get("ASMC_SERVE_TOKEN", "")
    return token if token.strip() else None


def tls_context(cacert, insecure):
    ctx = ssl.create_default_context(cafile=cacert) if cacert else ssl.create_default_context()
    if insecure:
        ctx.check_hostname = False
        ctx.verify_mode = ssl.CERT_NONE
    return ctx


def describe_close(ws):
    if ws.close_code is None:
        return "the server closed the connection"
    reason = f": {ws.close_reason}" if ws.close_reason else ""
    return f"the server closed the connection (code {ws.close_code}{reason})"


class Replies:
    """Reads the server's messages on a thread of its own, prints the frame
    replies, and counts the frames still unanswered."""

    def __init__(self, ws, events_only, out, err, reply_timeout):
        self.ws, self.events_only, self.out, self.err = ws, events_only, out, err
        self.reply_timeout = reply_timeout
        self.cond = threading.Condition()
        self.unanswered = 0
        self.failure = None  # a ClientError that ends the stream
        self.refused = 0
        self.dropped = 0
        self.closing = False
        self.thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self.ws.sock.settimeout(self.reply_timeout)
        self.thread.start()

    def sent(self):
        with self.cond:
            self.unanswered += 1

    def wait_below(self, limit):
        """Blocks while `limit` or more frames are unanswered; False once
        the stream has failed."""
        with self.cond:
            while self.unanswered >= limit and self.failure is None:
                self.cond.wait()
            return self.failure is None

    def _answered(self, n=1):
        with self.cond:
            self.unanswered = max(0, self.unanswered - n)
            self.cond.notify_all()

    def _fail(self, error):
        with self.cond:
            if self.failure is None and not self.closing:
                self.failure = error
            self.cond.notify_all()

    def _run(self):
        while True:
            try:
                op, payload = self.ws.recv()
            except socket.timeout:
                with self.cond:
                    waiting = self.unanswered
                if waiting:
                    self._fail(server_error(f"no answer from the server for {self.reply_timeout:g} s ({waiting} frame(s) unanswered)"))
                    return
                continue
            except (OSError, ConnectionError) as e:
                self._fail(server_error(f"the connection failed: {e}"))
                return
            if op == OP_CLOSE:
                self._fail(server_error(describe_close(self.ws)))
                return
            if op != OP_TEXT:
                continue
            text = payload.decode("utf-8", "replace")
            try:
                msg = json.loads(text)
            except ValueError:
                self._fail(server_error(f"the server sent a message that is not JSON: {text[:120]!r}"))
                return
            if not isinstance(msg, dict):
                continue
            if "dropped" in msg:
                d = msg["dropped"] if isinstance(msg["dropped"], dict) else {}
                n = int(d.get("frames", 1))
                self.dropped += n
                self.err.write(f"asmc_client: the server dropped {n} frame(s): {d.get('reason', '')}\n")
                self.err.flush()
                self._answered(n)
            elif "error" in msg:
                self.refused += 1
                self.err.write(f"asmc_client: the server refused a frame: {msg['error']}\n")
                self.err.flush()
                self._answered()
            elif "confirmed" in msg:
                if not self.events_only or "event" in msg:
                    line = text if "\n" not in text else json.dumps(msg, separators=(",", ":"), ensure_ascii=False)
                    try:
                        self.out.write(line + "\n")
                        self.out.flush()
                    except (BrokenPipeError, ValueError):
                        self._fail(ClientError("stdout was closed", EXIT_OK))
                        return
                self._answered()
            # Other messages (a later protocol's) are not frame answers.

    def drain(self):
        """Waits for the answers of the frames in flight."""
        with self.cond:
            while self.unanswered and self.failure is None:
                self.cond.wait()

    def finish(self):
        """Closes the socket; the reader thread takes the server's close."""
        with self.cond:
            self.closing = True
        if not self.thread.is_alive():
            self.ws.close()
            return
        try:
            self.ws.send(OP_CLOSE, struct.pack("!H", 1000))
        except OSError:
            pass
        self.thread.join(timeout=2)
        self.ws.sock.close()


def reset_session(ws, err, timeout):
    """Sends {"type":"reset"} and waits for its answer."""
    ws.sock.settimeout(timeout)
    ws.send_text('{"type":"reset"}')
    while True:
        try:
            op, payload = ws.recv()
        except socket.timeout:
            raise server_error(f"no answer to the reset for {timeout:g} s")
        except (OSError, ConnectionError) as e:
            raise server_error(f"the connection failed during the reset: {e}")
        if op == OP_CLOSE:
            raise server_error(describe_close(ws) + " during the reset")
        if op != OP_TEXT:
            continue
        try:
            msg = json.loads(payload)
        except ValueError:
            continue
        if isinstance(msg, dict) and isinstance(msg.get("reset"), dict):
            r = msg["reset"]
            err.write(f"asmc_client: session `{r.get('session')}` reset to {r.get('confirmed')}\n")
            err.flush()
            return
        if isinstance(msg, dict) and "error" in msg:
            raise server_error(f"the server refused the reset (a server before protocol 2?): {msg['error']}")


def parse_args(argv):
    ap = argparse.ArgumentParser(
        prog="asmc_client.py",
        description=__doc__.split("\n\n", 1)[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("input", metavar="INPUT", help="a folder of PNG/JPEG images, or a video file, camera or stream URL for ffmpeg")
    ap.add_argument("--url", default="http://127.0.0.1:8765", help="the server (default: %(default)s)")
    ap.add_argument("--session", default="default", help="the session id: 1-64 letters, digits, -, _ or . (default: %(default)s)")
    ap.add_argument("--token-file", metavar="FILE", help="read the bearer token from FILE's first line (default: $ASMC_SERVE_TOKEN)")
    ap.add_argument("--fps", type=float, metavar="N", help="a folder: send at most N frames a second; a video: resample it to N fps (ffmpeg -vf fps=N). Default: every frame, as fast as the server answers")
    ap.add_argument("--in-flight", type=int, default=2, metavar="N", help="frames sent but not yet answered, at most (1-16, default: %(default)s); above the server's --queue + 1 the server drops frames")
    ap.add_argument("--events-only", action="store_true", help="print only the replies that carry an `event` (the state changes)")
    ap.add_argument("--reset", action="store_true", help="start the session over first (the tables' start state, frame numbers from 0)")
    ap.add_argument("--input-format", metavar="FMT", help="ffmpeg's -f for INPUT, e.g. v4l2, avfoundation, dshow")
    ap.add_argument("--stall-secs", type=float, default=15.0, metavar="S", help="give up when ffmpeg delivers no frame for S seconds (default: %(default)s)")
    ap.add_argument("--reply-timeout", type=float, default=30.0, metavar="S", help="give up when the server answers nothing for S seconds while frames are in flight (default: %(default)s)")
    ap.add_argument("--cacert", metavar="FILE", help="with https: trust the certificate(s) in FILE (the server's self-signed one)")
    ap.add_argument("--insecure", action="store_true", help="with https: accept any certificate (testing only)")
    args = ap.parse_args(argv)
    if not 1 <= args.in_flight <= 16:
        ap.error("--in-flight must be 1 to 16")
    if args.fps is not None and not args.fps > 0:
        ap.error("--fps must be above 0")
    if not args.stall_secs > 0 or not args.reply_timeout > 0:
        ap.error("--stall-secs and --reply-timeout must be above 0")
    return args


def run(args, out, err):
    host, port, base, secure = parse_url(args.url)
    token = read_token(args.token_file)
    if os.path.isdir(args.input):
        total, frames = folder_frames(args.input)
        source = None
    elif os.path.exists(args.input) or "://" in args.input or args.input_format:
        find_ffmpeg(args.input)  # before connecting
        source = frames = None
    else:
        raise input_error(f"`{args.input}`: no such file or folder")

    headers = {"Authorization": f"Bearer {token}"} if token else {}
    path = f"{base}/ws?session={urllib.parse.quote(args.session, safe='')}"
    ctx = tls_context(args.cacert, args.insecure) if secure else None
    where = f"{'wss' if secure else 'ws'}://{host}:{port}{base}/ws"
    try:
        ws = WebSocket.connect(host, port, path, headers, (SUBPROTOCOL,), ctx, timeout=args.reply_timeout)
    except HandshakeError as e:
        hint = ""
        if e.status == 401:
            hint = " (give the token with --token-file FILE or $ASMC_SERVE_TOKEN)" if not token else " (check the token)"
        raise server_error(f"the server refused the WebSocket at {where}: {e}{hint}")
    except ssl.SSLError as e:
        hint = " (--cacert FILE trusts the server's self-signed certificate, --insecure any)" if "CERTIFICATE" in str(e).upper() else ""
        raise server_error(f"TLS with {host}:{port} failed: {e.reason or e}{hint}")
    except (OSError, ConnectionError) as e:
        raise server_error(f"cannot connect to {where}: {getattr(e, 'strerror', None) or e}")

    replies = Replies(ws, args.events_only, out, err, args.reply_timeout)
    try:
        if args.reset:
            reset_session(ws, err, args.reply_timeout)
        if frames is None:
            source = FfmpegFrames(args.input, args.fps, args.input_format, args.stall_secs)
            frames = iter(source)
        elif args.fps:
            frames = paced(frames, args.fps, ws)
        replies.start()
        failure = None
        try:
            for frame in frames:
                if not replies.wait_below(args.in_flight):
                    break
                replies.sent()
                try:
                    ws.send_binary(frame)
                except OSError as e:
                    replies._fail(server_error(f"the connection failed: {e.strerror or e}"))
                    break
        except ClientError as e:
            failure = e  # the input broke off: its frames in flight are still answered
        replies.drain()
        if replies.failure is not None:
            raise replies.failure
        if failure is not None:
            raise failure
        if replies.refused:
            raise server_error(f"the server refused {replies.refused} frame(s)")
    finally:
        if source is not None:
            source.stop()
        replies.finish()
    return EXIT_OK


def main(argv=None):
    args = parse_args(argv)
    try:
        return run(args, sys.stdout, sys.stderr)
    except ClientError as e:
        if e.code == EXIT_OK:  # stdout was closed (`| head`): stop quietly
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        else:
            print(f"asmc_client: {e}", file=sys.stderr)
        return e.code
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
