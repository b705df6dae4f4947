#!/usr/bin/env python3
"""The size of a render jobs file (asmc-render-job/2) and of the same jobs in
the version-1 layout, where every image's line repeated its state's scene.

    python3 benches/jobs_size.py BUILD/render/jobs.jsonl

The version-1 size is exact, not estimated: each image's v1 line is
rebuilt from its record and its scene as asmc 0.1.0 wrote it (the head
`format, job, state, class, split, seed`, then the scene's fields), and its
bytes are counted; only the count is kept, so a 1 GB v1 file is not
written. Reads the file once, one scene at a time.
"""

import json
import sys


def compact(value) -> bytes:
    """As asmc writes JSON: no spaces, UTF-8 (Python's floats print as Rust's do, shortest round trip)."""
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False).encode("utf-8")


def v1_line_bytes(record: dict, scene: dict, scene_tail: int) -> int:
    head = {
        "format": "asmc-render-job/1",
        "job": record["job"],
        "state": record["state"],
        "class": scene["class"],
        "split": record["split"],
        "seed": record["seed"],
    }
    # The head left open, a comma, the scene's fields without `{` (they
    # close the line's object), the newline.
    return len(compact(head)) - 1 + 1 + scene_tail + 1


def main(path: str) -> None:
    total = scenes = images = v1 = 0
    scene, tail = None, 0
    with open(path, "rb") as f:
        for raw in f:
            total += len(raw)
            line = json.loads(raw)
            if "format" in line:
                continue
            if "scene" in line:
                scenes += 1
                scene = line["scene"]
                # The scene line less `{"scene":{"state":…,"class":…,` and its last `}`:
                # the fields that follow the head in a v1 line, with the closing brace.
                rest = {k: v for k, v in scene.items() if k not in ("state", "class")}
                tail = len(compact(rest)) - 1
                continue
            images += 1
            v1 += v1_line_bytes(line, scene, tail)
    print(f"{path}: {total:,} bytes, {scenes:,} scenes, {images:,} images; as asmc-render-job/1: {v1:,} bytes")


if __name__ == "__main__":
    main(sys.argv[1])
