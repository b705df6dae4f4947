#!/usr/bin/env python3
"""The size of a render jobs file (asmc-render-job/2) as asmc writes it, and
of the same jobs in the version-1 layout, where every image's line repeated
its state's scene.

    python3 benches/jobs_size.py BUILD/render/jobs.jsonl

The version-1 size is exact, not estimated, and no v1 file is written (at
800 parts it would be a terabyte). asmc 0.1.0 wrote an image's line as

    {"format":"asmc-render-job/1","job":J,"state":S,"class":C,"split":X,"seed":N,FIELDS}

where FIELDS are the scene's fields after its state and class, which a v2
scene line holds as `{"scene":{"state":S,"class":C,FIELDS}}`. So a v1 line's
length follows from the lengths of the image's v2 line and its scene's;
lines are measured as bytes, never parsed, one at a time.
"""

import re
import sys

FORMAT_FIELD = len(b'"format":"asmc-render-job/1",')
SCENE_HEAD = re.compile(rb'\{"scene":\{"state":"(?:[^"\\]|\\.)*","class":(\d+),')


def main(path: str) -> None:
    total = scenes = images = v1 = 0
    fields = class_field = 0
    with open(path, "rb") as f:
        total += len(f.readline())  # the header
        for line in f:
            total += len(line)
            head = SCENE_HEAD.match(line)
            if head:
                scenes += 1
                # The scene line less its head and its closing `}}\n`.
                fields = len(line) - head.end() - 3
                class_field = len(b',"class":') + len(head.group(1))
                continue
            images += 1
            # `{`, the format, the image's fields (its line less `{` and `}\n`)
            # with the class, `,`, the scene's fields, `}\n`.
            v1 += 1 + FORMAT_FIELD + (len(line) - 3) + class_field + 1 + fields + 2
    print(f"{path}: {total:,} bytes, {scenes:,} scenes, {images:,} images; as asmc-render-job/1: {v1:,} bytes")


if __name__ == "__main__":
    main(sys.argv[1])
