"""Tests of tools/asmc_client.py against a real `asmc serve`.

    python3 -m unittest discover -s tools/tests

The binary comes from $ASMC_BINARY (default target/debug/asmc). Without it,
or without ffmpeg on PATH, the tests that need it are skipped, unless $CI is
set: then they fail, so that CI cannot pass by skipping them.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import uuid

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import asmc_client  # noqa: E402

CLIENT = os.path.join(ROOT, "tools", "asmc_client.py")
FIXTURES = os.path.join(ROOT, "tests", "fixtures", "runtime")
TABLES = os.path.join(FIXTURES, "runtime.json")
MODEL = os.path.join(FIXTURES, "colour_stateyolo.onnx")
FRAMES = os.path.join(FIXTURES, "frames")
TOKEN = "test-token-" + uuid.uuid4().hex


def require(ok, why):
    """Skips the test when `ok` is false, or fails it under CI."""
    if ok:
        return
    if os.environ.get("CI"):
        raise AssertionError(f"{why} (CI is set, so this is a failure, not a skip)")
    raise unittest.SkipTest(why)


def asmc_binary():
    path = os.environ.get("ASMC_BINARY", os.path.join("target", "debug", "asmc"))
    path = path if os.path.isabs(path) else os.path.join(ROOT, path)
    require(os.access(path, os.X_OK), f"no asmc binary at {path} (build it, or set ASMC_BINARY)")
    return path


class Server:
    """`asmc serve` on the runtime fixture, on a free loopback port."""

    def __init__(self, binary, token=None):
        cmd = [binary, "serve", "--tables", TABLES, "--model", MODEL, "--listen", "127.0.0.1:0"]
        env = {k: v for k, v in os.environ.items() if k != "ASMC_SERVE_TOKEN"}
        self.token_file = None
        if token:
            fd, self.token_file = tempfile.mkstemp(prefix="asmc-token-")
            with os.fdopen(fd, "w") as f:
                f.write(token + "\n")
            cmd += ["--token-file", self.token_file]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, text=True)
        self.log = []
        self.port = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line:
                break
            self.log.append(line)
            if line.startswith("asmc serve: listening on http://"):
                self.port = int(line.split("http://", 1)[1].split()[0].rsplit(":", 1)[1])
                break
        if self.port is None:
            self.stop()
            raise AssertionError("asmc serve did not start:\n" + "".join(self.log))
        threading.Thread(target=self._drain, daemon=True).start()
        self.url = f"http://127.0.0.1:{self.port}"

    def _drain(self):
        for line in self.proc.stderr:
            self.log.append(line)

    def stop(self):
        asmc_client.stop_child(self.proc)
        if self.token_file:
            os.unlink(self.token_file)


def client(*args, env=None, timeout=60):
    """Runs the client; (exit status, stdout lines as JSON, stderr)."""
    run_env = {k: v for k, v in os.environ.items() if k != "ASMC_SERVE_TOKEN"}
    run_env.update(env or {})
    p = subprocess.run(
        [sys.executable, CLIENT, *args], stdin=subprocess.DEVNULL, capture_output=True, text=True,
        env=run_env, timeout=timeout,
    )
    return p.returncode, [json.loads(line) for line in p.stdout.splitlines()], p.stderr


def key(line):
    """What must agree between `asmc run` and the server: the frame, its
    detected and confirmed state, and the event (times and scores aside)."""
    detected = line["detected"]["state"] if line.get("detected") else None
    return (line["frame"], detected, line["confirmed"], line.get("event"), line.get("from"), line.get("to"))


def session():
    return "t-" + uuid.uuid4().hex[:12]


class Units(unittest.TestCase):
    """The client's parts that need no server."""

    def test_jpeg_splitter_cuts_at_the_real_end_of_each_image(self):
        # APP1 holding FF D9 (as an EXIF thumbnail does), stuffed FF 00 and
        # a restart marker in the scan, fill bytes before EOI, junk before.
        app1 = b"\xff\xe1" + (2 + 6).to_bytes(2, "big") + b"ab\xff\xd9cd"
        sos = b"\xff\xda" + (2 + 2).to_bytes(2, "big") + b"\x01\x02"
        scan = b"\x12\xff\x00\x34\xff\xd3\x56"
        one = b"\xff\xd8" + app1 + sos + scan + b"\xff\xff\xd9"
        two = b"\xff\xd8" + sos + b"\x77" + b"\xff\xd9"
        stream = b"junk" + one + two + one[:9]
        for step in (1, 3, 7, len(stream)):
            s = asmc_client.JpegSplitter()
            got = []
            for i in range(0, len(stream), step):
                got += s.feed(stream[i:i + step])
            self.assertEqual(got, [one, two], f"fed {step} byte(s) at a time")
            self.assertEqual(s.pending(), 9)

    def test_jpeg_splitter_refuses_what_is_not_jpeg(self):
        with self.assertRaises(ValueError):
            asmc_client.JpegSplitter().feed(b"\xff\xd8\x00\x00garbage")

    def test_urls(self):
        self.assertEqual(asmc_client.parse_url("http://127.0.0.1:8765"), ("127.0.0.1", 8765, "", False))
        self.assertEqual(asmc_client.parse_url("https://asmc.lan/ws"), ("asmc.lan", 443, "", True))
        self.assertEqual(asmc_client.parse_url("wss://[::1]:9/asmc/"), ("::1", 9, "/asmc", True))
        for bad in ("ftp://x", "127.0.0.1:8765", "http://h:8765/?access_token=x", "http://h:99999"):
            with self.assertRaises(asmc_client.ClientError, msg=bad) as e:
                asmc_client.parse_url(bad)
            self.assertEqual(e.exception.code, 2)

    def test_usage_errors_exit_2(self):
        code, _, err = client("--in-flight", "0", FRAMES)
        self.assertEqual(code, 2, err)
        self.assertIn("--in-flight", err)
        with tempfile.TemporaryDirectory() as d:
            code, _, err = client(d)
            self.assertEqual(code, 2)
            self.assertIn("holds no .png", err)
        code, _, err = client(os.path.join(FIXTURES, "no-such-video.mp4"))
        self.assertEqual(code, 2)
        self.assertIn("no such file", err)
        with tempfile.TemporaryDirectory() as d:
            code, _, err = client("--token-file", os.path.join(d, "none"), FRAMES)
            self.assertEqual(code, 2)
            self.assertIn("cannot read the token file", err)

    def test_help_teaches(self):
        p = subprocess.run([sys.executable, CLIENT, "--help"], capture_output=True, text=True, timeout=30)
        self.assertEqual(p.returncode, 0)
        for word in ("examples:", "exit status:", "--token-file", "ASMC_SERVE_TOKEN", "--in-flight", "--reset"):
            self.assertIn(word, p.stdout)

    def test_missing_ffmpeg_is_an_input_error(self):
        with tempfile.TemporaryDirectory() as empty:
            code, lines, err = client("--url", "http://127.0.0.1:9", os.path.join(FIXTURES, "ambiguous.png"),
                                      env={"PATH": empty})
        self.assertEqual((code, lines), (2, []))
        self.assertIn("ffmpeg is not on PATH", err)
        self.assertEqual(len(err.strip().splitlines()), 1, err)

    def test_https_verifies_the_certificate(self):
        require(shutil.which("openssl") is not None, "openssl is not on PATH: no certificate for the TLS test")
        import socket
        import ssl

        with tempfile.TemporaryDirectory() as d:
            cert, key_file = os.path.join(d, "cert.pem"), os.path.join(d, "key.pem")
            subprocess.run(
                ["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", key_file, "-out", cert,
                 "-days", "1", "-subj", "/CN=127.0.0.1", "-addext", "subjectAltName=IP:127.0.0.1"],
                check=True, capture_output=True, timeout=60)
            ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            ctx.load_cert_chain(cert, key_file)
            listener = socket.create_server(("127.0.0.1", 0))
            port = listener.getsockname()[1]
            seen = []

            def serve():
                # A server that refuses every handshake, as asmc does without the token.
                while True:
                    try:
                        conn, _ = listener.accept()
                    except OSError:
                        return
                    try:
                        with ctx.wrap_socket(conn, server_side=True) as tls:
                            seen.append(tls.recv(65536))
                            body = b'{"error":"wrong bearer token"}'
                            tls.sendall(b"HTTP/1.1 401 Unauthorized\r\ncontent-length: %d\r\n\r\n%s" % (len(body), body))
                    except (OSError, ssl.SSLError):
                        conn.close()

            threading.Thread(target=serve, daemon=True).start()
            try:
                url = f"https://127.0.0.1:{port}"
                code, _, err = client("--url", url, FRAMES)
                self.assertEqual(code, 1)
                self.assertIn("CERTIFICATE_VERIFY_FAILED", err)
                self.assertEqual(seen, [], "nothing is sent to a server that is not trusted")
                for trust in (["--cacert", cert], ["--insecure"]):
                    code, _, err = client("--url", url, *trust, FRAMES, env={"ASMC_SERVE_TOKEN": "t0ken"})
                    self.assertEqual(code, 1, err)
                    self.assertIn(f"wss://127.0.0.1:{port}/ws: HTTP 401 Unauthorized: wrong bearer token", err)
                self.assertEqual(len(seen), 2)
                for request in seen:
                    self.assertIn(b"Authorization: Bearer t0ken\r\n", request)
                    self.assertIn(b"Sec-WebSocket-Protocol: asmc.v2\r\n", request)
                    self.assertNotIn(b"t0ken", request.split(b"\r\n", 1)[0], "the token stays out of the URL")
            finally:
                listener.close()

    def test_connection_refused_exits_1(self):
        code, lines, err = client("--url", "http://127.0.0.1:9", FRAMES)
        self.assertEqual((code, lines), (1, []))
        self.assertIn("cannot connect", err)


_SERVERS = {}


def servers():
    """The expected events (from `asmc run`) and two servers, one open and
    one that wants TOKEN, started once for all the tests."""
    if not _SERVERS:
        binary = asmc_binary()
        run = subprocess.run([binary, "run", "--tables", TABLES, "--model", MODEL, FRAMES],
                             capture_output=True, text=True, timeout=60)
        if run.returncode != 0:
            raise AssertionError(f"asmc run failed: {run.stderr}")
        _SERVERS["expected"] = [key(json.loads(line)) for line in run.stdout.splitlines()]
        _SERVERS["open"] = Server(binary)
        _SERVERS["guarded"] = Server(binary, token=TOKEN)
    return _SERVERS["expected"], _SERVERS["open"], _SERVERS["guarded"]


def tearDownModule():
    for name in ("open", "guarded"):
        if name in _SERVERS:
            _SERVERS.pop(name).stop()


class ServerCase(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.expected, cls.open, cls.guarded = servers()
        frames = sorted(n for n in os.listdir(FRAMES) if n.endswith(".png"))
        assert len(cls.expected) == len(frames) == 21, (len(cls.expected), len(frames))

    def assert_events(self, lines, expected, sid):
        self.assertEqual([key(line) for line in lines], expected)
        self.assertTrue(all(line["session"] == sid for line in lines))
        self.assertTrue(all("detections" in line and "dropped_total" in line for line in lines))


class AgainstServer(ServerCase):
    """The client streaming the fixture's frames to `asmc serve`."""

    def test_folder_gives_the_events_of_asmc_run(self):
        sid = session()
        code, lines, err = client("--url", self.open.url, "--session", sid, FRAMES)
        self.assertEqual(code, 0, err)
        self.assertEqual(err, "")
        self.assert_events(lines, self.expected, sid)
        self.assertEqual({line["dropped_total"] for line in lines}, {0})

    def test_events_only_and_one_frame_in_flight(self):
        sid = session()
        code, lines, err = client("--url", self.open.url, "--session", sid, "--events-only", "--in-flight", "1", FRAMES)
        self.assertEqual(code, 0, err)
        self.assert_events(lines, [k for k in self.expected if k[3] is not None], sid)
        self.assertEqual([k[3] for k in map(key, lines)], ["error", "repaired", "skip", "back", "unknown", "progress"])

    def test_token_is_sent_as_a_header(self):
        sid = session()
        with tempfile.NamedTemporaryFile("w", suffix=".token") as f:
            f.write(TOKEN + "\n")
            f.flush()
            code, lines, err = client("--url", self.guarded.url, "--session", sid, "--token-file", f.name, FRAMES)
        self.assertEqual(code, 0, err)
        self.assert_events(lines, self.expected, sid)
        sid = session()
        code, lines, err = client("--url", self.guarded.url, "--session", sid, FRAMES, env={"ASMC_SERVE_TOKEN": TOKEN})
        self.assertEqual(code, 0, err)
        self.assert_events(lines, self.expected, sid)

    def test_refused_without_or_with_a_wrong_token(self):
        code, lines, err = client("--url", self.guarded.url, FRAMES)
        self.assertEqual((code, lines), (1, []))
        self.assertIn("HTTP 401", err)
        self.assertIn("missing `Authorization: Bearer <token>`", err)
        self.assertEqual(len(err.strip().splitlines()), 1, err)
        code, lines, err = client("--url", self.guarded.url, FRAMES, env={"ASMC_SERVE_TOKEN": "not-" + TOKEN})
        self.assertEqual((code, lines), (1, []))
        self.assertIn("HTTP 401", err)
        self.assertIn("wrong bearer token", err)

    def test_a_file_that_is_not_an_image_stops_the_stream(self):
        with tempfile.TemporaryDirectory() as d:
            names = sorted(n for n in os.listdir(FRAMES) if n.endswith(".png"))[:5]
            for n in names:
                shutil.copy(os.path.join(FRAMES, n), d)
            with open(os.path.join(d, "003.png"), "wb") as f:
                f.write(b"GIF89a not a frame")
            sid = session()
            code, lines, err = client("--url", self.open.url, "--session", sid, d)
        self.assertEqual(code, 2, err)
        self.assert_events(lines, self.expected[:3], sid)
        self.assertIn("003.png` is not a PNG or JPEG image", err)

    def test_protocol_2_handshake(self):
        # What docs/protocol.md promises a client: the version in /health,
        # the subprotocol, and the browser's token subprotocol.
        import base64
        import urllib.request

        with urllib.request.urlopen(self.guarded.url + "/health", timeout=30) as r:
            health = json.load(r)
        self.assertEqual((health["protocol"], health["auth"]), (2, True))
        self.assertEqual(set(health["input"]), {"width", "height"})

        def connect(protocols, headers=None, query=""):
            return asmc_client.WebSocket.connect("127.0.0.1", self.guarded.port, f"/ws?session={session()}{query}",
                                                 headers or {}, protocols, timeout=30)

        ws = connect(("asmc.v2",), {"Authorization": f"Bearer {TOKEN}"})
        self.assertEqual(ws.protocol, "asmc.v2")
        ws.close()
        ws = connect((), {"Authorization": f"Bearer {TOKEN}"})
        self.assertIsNone(ws.protocol, "a client that offers none gets none")
        ws.close()
        bearer = "asmc.bearer." + base64.urlsafe_b64encode(TOKEN.encode()).decode().rstrip("=")
        ws = connect(("asmc.v2", bearer))
        self.assertEqual(ws.protocol, "asmc.v2", "the token is never selected")
        ws.send_text('{"type":"reset"}')
        op, payload = ws.recv()
        self.assertEqual(json.loads(payload)["reset"]["confirmed"], "S0")
        ws.close()
        for protocols, query, reason in [
            (("asmc.v2", "asmc.bearer.d3Jvbmc"), "", "wrong bearer token"),
            (("asmc.v2",), f"&access_token={TOKEN}", "missing `Authorization: Bearer <token>`"),
        ]:
            with self.assertRaises(asmc_client.HandshakeError) as e:
                connect(protocols, query=query)
            self.assertEqual((e.exception.status, e.exception.reason), (401, reason))

    def test_reset_starts_the_session_over(self):
        sid = session()
        code, first, err = client("--url", self.open.url, "--session", sid, FRAMES)
        self.assertEqual(code, 0, err)
        # Without a reset the session goes on from frame 21, in S3.
        code, again, err = client("--url", self.open.url, "--session", sid, "--in-flight", "1", FRAMES)
        self.assertEqual(code, 0, err)
        self.assertEqual(again[0]["frame"], len(first))
        code, lines, err = client("--url", self.open.url, "--session", sid, "--reset", FRAMES)
        self.assertEqual(code, 0, err)
        self.assertIn(f"session `{sid}` reset to S0", err)
        self.assert_events(lines, self.expected, sid)
        self.assertEqual(lines[0]["t_ms"], 0.0)


class Video(ServerCase):
    """The same frames as a video, decoded by ffmpeg."""

    @classmethod
    def setUpClass(cls):
        require(shutil.which("ffmpeg") is not None, "ffmpeg is not on PATH (apt-get install ffmpeg)")
        super().setUpClass()
        cls.tmp = tempfile.TemporaryDirectory()
        cls.mp4 = os.path.join(cls.tmp.name, "frames.mp4")
        # Lossless H.264 in 4:4:4 keeps the solid colours (to a level or
        # two through YUV); every frame a key frame and the index first
        # (+faststart), so that a cut file still yields its first frames.
        make = subprocess.run(
            ["ffmpeg", "-hide_banner", "-nostdin", "-loglevel", "error", "-framerate", "30",
             "-i", os.path.join(FRAMES, "%03d.png"), "-c:v", "libx264", "-pix_fmt", "yuv444p", "-qp", "0",
             "-g", "1", "-movflags", "+faststart", cls.mp4],
            capture_output=True, text=True, timeout=60)
        if make.returncode != 0:
            cls.tmp.cleanup()
            raise AssertionError(f"ffmpeg could not make the test video: {make.stderr}")

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_mp4_gives_the_events_of_the_folder(self):
        sid = session()
        code, lines, err = client("--url", self.guarded.url, "--session", sid, "--token-file", self.guarded.token_file, self.mp4)
        self.assertEqual(code, 0, err)
        self.assertEqual(err, "")
        self.assert_events(lines, self.expected, sid)

    def test_truncated_mp4_fails_after_the_last_good_frame(self):
        cut = os.path.join(self.tmp.name, "cut.mp4")
        with open(self.mp4, "rb") as f:
            data = f.read()
        with open(cut, "wb") as f:
            f.write(data[: len(data) * 3 // 4])
        sid = session()
        code, lines, err = client("--url", self.open.url, "--session", sid, cut)
        self.assertEqual(code, 2, err)
        self.assertTrue(0 < len(lines) < len(self.expected), f"{len(lines)} frames decoded")
        self.assert_events(lines, self.expected[: len(lines)], sid)
        self.assertEqual(len(err.strip().splitlines()), 1, err)
        self.assertIn(f"broke off after {len(lines)} frame(s): ffmpeg:", err)

    def test_unreadable_video_is_an_input_error(self):
        junk = os.path.join(self.tmp.name, "junk.mp4")
        with open(junk, "wb") as f:
            f.write(b"\x00\x00\x00\x18ftypmp42" + os.urandom(200))
        code, lines, err = client("--url", self.open.url, "--session", session(), junk)
        self.assertEqual((code, lines), (2, []))
        self.assertIn("ffmpeg cannot read", err)
        self.assertEqual(len(err.strip().splitlines()), 1, err)

    def test_fps_resamples_the_video(self):
        # 21 frames at 30 fps, resampled to 10 fps: every third frame.
        code, lines, err = client("--url", self.open.url, "--session", session(), "--fps", "10", self.mp4)
        self.assertEqual(code, 0, err)
        self.assertEqual(len(lines), 7)


if __name__ == "__main__":
    unittest.main()
