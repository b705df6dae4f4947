#!/usr/bin/env python3
"""Times `asmc eval` against pycocotools (and the numpy port of the YOLO
validators' ap_per_class) on one generated set of 10,000 images, and checks
that the numbers agree to 1e-6.

  venv/bin/python benches/bench_eval.py --asmc target/release/asmc [--images 10000]

Both sides start from the same YOLO text files on disk. pycocotools is timed
from ready-made dicts (COCO index, loadRes, evaluate, accumulate, summarize)
and end to end (reading the files too); asmc is timed end to end, as a
process, including its start-up and file reading.
"""

import argparse
import contextlib
import io
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import eval_reference as ref  # noqa: E402  (the fixture generator in tools/)


def time_asmc(asmc, root, convention, runs):
    best, report = None, None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = subprocess.run([asmc, "eval", "--labels", str(root / "labels"), "--predictions",
                              str(root / "predictions"), "--convention", convention, "--format", "json"],
                             check=True, capture_output=True, text=True)
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
        report = json.loads(out.stdout)
    return best, report


def time_pycocotools(images):
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        result = ref.coco_reference(images)
    return time.perf_counter() - t0, result


def worst_diff(ours, theirs):
    """Largest difference of mAP50, mAP50-95 and the per-class APs; infinite
    when the two disagree on which classes have an AP at all."""
    diffs = [abs(ours["map50"] - theirs["map50"]), abs(ours["map50_95"] - theirs["map50_95"])]
    mine = {r["class"]: r for r in ours["per_class"]}
    if set(mine) != {r["class"] for r in theirs["per_class"]}:
        return float("inf")
    for row in theirs["per_class"]:
        diffs += [abs(mine[row["class"]]["ap50"] - row["ap50"]), abs(mine[row["class"]]["ap50_95"] - row["ap50_95"])]
    return max(diffs)


def check(name, ours, theirs):
    worst = worst_diff(ours, theirs)
    status = "ok" if worst <= 1e-6 else "MISMATCH"
    print(f"  {name}: worst |asmc - reference| = {worst:.3e} ({status})")
    return worst <= 1e-6


def main():
    parser = argparse.ArgumentParser(description="asmc eval vs pycocotools")
    parser.add_argument("--asmc", required=True, help="path to the asmc binary")
    parser.add_argument("--images", type=int, default=10_000)
    parser.add_argument("--classes", type=int, default=14)
    parser.add_argument("--runs", type=int, default=3, help="asmc runs (the best counts)")
    parser.add_argument("--keep", type=Path, help="write the data set here instead of a temporary folder")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp) / "bench"
        data = ref.random_dataset(11, args.images, args.classes, (1, 6), (0, 10), 4)
        ref.write_files(root, data)

        t0 = time.perf_counter()
        images = ref.read_dataset(root)
        read_s = time.perf_counter() - t0
        n_labels = sum(len(l) for _, l, _ in images)
        n_preds = sum(len(p) for _, _, p in images)
        print(f"{len(images)} images, {n_labels} labels, {n_preds} predictions, {args.classes} classes")

        coco_s, coco = time_pycocotools(images)
        t0 = time.perf_counter()
        yolo = ref.yolo_reference(images)
        yolo_s = time.perf_counter() - t0
        asmc_coco_s, asmc_coco = time_asmc(args.asmc, root, "coco", args.runs)
        asmc_yolo_s, asmc_yolo = time_asmc(args.asmc, root, "yolo", args.runs)

        print(f"reading the YOLO files in Python: {read_s:8.3f} s")
        print(f"pycocotools (COCO() + COCOeval):  {coco_s:8.3f} s  (end to end {coco_s + read_s:.3f} s)")
        print(f"asmc eval --convention coco:      {asmc_coco_s:8.3f} s  (end to end, best of {args.runs})")
        print(f"  speed-up: {coco_s / asmc_coco_s:.1f}x over pycocotools from ready-made dicts, "
              f"{(coco_s + read_s) / asmc_coco_s:.1f}x end to end")
        print(f"numpy ap_per_class port:          {yolo_s:8.3f} s  (end to end {yolo_s + read_s:.3f} s)")
        print(f"asmc eval --convention yolo:      {asmc_yolo_s:8.3f} s")
        ok = check("coco", asmc_coco, coco) & check("yolo", asmc_yolo, yolo)
        fast = coco_s / asmc_coco_s >= 10
        print("asmc is at least 10x faster than pycocotools" if fast else "asmc is NOT 10x faster than pycocotools")
        sys.exit(0 if ok and fast else 1)


if __name__ == "__main__":
    main()
