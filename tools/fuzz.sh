#!/usr/bin/env bash
# Builds every cargo-fuzz target of fuzz/ and runs each for SECONDS
# (default 60), seeded from the repository's examples, fixtures and packs
# plus the few seeds under fuzz/corpus/. Fails if any target crashes,
# hangs or runs out of memory; prints a summary either way.
#
#   tools/fuzz.sh [SECONDS_PER_TARGET]
#
# Works on a fresh machine: installs cargo-fuzz if it is missing and, when
# no nightly toolchain is installed, builds with RUSTC_BOOTSTRAP=1 on
# stable (cargo-fuzz needs -Z flags). New inputs go to a scratch corpus
# (FUZZ_WORK, default a temporary folder), never into the repository;
# crashes are kept under fuzz/artifacts/TARGET/.
#
# FUZZ_PARALLEL sets how many targets run at once (default: one per core);
# FUZZ_TARGETS="check rules" limits the run to some targets; FUZZ_JOBS sets
# the build's parallelism (default: all cores); FUZZ_TARGET_DIR builds
# elsewhere than fuzz/target; FUZZ_TOOLCHAIN=stable takes the fallback
# even where nightly is installed (to test it).
set -euo pipefail

seconds="${1:-60}"
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
    echo "usage: tools/fuzz.sh [SECONDS_PER_TARGET]" >&2
    exit 2
fi
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root/fuzz"

if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "== installing cargo-fuzz"
    cargo install cargo-fuzz --version 0.13.2 --locked  # pinned like every other tool
fi
if [ "${FUZZ_TOOLCHAIN:-}" != stable ] && cargo +nightly --version >/dev/null 2>&1; then
    toolchain=(+nightly)
    echo "== toolchain: nightly ($(cargo +nightly --version))"
else
    toolchain=()
    export RUSTC_BOOTSTRAP=1
    echo "== toolchain: stable with RUSTC_BOOTSTRAP=1 ($(cargo --version))"
fi
if [ -n "${FUZZ_JOBS:-}" ]; then
    export CARGO_BUILD_JOBS="$FUZZ_JOBS"
fi
flags=(--debug-assertions)
if [ -n "${FUZZ_TARGET_DIR:-}" ]; then
    flags+=(--target-dir "$FUZZ_TARGET_DIR")
fi

targets="${FUZZ_TARGETS:-$(cargo "${toolchain[@]}" fuzz list)}"
work="${FUZZ_WORK:-$(mktemp -d "${TMPDIR:-/tmp}/asmc-fuzz.XXXXXX")}"
mkdir -p "$work"

started=$SECONDS
echo "== building (debug assertions on, address sanitizer)"
# All targets in one cargo run: they share every dependency.
cargo "${toolchain[@]}" fuzz build "${flags[@]}"
build_seconds=$((SECONDS - started))

# Seeds that live elsewhere in the repository are copied, not committed
# twice. The mesh target reads a format byte (0 STL, 1 OBJ, 2 PLY) first.
seed() {
    local target="$1"
    local dir="$work/seeds/$target"
    mkdir -p "$dir"
    if [ -d "$root/fuzz/corpus/$target" ]; then
        cp "$root/fuzz/corpus/$target/"* "$dir/" 2>/dev/null || true
    fi
    case "$target" in
    check)
        find "$root/examples" "$root/rules" "$root/tests/fixtures/check" \
            "$root/tests/fixtures/language" -name '*.asm' -o -name '*.rules' |
            while read -r f; do cp "$f" "$dir/$(echo "${f#"$root"/}" | tr / _)"; done
        ;;
    rules)
        find "$root/rules" "$root/tests/fixtures" -name '*.rules' |
            while read -r f; do cp "$f" "$dir/$(echo "${f#"$root"/}" | tr / _)"; done
        ;;
    mesh)
        for f in "$root/rules/tests/extra/keyed_peg.stl" "$root/examples/toy_car/meshes/pin.stl" \
            "$root/tests/fixtures/check/meshes/garbage.stl"; do
            { printf '\0'; cat "$f"; } >"$dir/stl_$(basename "$f")"
        done
        ;;
    gltf)
        # Buffers in the file only: the target reads no .bin.
        cp "$root/tests/fixtures/gltf/car.glb" "$root/tests/fixtures/gltf/embedded.gltf" "$dir/"
        ;;
    frame)
        cp "$root/tests/fixtures/runtime/ambiguous.png" "$dir/"
        cp "$root/tests/fixtures/runtime/frames/000.png" "$dir/frame_000.png"
        ;;
    tables)
        cp "$root/tests/fixtures/runtime/runtime.json" "$dir/"
        ;;
    esac
    echo "$dir"
}

# One target: fuzz it, then leave its result, executions and coverage in
# $work/TARGET.result (so that targets can run side by side).
fuzz_one() {
    local t="$1" seeds corpus log result execs cov
    seeds="$(seed "$t")"
    corpus="$work/corpus/$t"
    mkdir -p "$corpus" "$root/fuzz/artifacts/$t"
    log="$work/$t.log"
    # -timeout: one input taking 10 s is a hang; -rss_limit_mb: 2 GB is
    # an out-of-memory. The first folder receives the new inputs.
    if cargo "${toolchain[@]}" fuzz run "${flags[@]}" "$t" "$corpus" "$seeds" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
        -print_final_stats=1 >"$log" 2>&1; then
        result=ok
    else
        result=FAILED
        grep -E "ERROR: libFuzzer|panicked at|SUMMARY|Test unit written" "$log" | head -5 | sed "s/^/$t: /" || true
    fi
    execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
    cov="$(grep -oE '(INITED|DONE|NEW|REDUCE|pulse) +cov: [0-9]+ ft: [0-9]+' "$log" | tail -1 |
        sed -E 's/.*cov: ([0-9]+) ft: ([0-9]+)/\1 edges, \2 features/')"
    printf '%-8s %-7s %12s  %s\n' "$t" "$result" "${execs:-?}" "${cov:-?}" >"$work/$t.result"
}

# libFuzzer uses one core; FUZZ_PARALLEL targets (default: one per core)
# run side by side, each for the full time.
parallel="${FUZZ_PARALLEL:-$(nproc 2>/dev/null || echo 1)}"
running=0
for t in $targets; do
    echo "== $t: ${seconds}s"
    fuzz_one "$t" &
    running=$((running + 1))
    if [ "$running" -ge "$parallel" ]; then
        wait -n || true
        running=$((running - 1))
    fi
done
wait || true
echo
echo "== summary: build ${build_seconds}s, ${seconds}s per target, $parallel at a time, total $((SECONDS - started))s"
printf '%-8s %-7s %12s  %s\n' target result executions coverage
failed=0
for t in $targets; do
    if [ -f "$work/$t.result" ]; then
        cat "$work/$t.result"
        grep -q ' ok ' "$work/$t.result" || failed=1
    else
        printf '%-8s %-7s\n' "$t" FAILED
        failed=1
    fi
done
echo "logs and corpora: $work"
if [ "$failed" -ne 0 ]; then
    echo "crashing inputs: fuzz/artifacts/ (reproduce: cargo fuzz run TARGET FILE)" >&2
    exit 1
fi
