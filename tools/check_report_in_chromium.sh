#!/usr/bin/env bash
# Opens an `asmc preview` report in headless Chromium and checks that it
# renders: a screenshot of the page that is not blank, and every <img> of
# the page loaded by the browser (plus: every referenced file exists and
# is a decodable PNG).
#
#   tools/check_report_in_chromium.sh REPORT_DIR [SCREENSHOT.png]
#
# Needs Debian's chromium (`apt-get install -y chromium`; set CHROMIUM to
# use another binary) and python3 (standard library only). The report dir
# is not modified: the check runs on a copy. Exit 0 when every check
# passes, 1 when one fails, 2 on bad usage or a missing tool.
set -euo pipefail

usage() { echo "usage: $0 REPORT_DIR [SCREENSHOT.png]" >&2; exit 2; }
[ $# -ge 1 ] && [ $# -le 2 ] || usage
report=$(cd "$1" 2>/dev/null && pwd) || { echo "error: no such directory: $1" >&2; exit 2; }
[ -f "$report/index.html" ] || { echo "error: $report/index.html does not exist" >&2; exit 2; }
chromium=${CHROMIUM:-chromium}
command -v "$chromium" >/dev/null || {
    echo "error: $chromium not found; install it with: apt-get install -y chromium" >&2; exit 2; }
command -v python3 >/dev/null || { echo "error: python3 not found" >&2; exit 2; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -R "$report" "$work/report"
shot=${2:-$work/screenshot.png}

# Chromium runs as root in CI containers, which needs --no-sandbox; a fresh
# profile keeps runs independent of each other.
browse() {
    timeout 120 "$chromium" --headless --no-sandbox --disable-gpu --hide-scrollbars \
        --no-first-run --user-data-dir="$work/profile" --window-size=1200,900 "$@" \
        2>"$work/chromium.log"
}

browse --screenshot="$shot" "file://$work/report/index.html" >/dev/null || {
    echo "error: chromium failed to take a screenshot:" >&2; tail -5 "$work/chromium.log" >&2; exit 1; }

# A copy of the page that, once everything has loaded, writes the load state
# of every image into the DOM that --dump-dom prints.
python3 - "$work/report/index.html" "$work/report/asmc-probe.html" <<'PY'
import sys
html = open(sys.argv[1], encoding="utf-8").read()
probe = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                   .map(function (i) { return i.getAttribute('src'); });
  var out = document.createElement('pre');
  out.id = 'asmc-image-check';
  out.textContent = 'images ' + imgs.length + ' broken ' + broken.length + ' ' + broken.join(' ');
  document.body.appendChild(out);
});
</script>"""
if "</body>" not in html:
    sys.exit("error: index.html has no </body>")
open(sys.argv[2], "w", encoding="utf-8").write(html.replace("</body>", probe + "</body>", 1))
PY
browse --dump-dom --virtual-time-budget=10000 "file://$work/report/asmc-probe.html" >"$work/dom.html" || {
    echo "error: chromium failed to load the page:" >&2; tail -5 "$work/chromium.log" >&2; exit 1; }

python3 - "$shot" "$work/report" "$work/dom.html" "$report" <<'PY'
import collections, html.parser, os, re, struct, sys, urllib.parse, zlib

def decode_png(path):
    """(width, height, channels, rows) of an 8-bit, non-interlaced PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    pos, idat, header = 8, [], None
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if zlib.crc32(kind + body) != struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])[0]:
            raise ValueError("bad CRC in chunk %r" % kind)
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None:
        raise ValueError("no IHDR chunk")
    w, h, depth, ctype, _, _, interlace = header
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(ctype)
    if depth != 8 or channels is None or interlace != 0:
        raise ValueError("unsupported PNG: depth %d, colour type %d, interlace %d" % (depth, ctype, interlace))
    raw = zlib.decompress(b"".join(idat))
    stride = w * channels
    if len(raw) != h * (stride + 1):
        raise ValueError("image data has %d bytes, expected %d" % (len(raw), h * (stride + 1)))
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        cur = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        if f == 1:
            for i in range(channels, stride):
                cur[i] = (cur[i] + cur[i - channels]) & 255
        elif f == 2:
            cur = bytearray((a + b) & 255 for a, b in zip(cur, prev))
        elif f == 3:
            for i in range(stride):
                left = cur[i - channels] if i >= channels else 0
                cur[i] = (cur[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:
            for i in range(stride):
                a = cur[i - channels] if i >= channels else 0
                b = prev[i]
                c = prev[i - channels] if i >= channels else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (cur[i] + pred) & 255
        elif f != 0:
            raise ValueError("bad filter type %d in row %d" % (f, y))
        rows.append(bytes(cur))
        prev = cur
    return w, h, channels, rows

failures = []
shot, report, dom, original = sys.argv[1:5]

w, h, ch, rows = decode_png(shot)
colours = collections.Counter()
for row in rows:
    for x in range(0, len(row), ch):
        colours[row[x:x + min(ch, 3)]] += 1
top_share = colours.most_common(1)[0][1] / float(w * h)
print("screenshot: %dx%d, %d colours, most common covers %.1f%%" % (w, h, len(colours), 100 * top_share))
if (w, h) != (1200, 900):
    failures.append("screenshot is %dx%d, not 1200x900" % (w, h))
if len(colours) < 16 or top_share > 0.98:
    failures.append("the screenshot is blank")

class Images(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.srcs = []
    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.srcs.append(dict(attrs).get("src") or "")
parser = Images()
parser.feed(open(os.path.join(report, "index.html"), encoding="utf-8").read())
if not parser.srcs:
    failures.append("index.html has no images")
for src in parser.srcs:
    path = os.path.join(report, urllib.parse.unquote(src))
    try:
        iw, ih, _, _ = decode_png(path)
        if iw == 0 or ih == 0:
            failures.append("%s is empty" % src)
    except (OSError, ValueError, zlib.error) as e:
        failures.append("image %s: %s" % (src, e))

m = re.search(r'id="asmc-image-check">images (\d+) broken (\d+) ?([^<]*)<', open(dom, encoding="utf-8").read())
if not m:
    failures.append("the page did not finish loading in chromium (no image report in the DOM)")
else:
    total, broken, which = int(m.group(1)), int(m.group(2)), m.group(3).strip()
    print("chromium: %d images, %d broken" % (total, broken))
    if total != len(parser.srcs):
        failures.append("chromium saw %d images, index.html has %d" % (total, len(parser.srcs)))
    if broken:
        failures.append("chromium could not load: %s" % which)

for f in failures:
    print("FAIL: " + f, file=sys.stderr)
if failures:
    sys.exit(1)
print("ok: %s renders in chromium; all %d images load" % (original, len(parser.srcs)))
PY
