"""The command line without its heavy dependencies: `--help` and usage errors import none, a missing one is one line."""

import json
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

from asmc_train import cli

SCRIPT = str(Path(sys.executable).with_name("asmc-train"))  # the installed console script
HEAVY = ("torch", "ultralytics", "onnx", "yaml")
INSTALL = "pip install -c train/constraints.txt -e train/"

# tools/run_without.py runs an entry point (`-m MODULE`, or a script's path) with the named modules refused
# by the import system, as if they were not installed.
RUN_WITHOUT = str(Path(__file__).resolve().parents[2] / "tools" / "run_without.py")


def run_without(refused, *entry_and_args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, RUN_WITHOUT, ",".join(refused), *entry_and_args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


class CliTest(unittest.TestCase):
    def test_help_imports_no_heavy_module(self):
        for entry in (["-m", "asmc_train"], [SCRIPT]):
            for args in (["--help"], ["export", "--help"]):
                r = run_without(HEAVY, *entry, *args)
                self.assertEqual(r.returncode, 0, f"{entry} {args}: {r.stderr}")
                self.assertRegex(" ".join(r.stdout.split()), r"Exit status: 0 .*, 3 \w")

    def test_usage_errors_import_no_heavy_module(self):
        for args, message in (
            (["--state-aware", "sum"], "invalid choice: 'sum'"),
            (["--set", "hsv_h"], "expected KEY=VALUE"),
        ):
            r = run_without(HEAVY, SCRIPT, *args)
            self.assertEqual(r.returncode, 2, r.stderr)
            self.assertIn(message, r.stderr)

    def test_missing_dependency_is_one_line_and_status_3(self):
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "run"
            for name in HEAVY:
                with self.subTest(name):
                    r = run_without([name], SCRIPT, "--build", d, "--out", str(out))
                    self.assertEqual(r.returncode, 3, r.stderr)
                    self.assertEqual(r.stderr, f"asmc-train: error: {name} is not installed ({INSTALL})\n")
                    self.assertFalse(out.exists(), "the check comes before any output")
            r = run_without(["onnx"], SCRIPT, "export", str(out / "weights" / "best.pt"))
            self.assertEqual(r.returncode, 3, r.stderr)
            self.assertEqual(r.stderr, f"asmc-train: error: onnx is not installed ({INSTALL})\n")

    def test_fusions_are_statevec_s(self):
        from asmc_train.statevec import FUSIONS

        self.assertEqual(cli.FUSIONS, FUSIONS)

    def test_previous_state_distribution_is_in_the_help(self):
        import dataclasses

        from asmc_train import data
        from asmc_train.trainer import TrainConfig

        defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
        self.assertEqual((cli.PREV_SELF, cli.PREV_NONE), (data.PREV_SELF, data.PREV_NONE))
        self.assertEqual((defaults["prev_self"], defaults["prev_none"]), (data.PREV_SELF, data.PREV_NONE))
        text = " ".join(cli.train_parser().format_help().split())
        for words in (
            f"probability P_SELF (--prev-self, default {data.PREV_SELF})",
            f"probability P_NONE (--prev-none, default {data.PREV_NONE:g})",
            "1 - P_SELF - P_NONE, split evenly over s's predecessors",
            "for an error state the correct state the error was made in",
            "probability --skip-prob",
        ):
            self.assertIn(words, text)
        a = cli.train_parser().parse_args(["--prev-self", "0.25", "--prev-none", "0.1"])
        self.assertEqual((a.prev_self, a.prev_none), (0.25, 0.1))
        self.assertEqual(cli.train_parser().parse_args(["--no-self-prev"]).prev_self, 0.0)
        with tempfile.TemporaryDirectory() as d:  # a run recorded before --prev-self: self_prev true or false
            for self_prev, prev_self in ((True, data.PREV_SELF), (False, 0.0)):
                TrainConfig(build="b", data="b/dataset", out=d).save()
                path = Path(d) / "asmc-train.json"
                recorded = json.loads(path.read_text())
                del recorded["prev_self"], recorded["prev_none"]
                path.write_text(json.dumps({**recorded, "self_prev": self_prev}))
                config = TrainConfig.load(Path(d))
                self.assertEqual((config.prev_self, config.prev_none), (prev_self, data.PREV_NONE))

    def test_bad_previous_state_probabilities_are_usage_errors(self):
        import contextlib
        import io

        with tempfile.TemporaryDirectory() as d:
            for args in (["--prev-self", "1.5"], ["--prev-self", "0.6", "--prev-none", "0.5"], ["--prev-none", "-1"]):
                with contextlib.redirect_stderr(io.StringIO()) as err:
                    self.assertEqual(cli.main(["--build", d, "--out", str(Path(d) / "run"), *args]), 2, args)
                self.assertIn("--prev-self and --prev-none must be between 0 and 1", err.getvalue())
                self.assertFalse((Path(d) / "run").exists())


if __name__ == "__main__":
    unittest.main()
