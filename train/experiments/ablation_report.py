"""Tables of a seeded ablation: mean ± sample std (min–max) over seeds, per variant.

Usage:
  python ablation_report.py maps   OUT "VARIANTS" "SEEDS"   # OUT/VARIANT/seedS/eval-{single,multi}.json
  python ablation_report.py events OUT "VARIANTS" "SEEDS" [NAME]  # OUT/VARIANT/seedS/NAME [events.json]
  python ablation_report.py value  FILE KEY                 # one number of a JSON file, rounded (for the logs)

`maps` reads what `asmc eval --model --prev-state all --format json` wrote (a state-aware model: one report
per previous-state protocol under `protocols`; a plain model: one report, in the `self` column, the others
saying "same (no input)"). `events` reads `asmc eval --sequences --format json`
(asmc-sequence-eval/1). Both print Markdown on stdout. Only the standard library is used.
"""

import json
import statistics
import sys
from pathlib import Path

PROTOCOLS = ("self", "predecessor", "none")
DECODINGS = (("single", "single-label"), ("multi", "multi-label"))


def cell(values: list[float], digits: int = 3) -> str:
    """`mean ± sample std (min–max)` of the seeds' values; `n/a` if none, the value alone if one."""
    if not values:
        return "n/a"
    mean = statistics.fmean(values)
    if len(values) == 1:
        return f"{mean:.{digits}f} (1 seed)"
    std = statistics.stdev(values)
    return f"{mean:.{digits}f} ± {std:.{digits}f} ({min(values):.{digits}f}–{max(values):.{digits}f})"


def protocol_maps(report: dict) -> dict[str, tuple[float, float]]:
    """Protocol -> (mAP50, mAP50-95) of one `asmc eval --model` JSON report."""
    if "protocols" in report:
        return {p["prev_state"]: (p["map50"], p["map50_95"]) for p in report["protocols"]}
    both = (report["map50"], report["map50_95"])
    return dict.fromkeys(PROTOCOLS, both)


def runs(out: Path, variants: list[str], seeds: list[str], name: str):
    """(variant, seed, parsed JSON) of every run that has the file `name`."""
    for variant in variants:
        for seed in seeds:
            path = out / variant / f"seed{seed}" / name
            if path.is_file():
                yield variant, seed, json.loads(path.read_text(encoding="utf-8"))


def maps(out: Path, variants: list[str], seeds: list[str]) -> str:
    lines = []
    for metric, index in (("mAP50-95", 1), ("mAP50", 0)):
        lines += [
            f"**{metric}** (COCO convention), mean ± sample std (min–max) over the seeds",
            "",
            "| variant | decoding | seeds | prev = self | prev = predecessor | prev = none |",
            "|---|---|---|---|---|---|",
        ]
        for variant in variants:
            for short, long in DECODINGS:
                reports = [r for _, _, r in runs(out, [variant], seeds, f"eval-{short}.json")]
                got = [protocol_maps(r) for r in reports]
                cols = [cell([g[p][index] for g in got if p in g]) for p in PROTOCOLS]
                if reports and not any("protocols" in r for r in reports):
                    cols[1:] = ["same (no input)"] * (len(PROTOCOLS) - 1)
                lines.append(f"| {variant} | {long} | {len(got)} | " + " | ".join(cols) + " |")
        lines.append("")
    lines += [
        "Per seed, mAP50-95 single-label / multi-label with prev = self, and training wall time:",
        "",
        "| variant | " + " | ".join(f"seed {s}" for s in seeds) + " |",
        "|---|" + "---|" * len(seeds),
    ]
    for variant in variants:
        row = []
        for seed in seeds:
            run = out / variant / f"seed{seed}"
            try:
                single = protocol_maps(json.loads((run / "eval-single.json").read_text(encoding="utf-8")))
                multi = protocol_maps(json.loads((run / "eval-multi.json").read_text(encoding="utf-8")))
                secs = json.loads((run / "summary.json").read_text(encoding="utf-8"))["seconds"]
                row.append(f"{single['self'][1]:.3f} / {multi['self'][1]:.3f}, {secs:.0f} s")
            except (OSError, KeyError, ValueError):
                row.append("missing")
        lines.append(f"| {variant} | " + " | ".join(row) + " |")
    lines.append("")
    return "\n".join(lines)


def events(out: Path, variants: list[str], seeds: list[str], name: str = "events.json") -> str:
    """Per window, per variant: the events of `asmc eval --sequences`, over the seeds.

    A frames-to-event cell averages the seeds that detected an error (the others have none: null); other
    events are those that answer nothing (progress or a repair to the wrong state, skip, back, unknown).
    """
    got = list(runs(out, variants, seeds, name))
    if not got:
        return f"No {name} found.\n"
    first = got[0][2]
    lines = [
        f"{first.get('sequences', '?')} sequences, {first.get('frames', '?')} frames; "
        "each cell mean ± sample std (min–max) over the seeds.",
        "",
    ]
    windows = [w["window"] for w in first["windows"]]
    fields = (
        ("errors detected", lambda w: w["errors"]["detected"], 1),
        ("errors missed", lambda w: w["errors"]["missed"], 1),
        ("right error state", lambda w: w["errors"]["right_state"], 1),
        ("frames to event, median", lambda w: w["errors"]["frames_to_event"]["median"], 1),
        ("frames to event, p90", lambda w: w["errors"]["frames_to_event"]["p90"], 1),
        ("false errors / 1,000 frames", lambda w: w["false_errors_per_1000_frames"], 2),
        ("progress correct", lambda w: w["progress"]["correct"], 1),
        ("repairs detected", lambda w: w["repairs"]["detected"], 1),
        ("other events", lambda w: w.get("other_events"), 1),
    )
    for window in windows:
        per = [(v, next(w for w in r["windows"] if w["window"] == window)) for v, _, r in got]
        w0 = per[0][1]
        lines += [
            f"**window {window}** (min agreement {w0.get('min_agreement', '?')}; errors made "
            f"{w0['errors']['made']}, progress events expected {w0['progress']['expected']}, repairs expected "
            f"{w0['repairs']['expected']})",
            "",
            "| variant | seeds | " + " | ".join(name for name, _, _ in fields) + " |",
            "|---|---|" + "---|" * len(fields),
        ]
        for variant in variants:
            mine = [w for v, w in per if v == variant]
            cols = []
            for _, get, digits in fields:
                values = [float(x) for x in (get(w) for w in mine) if x is not None]
                text = cell(values, digits)
                if values and len(values) < len(mine):
                    text += f" [{len(values)} of {len(mine)} seeds]"
                cols.append(text)
            lines.append(f"| {variant} | {len(mine)} | " + " | ".join(cols) + " |")
        lines.append("")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if len(argv) == 3 and argv[0] == "value":
        value = json.loads(Path(argv[1]).read_text(encoding="utf-8"))
        for key in argv[2].split("."):
            value = value[key]
        print(round(value))
        return 0
    if not (len(argv) == 4 and argv[0] == "maps" or len(argv) in (4, 5) and argv[0] == "events"):
        print(__doc__, file=sys.stderr)
        return 2
    out, variants, seeds = Path(argv[1]), argv[2].split(), argv[3].split()
    print(maps(out, variants, seeds) if argv[0] == "maps" else events(out, variants, seeds, *argv[4:]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
