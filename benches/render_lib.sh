# What benches/render_cost.sh and benches/render_throughput.sh share; sourced, not run.
#
#   render_bench_init SCRIPT HELP_LINES "$@"   the arguments ASMC VENV [WORK_DIR] into asmc, venv, work, py, root
#                                              (SCRIPT, the name messages start with, into bench);
#                                              SIZE, THREADS, RENDER_ARGS into size, threads, render_args
#   render_bench_subset JOBS DST STATES PER    the first PER images of STATES states spread evenly over JOBS
#   render_bench_run NAME ARGS...              render WORK/subset.jsonl into WORK/NAME; user, sys and wall
#                                              seconds and peak RSS (KB) into WORK/NAME.cpu (/usr/bin/time)

render_bench_init() {
  local help="$2"
  bench="$1"
  shift 2
  if [ $# -lt 2 ]; then
    sed -n "$help" "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
  fi
  asmc="$(realpath "$1")"
  venv="$(realpath "$2")"
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  size="${SIZE:-512x512}"
  threads="${THREADS:-0}"
  render_args="${RENDER_ARGS:-}"
  if [ $# -ge 3 ]; then
    mkdir -p "$3"
    work="$(realpath "$3")"
  else
    work="$(mktemp -d -t "asmc-${bench%.sh}.XXXXXX")"
    [ "${KEEP:-0}" = 1 ] || trap 'rm -rf "$work"' EXIT
  fi
  py="$venv/bin/python"
  [ -x "$py" ] || { echo "$bench: no python in $venv (bash render/setup.sh $venv)" >&2; exit 2; }
  [ -x /usr/bin/time ] || { echo "$bench: needs /usr/bin/time (GNU time)" >&2; exit 2; }
}

render_bench_subset() {
  "$py" - "$bench" "$@" <<'EOF'
import json, sys
bench, src, dst, n, per = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
with open(src, encoding="utf-8") as f:
    header, lines = f.readline(), f.readlines()
scenes = [i for i, line in enumerate(lines) if line.startswith('{"scene":')]
n = min(n, len(scenes))
pick = sorted({scenes[round(k * (len(scenes) - 1) / max(n - 1, 1))] for k in range(n)})
with open(dst, "w", encoding="utf-8") as out:
    out.write(header)
    for i in pick:
        images = [line for line in lines[i + 1 : i + 1 + per] if not line.startswith('{"scene":')]
        out.write(lines[i] + "".join(images))  # the scene line and its first images
print(f"{bench}: {len(pick) * per} jobs, the first {per} image(s) of states "
      + " ".join(json.loads(lines[i])["scene"]["state"] for i in pick), file=sys.stderr)
EOF
}

render_bench_run() {
  local name="$1"
  shift
  rm -rf "${work:?}/$name"
  # shellcheck disable=SC2086  # RENDER_ARGS is a list of flags
  /usr/bin/time -f "%U %S %e %M" -o "$work/$name.cpu" \
    "$venv/bin/asmc-render" --jobs "$work/subset.jsonl" --build-dir "$work/drawer" --out "$work/$name" \
    --size "$size" --threads "$threads" "$@" $render_args 2>"$work/$name.log" ||
    { tail -20 "$work/$name.log" >&2; exit 1; }
}
