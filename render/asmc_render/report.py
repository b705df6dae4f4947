"""The render report (docs/formats.md#the-render-report): totals kept as the images finish, the entries in files.

A report has an entry per image (a drawer image's is 3.6 KB of JSON, most of it the parts' poses), so a
run that held them in memory would grow with the number of images. The totals are kept as numbers here
and each entry is appended to a spool file as it comes; the report file is written from the totals and
the spools, streamed, at most once a second and at most `REPORT_SHARE` of the time.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import IO, Iterator

REPORT_FORMAT = "asmc-render-report/2"
# Where an image's time goes (each report entry's `timing`, summed in the report's `timing.stages_s`).
TIMING_KEYS = ("setup_s", "load_s", "build_s", "sync_s", "sample_s", "exr_write_s", "exr_read_s", "write_s")

# The report is rewritten at most this often (and at the end): a killed shard still says how far it got, and
# a resumed one skipping thousands of done jobs does not rewrite it thousands of times.
REPORT_EVERY_S = 1.0
# ... and at most this share of the time: its size grows with the images, so rewriting it every second would
# make a run of 100,000 images spend its time on the report.
REPORT_SHARE = 0.02


class Spool:
    """Entries in a file, one JSON line each, in the order added; a sequence for `len` and `for`."""

    def __init__(self, path: Path):
        self.path = path
        self._file = open(path, "w", encoding="utf-8")  # noqa: SIM115 - closed by Tally.close
        self._n = 0

    def append(self, entry: dict) -> None:
        self._file.write(json.dumps(entry, sort_keys=True) + "\n")
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def _lines(self) -> Iterator[str]:
        self._file.flush()
        with open(self.path, encoding="utf-8") as f:
            for line in f:
                yield line.rstrip("\n")

    def __iter__(self) -> Iterator[dict]:
        return (json.loads(line) for line in self._lines())

    def write_array(self, out: IO[str]) -> None:
        """The entries as a JSON array, an entry a line."""
        out.write("[")
        for i, line in enumerate(self._lines()):
            out.write(("," if i else "") + "\n    " + line)
        out.write("\n  ]" if self._n else "]")

    def close(self) -> None:
        self._file.close()


class Tally:
    """The report of the entries added so far: totals in memory, entries in `spool_dir`."""

    def __init__(self, spool_dir: Path):
        self.rendered = Spool(spool_dir / "rendered.jsonl")
        self.dropped = Spool(spool_dir / "dropped.jsonl")
        self.resumed = 0
        self.splits: dict[str, dict] = {}
        self.reasons: dict[str, int] = {}
        self.kept_by_state: dict[str, int] = {}
        self.dropped_by_state: dict[str, dict[str, int]] = {}
        self.renders = self.screened_out = 0
        self.seconds = self.render_s = self.prescreen_s = 0.0
        self.stages = dict.fromkeys(TIMING_KEYS, 0.0)
        self.timed = 0
        self.timed_seconds = 0.0

    def __enter__(self) -> Tally:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.rendered.close()
        self.dropped.close()

    def __len__(self) -> int:
        return len(self.rendered) + len(self.dropped)

    def add(self, entry: dict, resumed: bool) -> None:
        entry = dict(entry)
        kept = entry.pop("kept")
        split = self.splits.setdefault(entry["split"], {"rendered": 0, "dropped": 0, "per_class": {}})
        if kept:
            split["rendered"] += 1
            cls = str(entry["class"])
            split["per_class"][cls] = split["per_class"].get(cls, 0) + 1
            self.kept_by_state[entry["state"]] = self.kept_by_state.get(entry["state"], 0) + 1
            self.rendered.append(entry)
        else:
            split["dropped"] += 1
            reason = entry["reason"]
            self.reasons[reason] = self.reasons.get(reason, 0) + 1
            by_reason = self.dropped_by_state.setdefault(entry["state"], {})
            by_reason[reason] = by_reason.get(reason, 0) + 1
            self.dropped.append(entry)
        self.resumed += resumed
        draws = entry.get("draws", {})
        self.renders += draws.get("rendered", 1)
        self.screened_out += draws.get("screened_out", 0)
        self.seconds += entry["seconds"]
        self.render_s += entry["render_s"]
        self.prescreen_s += entry.get("prescreen_s", 0.0)
        if "timing" in entry:  # a record from before issue 18 has no split of its time
            self.timed += 1
            self.timed_seconds += entry["seconds"]
            for key in TIMING_KEYS:
                self.stages[key] += entry["timing"][key]

    def short_states(self) -> dict:
        """The states that got fewer images than they asked for: by how many, and why."""
        short = {}
        for state, reasons in sorted(self.dropped_by_state.items()):
            kept = self.kept_by_state.get(state, 0)
            wanted = kept + sum(reasons.values())
            short[state] = {"wanted": wanted, "kept": kept, "reasons": dict(reasons), "short": wanted - kept}
        return short

    def report(self, head: dict, total_s: float, planned: int) -> dict:
        """The report: `head` (what ran, with which options) and the totals; its `rendered` and `dropped`
        are the spools, which `write_report` streams into the file."""
        done, kept = len(self), len(self.rendered)
        renders_dropped = self.renders - kept
        stages = {key: round(v, 3) for key, v in self.stages.items()}
        return {
            "format": REPORT_FORMAT,
            **head,
            "jobs_planned": planned,
            "jobs_done": done,
            "jobs_resumed": self.resumed,
            "rendered": self.rendered,
            "dropped": self.dropped,
            "drop_reasons": dict(self.reasons),
            "splits": {k: {**v, "per_class": dict(v["per_class"])} for k, v in self.splits.items()},
            "short_states": self.short_states(),
            "draws_screened_out": self.screened_out,
            "renders": self.renders,
            "renders_dropped": renders_dropped,
            "renders_dropped_share": round(renders_dropped / self.renders, 4) if self.renders else 0.0,
            "timing": {
                "total_s": round(total_s, 3),
                "mean_job_s": round(self.seconds / done, 3) if done else 0.0,
                "mean_render_s": round(self.render_s / done, 3) if done else 0.0,
                "prescreen_s": round(self.prescreen_s, 3),
                "render_s_per_kept": round(self.render_s / kept, 3) if kept else None,
                "stages_s": stages,
                "timed_jobs": self.timed,
                "outside_sampling_share": (
                    round(1 - stages["sample_s"] / self.timed_seconds, 4) if self.timed_seconds else None
                ),
            },
        }


def write_report(path: Path, report: dict) -> None:
    """`report` as JSON (keys sorted, indented), its spools streamed in; written under a temporary name and
    renamed, so a reader sees the old report or the new one."""
    spools = {key: value for key, value in report.items() if isinstance(value, Spool)}
    marks = {key: f"@spool:{key}@" for key in spools}
    text = json.dumps({**report, **marks}, indent=2, sort_keys=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w", encoding="utf-8") as out:
        for key in sorted(spools, key=lambda k: text.index(json.dumps(marks[k]))):
            before, text = text.split(json.dumps(marks[key]), 1)
            out.write(before)
            spools[key].write_array(out)
        out.write(text + "\n")
    os.replace(tmp, path)


class ReportWriter:
    """Rewrites the report now and then while a run goes on, `REPORT_EVERY_S` apart or more."""

    def __init__(self, path: Path):
        self.path = path
        self.last = time.monotonic()
        self.gap = REPORT_EVERY_S

    def maybe(self, report) -> None:
        """Writes `report()` if it is time to."""
        if time.monotonic() - self.last >= self.gap:
            self.write(report())

    def write(self, report: dict) -> None:
        t = time.monotonic()
        write_report(self.path, report)
        self.last = time.monotonic()
        self.gap = max(REPORT_EVERY_S, (self.last - t) / REPORT_SHARE)
