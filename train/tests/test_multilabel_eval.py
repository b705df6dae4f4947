"""`asmc eval --multi-label` against ultralytics' own code on the same raw outputs.

tests/fixtures/multilabel holds a lookup model with fixed raw outputs per image and reference.json, written by
tools/multilabel_reference.py. Here the pinned ultralytics recomputes the reference from the committed fixture
(its `non_max_suppression(multi_label=True)`, DetectionValidator.match_predictions and ap_per_class), and
`asmc eval --model --multi-label` (ASMC_BINARY, which tools/ci_train.sh sets) must give the same mAP within 1e-4.
"""

import json
import os
import subprocess
import sys
import unittest
from pathlib import Path

import asmc_train  # noqa: F401  (sets the offline environment before ultralytics loads)

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "tests/fixtures/multilabel"
sys.path.insert(0, str(ROOT / "tools"))
import multilabel_reference as ref  # noqa: E402


def fixture_data():
    """The raw outputs the model holds and the labels, as the script made them."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load(FIXTURE / "model.onnx")
    table = next(numpy_helper.to_array(t) for t in model.graph.initializer if t.name == "table")
    labels = []
    for i in range(table.shape[0]):
        rows = [line.split() for line in (FIXTURE / "labels" / f"{ref.stem(i)}.txt").read_text().splitlines()]
        labels.append([(int(r[0]), [float(v) * ref.SIZE for v in r[1:]]) for r in rows])
    return table, labels


def worst(got, want):
    diffs = [abs(got[k] - want[k]) for k in ("map50", "map50_95")]
    for g, w in zip(got["per_class"], want["per_class"], strict=True):
        assert g["class"] == w["class"], (g, w)
        diffs += [abs(g[k] - w[k]) for k in ("ap50", "ap50_95")]
    return max(diffs)


class MultiLabelEvalTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.committed = json.loads((FIXTURE / "reference.json").read_text())
        table, labels = fixture_data()
        cls.live = {
            "multi_label": ref.ultralytics_reference(table, labels, True),
            "single_label": ref.ultralytics_reference(table, labels, False),
        }

    def test_the_committed_reference_is_ultralytics_on_the_fixture(self):
        for run in ("multi_label", "single_label"):
            for validator in ("ultralytics_validator", "yolov9_validator"):
                self.assertLess(
                    worst(self.live[run][validator], self.committed[run][validator]),
                    1e-12,
                    f"{run} {validator}: regenerate with tools/multilabel_reference.py",
                )
        ml = self.live["multi_label"]
        self.assertLess(worst(ml["ultralytics_validator"], ml["yolov9_validator"]), 1e-12)

    def test_asmc_multi_label_equals_the_ultralytics_validator(self):
        binary = os.environ.get("ASMC_BINARY")
        if not binary:
            if os.environ.get("CI"):
                self.fail("ASMC_BINARY is not set (tools/ci_train.sh sets it to the asmc under test)")
            self.skipTest("ASMC_BINARY is not set")
        for flag, run, validator in (
            ("--multi-label", "multi_label", "ultralytics_validator"),
            (None, "single_label", "yolov9_validator"),
        ):
            cmd = [
                binary,
                "eval",
                "--format",
                "json",
                "--convention",
                "yolo",
                "--conf",
                str(ref.CONF),
                "--iou",
                str(ref.IOU),
                "--model",
                str(FIXTURE / "model.onnx"),
                "--tables",
                str(FIXTURE / "runtime.json"),
                "--images",
                str(FIXTURE / "images"),
                "--labels",
                str(FIXTURE / "labels"),
            ] + ([flag] if flag else [])
            got = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
            self.assertEqual(got["decoding"], "multi-label" if flag else "single-label")
            diff = worst(got, self.live[run][validator])
            self.assertLessEqual(diff, 1e-4, f"{run}: asmc is {diff:.2e} from ultralytics")


if __name__ == "__main__":
    unittest.main()
