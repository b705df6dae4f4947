#!/usr/bin/env python3
"""Rendered sequences through `asmc eval --sequences`, on a model whose outputs are known.

The rendered frames are copied with their top-left quadrant painted in the colour of the state the truth
says the frame shows, and one stray frame painted as another state. The colour fixture model of
tools/make_runtime_fixtures.py, built here for the build's classes (a prototype colour for every state
the sequences show, none for the others), detects the painted quadrant's state; the rest of each frame
is the render, which matches no prototype. So each event and its frame follow from the vote: with a
window of 5 (3 votes) every change of state is reported 2 frames after it happened and the stray frame
changes nothing; the report must say exactly that for the truth's errors, repairs and steps.

Usage: check_sequence_events.py ASMC TABLES SEQUENCES_DIR WORK_DIR
(needs numpy, Pillow and onnx: the training venv has them)
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_runtime_fixtures import SIZE, build_model  # noqa: E402

WINDOW, VOTES = 5, 3
# Saturated colours far apart (squared RGB distance 0.25 or more) and from the grey and wood of the renders.
PALETTE = [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, 0, 1), (0, 1, 1), (1, 0.5, 0), (0.5, 0, 1)]
NEVER = (5.0, 5.0, 5.0)  # out of the colour cube: a class no frame is painted as
SHARP = 40.0  # score sigmoid(3 - 40 d2): only a quadrant within d2 < 0.1 of a prototype counts


def main():
    asmc, tables_path, seq_dir, work = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4])
    tables = json.loads(tables_path.read_text())
    classes = tables["classes"]
    truths = {p.parent.name: json.loads(p.read_text()) for p in sorted(seq_dir.glob("*/truth.json"))}
    assert truths, f"no rendered sequence in {seq_dir}"
    shown = sorted({s["class"] for t in truths.values() for s in t["segments"]})
    assert len(shown) <= len(PALETTE), f"{len(shown)} states shown, {len(PALETTE)} colours"
    colour = {c: PALETTE[k] for k, c in enumerate(shown)}
    protos = np.array([colour.get(c["index"], NEVER) for c in classes], dtype=np.float32)
    model = work / "colour_model.onnx"
    work.mkdir(parents=True, exist_ok=True)
    model.write_bytes(build_model(False, False, tables, protos, SHARP).SerializeToString())

    expected = {"made": 0, "progress": 0, "repairs": 0}
    for name, truth in truths.items():
        assert (truth["width"], truth["height"]) == (SIZE, SIZE), "render the sequences at 64x64"
        dst = work / "sequences" / name
        shutil.rmtree(dst, ignore_errors=True)
        (dst / "frames").mkdir(parents=True)
        shutil.copy(seq_dir / name / "truth.json", dst / "truth.json")
        painted = [colour[s["class"]] for s in truth["segments"] for _ in range(s["frames"])]
        # One stray frame in the middle of the first long enough segment: one vote of 5 changes nothing.
        long = next((s for s in truth["segments"] if s["frames"] >= 2 * VOTES + 1), None)
        if long is not None:
            other = next(c for c in shown if c != long["class"])
            painted[long["first"] + long["frames"] // 2] = colour[other]
        for n, rgb in enumerate(painted):
            frame = np.array(Image.open(seq_dir / name / "frames" / f"{n:06d}.png").convert("RGB"))
            frame[: SIZE // 2, : SIZE // 2] = np.round(np.array(rgb) * 255).astype(np.uint8)
            Image.fromarray(frame).save(dst / "frames" / f"{n:06d}.png")
        for a, b in zip(truth["segments"], truth["segments"][1:]):
            ka, kb = classes[a["class"]]["kind"], classes[b["class"]]["kind"]
            if kb == "error":
                expected["made"] += 1
            elif ka == "error":
                expected["repairs"] += 1
            elif b["class"] in classes[a["class"]]["next"]:
                expected["progress"] += 1
    assert expected["made"] > 0, "the sequences make no error"

    out = subprocess.run(
        [asmc, "eval", "--sequences", str(work / "sequences"), "--model", str(model), "--tables", str(tables_path),
         "--window", str(WINDOW), "--format", "json"],
        capture_output=True, text=True, check=False,
    )
    assert out.returncode == 0, out.stderr
    w = json.loads(out.stdout)["windows"][0]
    e = w["errors"]
    made = expected["made"]
    got = (e["made"], e["detected"], e["right_state"], e["right_repair"], w["false_errors"], w["other_events"])
    assert got == (made, made, made, made, 0, 0), (got, w)
    assert e["frames_to_event"] == {"median": VOTES - 1, "p90": VOTES - 1}, e
    assert w["progress"] == {"expected": expected["progress"], "correct": expected["progress"]}, w["progress"]
    assert w["repairs"] == {"expected": expected["repairs"], "detected": expected["repairs"]}, w["repairs"]
    frames = sum(t["frames"] for t in truths.values())
    print(
        f"asmc eval --sequences on painted renders: {len(truths)} sequence(s), {frames} frames, "
        f"{made} error(s) detected {VOTES - 1} frames after they were made, {expected['repairs']} repair(s), "
        f"{expected['progress']} step(s), no false alarm"
    )


if __name__ == "__main__":
    main()
