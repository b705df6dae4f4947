#!/usr/bin/env bash
# The workbench web client (GET / of `asmc serve`) in a real browser: Debian's
# headless Chromium, whose fake camera plays a clip made from the runtime
# fixture's frames (progress, an error, its repair, a skip, a step back, a
# lost view), against the real server on the colour-coded fake detector.
#
#   tools/check_client_in_chromium.sh ASMC_BINARY [SCREENSHOT.png]
#
# Run 1 (no token): the error message, its repair and then the "Fixed"
# confirmation appear in that order; SCREENSHOT.png (1000x700) shows the
# error alert. Run 2 (--token-file): the page asks for the token, refuses a
# wrong one, and streams once the right one is typed in. Run 3 (--tls): run 1
# again over HTTPS and wss:// with the self-signed certificate the server
# makes on its first start (kept in a scratch XDG_CONFIG_HOME). Run 4: the
# model with an embedding output on a clip with a colour it knows no state
# for: the "no state I know" note, then "Fixed" (SCREENSHOT-unmodelled.png).
#
# Needs node + npm (puppeteer-core, pinned in tools/browser/package-lock.json,
# is installed with `npm ci` into tools/browser/node_modules), chromium and
# ffmpeg (both installed with apt-get when missing), python3. Prints one line
# per phase; exit 0 when every check passes, 1 when one fails, 2 on bad usage.
set -euo pipefail

usage() { echo "usage: $0 ASMC_BINARY [SCREENSHOT.png]" >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 2 ] || usage
[ -x "$1" ] || { echo "error: $1 is not an executable" >&2; exit 2; }
asmc=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
shot=""
if [ $# -eq 2 ]; then
    mkdir -p "$(dirname "$2")"
    shot=$(cd "$(dirname "$2")" && pwd)/$(basename "$2")
fi
cd "$(dirname "$0")/.."
fixture=$PWD/tests/fixtures/runtime

apt_install() {
    local sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq && $sudo apt-get install -y -qq "$@" >/dev/null
}
command -v chromium >/dev/null 2>&1 || [ -n "${CHROMIUM:-}" ] || apt_install chromium
command -v ffmpeg >/dev/null 2>&1 || apt_install ffmpeg
command -v npm >/dev/null 2>&1 || apt_install nodejs npm
chromium=${CHROMIUM:-$(command -v chromium)}

# puppeteer-core exactly as locked; reinstalled when the lock file changes.
lock_sum=$(sha256sum tools/browser/package-lock.json | cut -d' ' -f1)
if [ "$(cat tools/browser/node_modules/.asmc-lock-sha256 2>/dev/null)" != "$lock_sum" ]; then
    (cd tools/browser && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error >/dev/null)
    echo "$lock_sum" >tools/browser/node_modules/.asmc-lock-sha256
fi

work=$(mktemp -d)
server_pid=""
stop_server() {
    if [ -n "$server_pid" ]; then
        kill "$server_pid" 2>/dev/null || true
        wait "$server_pid" 2>/dev/null || true
        server_pid=""
    fi
}
trap 'stop_server; rm -rf "$work"' EXIT
trap 'exit 130' INT TERM

# The clip: the fixture's frames in expected.json's order, each state held
# long enough for the vote (the page sends up to 15 frames/s; the vote needs
# min_agreement of `window` frames), the error longest so the screenshot
# catches it. yuv420p, as a real camera's frames are.
python3 - "$fixture" "$work/clip.txt" <<'PY'
import json, os, sys
fixture, out = sys.argv[1:3]
expected = json.load(open(os.path.join(fixture, "expected.json")))
tables = json.load(open(os.path.join(fixture, "runtime.json")))
window = tables["vote"]["window"]
errors = {c["index"] for c in tables["classes"] if c["kind"] == "error"}
groups = []
for f in expected["frames"]:
    if groups and groups[-1]["colour"] == f["colour"]:
        groups[-1]["files"].append(f["file"])
    else:
        groups.append({"colour": f["colour"], "error": f["class"] in errors and f["conf"] >= 0.25,
                       "files": [f["file"]]})
with open(out, "w") as o:
    for g in groups:
        assert len(g["files"]) >= window, g
        hold = 3.0 if g["error"] else 1.5  # seconds; >= 10 frames at 15/s, window is %d
        for f in g["files"]:
            o.write("file '%s'\nduration %.3f\n" % (os.path.join(fixture, f), hold / len(g["files"])))
    o.write("file '%s'\n" % os.path.join(fixture, groups[-1]["files"][-1]))
PY
ffmpeg -nostdin -loglevel error -y -f concat -safe 0 -i "$work/clip.txt" \
    -vf "fps=10,scale=320:240:flags=neighbor,format=yuv420p" -f yuv4mpegpipe "$work/clip.y4m"
# The unmodelled walk (S0, orange, S0, S1; tools/make_runtime_fixtures.py), orange held longest.
python3 - "$fixture/unmodelled/walk" "$work/walk.txt" <<'PY'
import os, sys
walk, out = sys.argv[1:3]
frames = sorted(os.listdir(walk))
with open(out, "w") as o:
    for i in range(0, len(frames), 3):
        for f in frames[i:i + 3]:
            o.write("file '%s'\nduration %.3f\n" % (os.path.join(walk, f), (3.0 if i == 3 else 1.5) / 3))
    o.write("file '%s'\n" % os.path.join(walk, frames[-1]))
PY
ffmpeg -nostdin -loglevel error -y -f concat -safe 0 -i "$work/walk.txt" \
    -vf "fps=10,scale=320:240:flags=neighbor,format=yuv420p" -f yuv4mpegpipe "$work/walk.y4m"

# Starts the server on a free port with extra flags; sets $base.
start_server() {
    local name=$1; shift
    : >"$work/serve-$name.log"  # there before the server opens it: read below at once
    "$asmc" serve --tables "$fixture/runtime.json" --model "$fixture/${model:-colour_stateyolo.onnx}" \
        --listen 127.0.0.1:0 "$@" 2>"$work/serve-$name.log" &
    server_pid=$!
    local port="" i
    for i in $(seq 1 300); do
        port=$(sed -n 's|^asmc serve: listening on https\{0,1\}://127\.0\.0\.1:\([0-9]*\).*|\1|p;T;q' "$work/serve-$name.log")
        [ -n "$port" ] && break
        kill -0 "$server_pid" 2>/dev/null || break
        sleep 0.1
    done
    if [ -z "$port" ]; then
        echo "FAIL: asmc serve did not start:" >&2; cat "$work/serve-$name.log" >&2; exit 1
    fi
    local scheme=http
    grep -q '^asmc serve: listening on https://' "$work/serve-$name.log" && scheme=https
    base=$scheme://127.0.0.1:$port
    python3 - "$base/health" <<'PY' || { echo "FAIL: $base/health did not answer" >&2; exit 1; }
import ssl, sys, time, urllib.request
# The server's own self-signed certificate: the check is that it answers.
insecure = ssl._create_unverified_context()
for _ in range(100):
    try:
        urllib.request.urlopen(sys.argv[1], timeout=2, context=insecure).read()
        sys.exit(0)
    except OSError:
        time.sleep(0.1)
sys.exit(1)
PY
}

run_check() {
    local name=$1; shift
    CHROMIUM=$chromium node tools/browser/check_client.mjs --base "$base" --clip "${clip:-$work/clip.y4m}" "$@" || {
        echo "--- asmc serve ($name) said:" >&2; tail -20 "$work/serve-$name.log" >&2; exit 1; }
}

start_server plain
run_check plain --mode plain ${shot:+--screenshot "$shot"}
stop_server

token=$(python3 -c 'import secrets; print(secrets.token_urlsafe(18))')
printf '%s\n' "$token" >"$work/token"
start_server token --token-file "$work/token"
run_check token --mode token --token "$token"
stop_server

XDG_CONFIG_HOME=$work/config start_server tls --tls
grep -q '^asmc serve: certificate SHA-256 ' "$work/serve-tls.log" || {
    echo "FAIL: asmc serve --tls printed no certificate fingerprint" >&2; cat "$work/serve-tls.log" >&2; exit 1; }
run_check tls --mode plain
stop_server

model=colour_yolo_embedding.onnx start_server unmodelled
clip=$work/walk.y4m run_check unmodelled --mode unmodelled ${shot:+--screenshot "${shot%.png}-unmodelled.png"}
stop_server

echo "ok: the workbench client works in chromium (error, repair, fixed; token prompt; over HTTPS; unmodelled)"
