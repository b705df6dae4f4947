#!/usr/bin/env python3
"""End-to-end runtime benchmark: `asmc run` against the Python pipeline a user
would write instead (benches/runtime_pipeline.py), in one run on one machine,
with the answers of both checked to agree. benches/runtime.sh prepares the
inputs (tables, frames, model) and calls this; see BENCHMARKS.md.

Measured, per frame, over the same frames:
  * `asmc run --backend onnxruntime`: the gap between consecutive JSON lines
    on its stdout (it flushes each line), frame 0 (with the model load) left
    out; start-up is the time to the first line;
  * the Python pipeline: OpenCV decode, letterbox, ONNX Runtime, numpy decode
    + NMS, the ported vote/tracker, json.dumps, frame 0 left out;
  * ONNX Runtime inference alone on the letterboxed tensors (the model's own
    cost; both pipelines use one intra-op thread and the full graph
    optimisation, so the three share it);
  * `asmc run --backend tract` on the first --tract-frames frames;
  * post-processing alone on the model's raw outputs of these frames, each
    output put in cache by an untimed pass first (as right after inference):
    asmc's decode + NMS + tracker (benches/runtime_stages.rs) against
    ultralytics' `non_max_suppression` (torch + torchvision) followed by
    `scale_boxes` and the same tracker in Python, and the numpy decoder.
Rounds alternate the contenders so that load on the machine hits them alike.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import runtime_pipeline as rp  # noqa: E402


def pct(values, q):
    return float(np.percentile(np.asarray(values), q))


def frame_files(folder):
    return sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))


def asmc_run(asmc, backend, tables, model, frames, env):
    """(per-frame seconds for frames 1.., seconds to the first line, records)."""
    cmd = [asmc, "run", "--backend", backend, "--tables", str(tables), "--model", str(model),
           *[str(f) for f in frames]]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env)
    stamps, records = [], []
    for line in proc.stdout:
        stamps.append(time.perf_counter())
        records.append(json.loads(line))
    if proc.wait() != 0:
        raise SystemExit(f"{' '.join(cmd[:3])} failed with exit code {proc.returncode}")
    return list(np.diff(stamps)), stamps[0] - t0, records


def python_run(model, tables, frames, conf, iou):
    """(per-frame seconds, per-frame seconds beyond its own inference, records), frame 0 left out."""
    p = rp.Pipeline(model, tables, conf, iou)
    times, beyond, records = [], [], []
    for i, f in enumerate(frames):
        t0 = time.perf_counter()
        line = p.frame(i, f)
        times.append(time.perf_counter() - t0)
        beyond.append(times[-1] - p.last_infer_s)
        records.append(json.loads(line))
    return times[1:], beyond[1:], records


def inference_alone(model, tables, frames):
    p = rp.Pipeline(model, tables)
    tensors = [rp.letterbox(rp.read_rgb(f), p.w, p.h)[0] for f in frames]
    times, outputs = [], []
    for x in tensors:
        t0 = time.perf_counter()
        out = p.infer(x)
        times.append(time.perf_counter() - t0)
        outputs.append(out)
    return times[1:], outputs


def same_answers(a, b, conf_tol):
    """Frames where the records disagree on detection, confirmed state or event."""
    bad = []
    for ra, rb in zip(a, b):
        da, db = ra["detected"], rb["detected"]
        same_det = (da is None and db is None) or (
            da is not None and db is not None and da["class"] == db["class"]
            and abs(da["conf"] - db["conf"]) <= conf_tol)
        if not same_det or ra["confirmed"] != rb["confirmed"] or ra.get("event") != rb.get("event"):
            bad.append(ra["frame"])
    return bad + (["length"] if len(a) != len(b) else [])


def post_python(raw, tables, geom, conf, iou, repeat):
    """ultralytics NMS path and the numpy decoder, each + scale_boxes-like mapping + tracker."""
    import torch

    try:
        from ultralytics.utils.nms import non_max_suppression
    except ImportError:  # older ultralytics
        from ultralytics.utils.ops import non_max_suppression
    from ultralytics.utils.ops import scale_boxes

    from ultralytics.utils import LOGGER

    LOGGER.setLevel("ERROR")  # its NMS time-limit warning; a batch of one is never cut short
    torch.set_num_threads(1)
    nc = len(tables["classes"])
    tensors = [torch.from_numpy(r) for r in raw]
    lb_shape = (tables["input"]["height"], tables["input"]["width"])
    frame_shape = (geom[0][5], geom[0][4])
    torch_t, numpy_t, torch_top = [], [], []
    for rnd in range(repeat):
        tr = rp.Tracker(tables)
        for i, t in enumerate(tensors):
            non_max_suppression(t, conf, iou, max_det=300, nc=nc)  # the output in cache, as after inference
            t0 = time.perf_counter()
            det = non_max_suppression(t, conf, iou, max_det=300, nc=nc)[0]
            det[:, :4] = scale_boxes(lb_shape, det[:, :4], frame_shape)
            top = (int(det[0, 5]), float(det[0, 4])) if len(det) else None
            tr.step(top, float(i))
            torch_t.append(time.perf_counter() - t0)
            if rnd == 0:
                torch_top.append((len(det), top))
        tr = rp.Tracker(tables)
        for i, r in enumerate(raw):
            rp.decode_nms(r, nc, conf, iou)
            t0 = time.perf_counter()
            cls, cf, boxes = rp.decode_nms(r, nc, conf, iou)
            rp.boxes_to_frame(boxes, geom[i])
            tr.step((int(cls[0]), float(cf[0])) if len(cls) else None, float(i))
            numpy_t.append(time.perf_counter() - t0)
    return torch_t, numpy_t, torch_top


def post_asmc(stages, tables_path, frames_dir, raw, conf, iou, repeat):
    raw_path = Path(frames_dir).parent / f"raw_{conf}.f32"
    np.concatenate([r.astype("<f4").ravel() for r in raw]).tofile(raw_path)
    out = subprocess.run([*stages, "--tables", str(tables_path), "--frames", str(frames_dir),
                          "--raw", str(raw_path), "--channels", str(raw[0].shape[1]),
                          "--anchors", str(raw[0].shape[2]), "--conf", str(conf), "--iou", str(iou),
                          "--repeat", str(repeat)], check=True, capture_output=True, text=True)
    raw_path.unlink()
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description="asmc run vs a Python onnxruntime pipeline")
    ap.add_argument("--asmc", required=True)
    ap.add_argument("--stages", nargs="+", help="the runtime_stages example command (leave out to skip post-processing)")
    ap.add_argument("--tables", type=Path, required=True)
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--frames", type=Path, required=True)
    ap.add_argument("--ort-lib", required=True, help="libonnxruntime.so.1.31.1 for asmc")
    ap.add_argument("--check-frames", type=Path, help="PNG frames on which both must answer the same")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--tract-frames", type=int, default=10)
    ap.add_argument("--post-repeat", type=int, default=20)
    ap.add_argument("--json", type=Path, help="write the figures here too")
    ap.add_argument("--markdown", action="store_true", help="print the BENCHMARKS.md tables")
    ap.add_argument("--command", default="benches/runtime.sh", help="the command to name in the tables")
    args = ap.parse_args()

    tables = json.loads(args.tables.read_text())
    frames = frame_files(args.frames)
    env = dict(os.environ, ORT_DYLIB_PATH=args.ort_lib)
    conf, iou = 0.25, 0.45
    asmc_t, py_t, py_beyond, inf_t, tract_t, startup, tract_startup = [], [], [], [], [], [], []
    mismatches, tract_mismatch = [], []
    outputs = None
    for rnd in range(args.rounds):
        t, s, asmc_rec = asmc_run(args.asmc, "onnxruntime", args.tables, args.model, frames, env)
        asmc_t += t
        startup.append(s)
        t, b, py_rec = python_run(args.model, tables, frames, conf, iou)
        py_t += t
        py_beyond += b
        t, outputs = inference_alone(args.model, tables, frames)
        inf_t += t
        mismatches += same_answers(asmc_rec, py_rec, 1e-5)
        if args.tract_frames > 0:
            t, s, tract_rec = asmc_run(args.asmc, "tract", args.tables, args.model,
                                       frames[:args.tract_frames], env)
            tract_t += t
            tract_startup.append(s)
            tract_mismatch += same_answers(tract_rec, asmc_rec[:args.tract_frames], 1e-3)
        print(f"round {rnd + 1}/{args.rounds} done", file=sys.stderr)

    if args.check_frames:
        png = frame_files(args.check_frames)
        _, _, a = asmc_run(args.asmc, "onnxruntime", args.tables, args.model, png, env)
        _, _, b = python_run(args.model, tables, png, conf, iou)
        png_check = {"frames": len(png), "differ_on_frames": same_answers(a, b, 1e-6)}
    else:
        png_check = None

    geom = [rp.letterbox(rp.read_rgb(f), tables["input"]["width"], tables["input"]["height"])[1]
            for f in frames]
    post = {}
    for c in (0.25, 0.001) if args.stages else ():
        torch_t, numpy_t, torch_top = post_python(outputs, tables, geom, c, iou, max(args.post_repeat // 4, 1))
        ours = post_asmc(args.stages, args.tables, args.frames, outputs, c, iou, args.post_repeat)
        # ultralytics breaks score ties by its own order; counts and the top
        # detection must agree wherever its NMS keeps the same boxes.
        agree = sum(1 for a, (n, top) in zip(ours["per_frame"], torch_top)
                    if a["kept"] == n and (a["top"] is None) == (top is None)
                    and (top is None or (a["top"][0] == top[0] and abs(a["top"][1] - top[1]) < 1e-6)))
        post[c] = {"asmc_ms": ours["post_ms"], "torch_ms": pct(torch_t, 50) * 1e3,
                   "numpy_ms": pct(numpy_t, 50) * 1e3,
                   "kept_median": float(np.median([a["kept"] for a in ours["per_frame"]])),
                   "agree_frames": agree, "frames": len(frames),
                   "read_decode_ms": ours["read_decode_ms"], "letterbox_ms": ours["letterbox_ms"]}

    fig = {
        "frames": len(frames), "rounds": args.rounds, "frame_size": list(geom[0][4:6]),
        "asmc_ort": {"median_ms": pct(asmc_t, 50) * 1e3, "p99_ms": pct(asmc_t, 99) * 1e3,
                     "fps": 1.0 / float(np.mean(asmc_t)), "startup_s": min(startup)},
        "python_ort": {"median_ms": pct(py_t, 50) * 1e3, "p99_ms": pct(py_t, 99) * 1e3,
                       "fps": 1.0 / float(np.mean(py_t))},
        "inference": {"median_ms": pct(inf_t, 50) * 1e3, "p99_ms": pct(inf_t, 99) * 1e3},
        "answers_differ_on_frames": mismatches,
        "png_check": png_check,
        "post": post,
    }
    if tract_t:
        fig["asmc_tract"] = {"median_ms": pct(tract_t, 50) * 1e3, "p99_ms": pct(tract_t, 99) * 1e3,
                             "fps": 1.0 / float(np.mean(tract_t)), "startup_s": min(tract_startup),
                             "frames": args.tract_frames, "differs_from_ort_on_frames": tract_mismatch}
    a, p, i = fig["asmc_ort"]["median_ms"], fig["python_ort"]["median_ms"], fig["inference"]["median_ms"]
    fig["asmc_gap_minus_inference_ms"] = a - i
    fig["python_beyond_own_inference_ms"] = pct(py_beyond, 50) * 1e3
    if post:
        q = post[0.25]
        work = q["read_decode_ms"] + q["letterbox_ms"] + q["asmc_ms"]
        main = q["letterbox_ms"] + q["asmc_ms"]
        fig["asmc_work_beyond_inference_ms"] = work
        fig["asmc_work_share_of_python"] = work / p
        fig["asmc_main_thread_beyond_inference_ms"] = main
        fig["asmc_main_thread_share_of_python"] = main / p
    print(json.dumps(fig, indent=1))
    if args.json:
        args.json.write_text(json.dumps(fig, indent=1))
    if args.markdown:
        print(markdown(fig, f"`{args.command}`"))


def markdown(f, cmd):
    a, p, i = f["asmc_ort"], f["python_ort"], f["inference"]
    rows = [
        "| pipeline (one intra-op thread each) | per frame, median | p99 | frames/s | command |",
        "|---|---|---|---|---|",
        f"| `asmc run --backend onnxruntime` | {a['median_ms']:.1f} ms | {a['p99_ms']:.1f} ms | "
        f"{a['fps']:.2f} | {cmd} |",
        f"| Python: OpenCV decode, letterbox, onnxruntime, numpy decode + NMS, same tracker | "
        f"{p['median_ms']:.1f} ms | {p['p99_ms']:.1f} ms | {p['fps']:.2f} | {cmd} |",
        f"| ONNX Runtime inference alone (the model's own cost) | {i['median_ms']:.1f} ms | "
        f"{i['p99_ms']:.1f} ms | {1e3 / i['median_ms']:.2f} | {cmd} |",
    ]
    if "asmc_tract" in f:
        t = f["asmc_tract"]
        rows.append(f"| `asmc run --backend tract` (first {t['frames']} frames) | {t['median_ms']:.1f} ms | "
                    f"{t['p99_ms']:.1f} ms | {t['fps']:.2f} | {cmd} |")
    rows += [
        "",
        "| ratio | figure | command |",
        "|---|---|---|",
        f"| Python pipeline / `asmc run` (ONNX Runtime), median per frame | "
        f"{p['median_ms'] / a['median_ms']:.2f}x | {cmd} |",
        f"| `asmc run` per frame minus ONNX Runtime inference alone (each median, measured apart, so noisy) | "
        f"{f['asmc_gap_minus_inference_ms']:.1f} ms | {cmd} |",
        f"| the Python pipeline's time beyond its own inference call, median | "
        f"{f['python_beyond_own_inference_ms']:.1f} ms | {cmd} |",
    ]
    if "asmc_work_beyond_inference_ms" in f:
        rows += [
            f"| asmc's work beyond inference per frame (read + decode + letterbox + post, stage medians), "
            f"share of the Python pipeline's total (target <= 5%) | {f['asmc_work_beyond_inference_ms']:.1f} ms = "
            f"{100 * f['asmc_work_share_of_python']:.1f}% | {cmd} |",
            f"| the part of it on the inference thread (letterbox + post; `asmc run` decodes the next frame "
            f"meanwhile) | {f['asmc_main_thread_beyond_inference_ms']:.1f} ms = "
            f"{100 * f['asmc_main_thread_share_of_python']:.1f}% | {cmd} |",
        ]
    if f.get("png_check"):
        c = f["png_check"]
        rows.append(f"| PNG frames where they answer differently (score to 1e-6) | "
                    f"{len(c['differ_on_frames'])} of {c['frames']} | {cmd} |")
    if "asmc_tract" in f:
        rows.append(f"| tract / ONNX Runtime, median per frame | "
                    f"{f['asmc_tract']['median_ms'] / a['median_ms']:.2f}x | {cmd} |")
    rows += [
        f"| JPEG frames where asmc and the Python pipeline answer differently (top class, score to 1e-5, "
        f"state, event); their JPEG decoders differ in the last bit and the random model magnifies it | "
        f"{len(f['answers_differ_on_frames'])} of {f['frames'] * f['rounds']} | {cmd} |",
        "",
        "| post-processing of one raw `[1, 92, 5376]` output | asmc (decode + NMS + tracker) | "
        "ultralytics `non_max_suppression` + `scale_boxes` + tracker (torch, 1 thread) | numpy port | "
        "asmc speed-up over ultralytics | same boxes kept | command |",
        "|---|---|---|---|---|---|---|",
    ]
    for c, q in f["post"].items():
        rows.append(f"| conf {c} ({q['kept_median']:.0f} kept, median) | {1e3 * q['asmc_ms']:.1f} µs | "
                    f"{1e3 * q['torch_ms']:.0f} µs | {1e3 * q['numpy_ms']:.0f} µs | "
                    f"{q['torch_ms'] / q['asmc_ms']:.0f}x | {q['agree_frames']} of {q['frames']} frames | {cmd} |")
    if not f["post"]:
        return "\n".join(rows)
    q = next(iter(f["post"].values()))
    w, h = f["frame_size"]
    rows += [
        "",
        f"| asmc stage, {w}x{h} JPEG frame | per frame, median | command |",
        "|---|---|---|",
        f"| read + decode the file | {q['read_decode_ms']:.2f} ms | {cmd} |",
        f"| letterbox to 512x512 | {q['letterbox_ms']:.2f} ms | {cmd} |",
        f"| `asmc run` start-up to the first frame's line (ONNX Runtime) | {1e3 * a['startup_s']:.0f} ms | {cmd} |",
    ]
    return "\n".join(rows)


if __name__ == "__main__":
    main()
