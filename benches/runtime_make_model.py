#!/usr/bin/env python3
"""Builds a YOLOv8n-sized detector with random weights and exports it to ONNX,
for the runtime benchmarks. Nothing is downloaded: the architecture comes from
ultralytics' bundled `yolov8n.yaml`, the weights from a seeded initialisation.

  /work/scratch/ultra/venv/bin/python benches/runtime_make_model.py \
      --tables runtime.json --imgsz 512 --frames FRAMES_DIR --out model.onnx

Freshly initialised, the network's activations fade layer by layer and its
output is the head's bias alone, the same for every image: no anchor passes a
confidence threshold and post-processing would have nothing to do. So the
BatchNorm statistics are estimated on the benchmark frames (a forward pass in
training mode, no gradient step) and the class logits are raised by
`--cls-shift`; with the default 6 a 512x512 frame yields a few dozen
candidates above 0.25, and the output depends on the image as a trained
model's does. Inference cost is unchanged by either.

Run it with no network (benches/runtime.sh wraps it in `unshare -n`); the
environment below also stops ultralytics from checking for updates, syncing
settings or auto-installing packages.
"""

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

# Must be set before ultralytics is imported: it reads them at import time.
os.environ["YOLO_OFFLINE"] = "1"
os.environ["YOLO_AUTOINSTALL"] = "False"
os.environ["YOLO_VERBOSE"] = "False"
os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="asmc-bench-yolo-"))


def letterbox(path, size):
    import cv2
    import numpy as np

    img = cv2.imread(str(path))[:, :, ::-1]
    h, w = img.shape[:2]
    r = min(size / h, size / w)
    nw, nh = round(w * r), round(h * r)
    out = np.full((size, size, 3), 114, np.uint8)
    top, left = (size - nh) // 2, (size - nw) // 2
    out[top:top + nh, left:left + nw] = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_LINEAR)
    return out.transpose(2, 0, 1).astype(np.float32) / 255.0


def calibrate(model, frames, size, cls_shift):
    import numpy as np
    import torch

    files = sorted(p for p in frames.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png"))[:16]
    if not files:
        raise SystemExit(f"no frames in {frames}")
    batch = torch.from_numpy(np.stack([letterbox(f, size) for f in files]))
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None  # a plain average over the calibration pass
    model.train()
    with torch.no_grad():
        model(batch)
        for branch in model.model[-1].cv3:
            branch[-1].bias += cls_shift
    model.eval()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tables", type=Path, required=True, help="runtime.json; its class count sets nc")
    ap.add_argument("--imgsz", type=int, default=512)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=Path, required=True, help="frames to estimate BatchNorm statistics on")
    ap.add_argument("--cls-shift", type=float, default=6.0, help="added to every class logit")
    args = ap.parse_args()

    import torch
    import yaml
    from ultralytics import YOLO
    from ultralytics.nn.tasks import yaml_model_load
    from ultralytics.utils import SETTINGS

    SETTINGS.update({"sync": False})
    nc = len(json.loads(args.tables.read_text())["classes"])
    torch.manual_seed(args.seed)
    cfg = yaml_model_load("yolov8n.yaml")  # the copy inside the ultralytics package
    cfg["nc"] = nc
    # The file name keeps "yolov8n" so that ultralytics picks the n scale.
    cfg_path = Path(tempfile.mkdtemp(prefix="asmc-bench-cfg-")) / "yolov8n.yaml"
    cfg_path.write_text(yaml.safe_dump({k: v for k, v in cfg.items() if k != "yaml_file"}))
    yolo = YOLO(str(cfg_path))
    calibrate(yolo.model, args.frames, args.imgsz, args.cls_shift)
    params = sum(p.numel() for p in yolo.model.parameters())
    exported = yolo.export(format="onnx", imgsz=args.imgsz, opset=17, simplify=True,
                           dynamic=False, half=False, device="cpu")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    os.replace(exported, args.out)
    print(json.dumps({"model": str(args.out), "nc": nc, "imgsz": args.imgsz, "parameters": params}))


if __name__ == "__main__":
    sys.exit(main())
