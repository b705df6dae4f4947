#!/usr/bin/env python3
"""`asmc eval` against pycocotools and faster-coco-eval, side by side on the
same generated data sets (1,000 and 10,000 images by default), with the
numbers of all three checked to agree. Prints the BENCHMARKS.md table.

  venv/bin/python benches/eval_bench.py --asmc target/release/asmc [--sizes 1000,10000] [--runs 3]

The venv needs numpy, pycocotools and faster-coco-eval (benches/eval.sh makes
one). The data come from tools/eval_reference.py (the generator of the eval
test fixtures); each tool is timed from ready-made Python dicts (the COCO
index, loadRes, evaluate, accumulate, summarize) and `asmc eval` end to end
as a process, reading the YOLO text files itself. Each contender's best of
--runs counts, and the runs alternate between the contenders.
"""

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

TOOLS = Path(__file__).resolve().parent.parent / "tools"
sys.path.insert(0, str(TOOLS))
import bench_eval  # noqa: E402  (asmc eval as a process, the comparison of results)
import eval_reference as ref  # noqa: E402


def run_pycocotools(gt, dets, bound):
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = ref.COCO()
        coco_gt.dataset = gt
        coco_gt.createIndex()
        ev = ref.COCOeval(coco_gt, coco_gt.loadRes(dets), "bbox")
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return time.perf_counter() - t0, ref.coco_summary(ev, bound)


def run_faster_coco_eval(gt, dets, bound):
    from faster_coco_eval import COCO, COCOeval_faster

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        coco_gt = COCO(gt)
        ev = COCOeval_faster(coco_gt, coco_gt.loadRes(dets), "bbox", print_function=lambda *a, **k: None)
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    return time.perf_counter() - t0, ref.coco_summary(ev, bound)


def bench_size(asmc, n, classes, runs):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "data"
        ref.write_files(root, ref.random_dataset(11, n, classes, (1, 6), (0, 10), 4))
        t0 = time.perf_counter()
        images = ref.read_dataset(root)
        read_s = time.perf_counter() - t0
        gt, dets, bound = ref.coco_dicts(images)
        best = {"pycocotools": float("inf"), "faster-coco-eval": float("inf"), "asmc": float("inf")}
        res = {}
        for _ in range(runs):
            for name, fn in (("pycocotools", run_pycocotools), ("faster-coco-eval", run_faster_coco_eval)):
                s, r = fn(gt, dets, bound)
                best[name], res[name] = min(best[name], s), r
            s, r = bench_eval.time_asmc(asmc, root, "coco", 1)
            best["asmc"], res["asmc"] = min(best["asmc"], s), r
    return {
        "images": len(images), "labels": len(gt["annotations"]), "predictions": len(dets), "read_s": read_s,
        "seconds": best,
        "asmc_vs_pycocotools": bench_eval.worst_diff(res["asmc"], res["pycocotools"]),
        "asmc_vs_faster": bench_eval.worst_diff(res["asmc"], res["faster-coco-eval"]),
        "faster_vs_pycocotools": bench_eval.worst_diff(res["faster-coco-eval"], res["pycocotools"]),
        "map50_95": res["asmc"]["map50_95"],
    }


def markdown(results, cmd, runs):
    rows = [
        f"| images (labels, predictions) | pycocotools | faster-coco-eval | `asmc eval --convention coco` "
        f"(process, reads the files) | asmc vs pycocotools | asmc vs faster-coco-eval | "
        f"worst difference of mAP50, mAP50-95 and per-class AP (asmc-pycocotools / asmc-faster / faster-pycocotools) "
        f"| command |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        s = r["seconds"]
        rows.append(
            f"| {r['images']:,} ({r['labels']:,}, {r['predictions']:,}) | {s['pycocotools']:.3f} s | "
            f"{s['faster-coco-eval']:.3f} s | {s['asmc']:.3f} s | {s['pycocotools'] / s['asmc']:.1f}x | "
            f"{s['faster-coco-eval'] / s['asmc']:.1f}x | {r['asmc_vs_pycocotools']:.1e} / {r['asmc_vs_faster']:.1e} / "
            f"{r['faster_vs_pycocotools']:.1e} | `{cmd}` |")
    rows.append("")
    rows.append(f"Best of {runs} runs each; Python's own reading of the YOLO files, which the two Python "
                "tools' times leave out, took " +
                ", ".join(f"{r['read_s']:.3f} s ({r['images']:,} images)" for r in results) + ".")
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description="asmc eval vs pycocotools and faster-coco-eval")
    ap.add_argument("--asmc", required=True)
    ap.add_argument("--sizes", default="1000,10000")
    ap.add_argument("--classes", type=int, default=14)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--command", default="benches/eval.sh")
    args = ap.parse_args()
    results = []
    for n in (int(s) for s in args.sizes.split(",")):
        r = bench_size(args.asmc, n, args.classes, args.runs)
        print(r, file=sys.stderr)
        results.append(r)
    print(markdown(results, args.command, args.runs))
    same = all(max(r["asmc_vs_pycocotools"], r["asmc_vs_faster"]) <= 1e-6 for r in results)
    fast = all(r["seconds"]["pycocotools"] / r["seconds"]["asmc"] >= 10 for r in results)
    print(f"\nnumbers agree to 1e-6: {same}; asmc >= 10x faster than pycocotools: {fast}")
    sys.exit(0 if same and fast else 1)


if __name__ == "__main__":
    main()
