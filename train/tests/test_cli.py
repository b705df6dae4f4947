"""The command line without its heavy dependencies: `--help` and usage errors import none, a missing one is one line."""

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


if __name__ == "__main__":
    unittest.main()
