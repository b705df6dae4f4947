"""dataset.yaml against runtime.json, the val fallback, and the per-sample previous states."""

import shutil
import tempfile
import unittest
from pathlib import Path

import torch

import asmc_train  # noqa: F401
from asmc_train.data import DatasetError, StateDataset, load_data_dict
from asmc_train.graph import load_tables

from .synthetic import write_build


class DataTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = write_build(Path(self.tmp.name) / "b", {"train": 3, "test": 1})
        self.tables = load_tables(self.root / "runtime.json")

    def tearDown(self):
        self.tmp.cleanup()

    def load(self):
        return load_data_dict(self.root / "dataset.yaml", self.root / "dataset", self.tables)

    def test_empty_val_falls_back_to_train(self):
        data = self.load()
        self.assertEqual(data["val"], data["train"])
        self.assertIn("train split", data["val_note"])
        self.assertEqual(data["nc"], 4)
        self.assertEqual(data["names"][3], "wrong")
        self.assertTrue(data["test"].endswith("images/test"))

    def test_mismatches_are_explained(self):
        text = (self.root / "dataset.yaml").read_text()
        (self.root / "dataset.yaml").write_text(text.replace("nc: 4", "nc: 3").replace('  3: "wrong"\n', ""))
        with self.assertRaises(DatasetError) as e:
            self.load()
        self.assertIn("one build", str(e.exception))
        (self.root / "dataset.yaml").write_text(text)
        shutil.rmtree(self.root / "dataset" / "images" / "train")
        with self.assertRaises(DatasetError) as e:
            self.load()
        self.assertIn("render the build's jobs", str(e.exception))
        (self.root / "dataset.yaml").write_text("names: [a")
        with self.assertRaises(DatasetError) as e:
            self.load()
        self.assertIn("not valid YAML", str(e.exception))

    def test_samples_carry_state_and_a_predecessor(self):
        from ultralytics.cfg import get_cfg

        data = self.load()
        hyp = get_cfg(overrides={"mosaic": 0.0, "fliplr": 0.0, "imgsz": 64})
        preds = self.tables.predecessors()
        common = dict(
            imgsz=64, batch_size=4, hyp=hyp, stride=32, task="detect", data=data, predecessors=preds, num_states=4
        )
        train = StateDataset(img_path=data["train"], augment=True, pad=0.0, **common)
        for i in range(len(train)):
            item = train[i]
            state = int(item["state"])
            self.assertEqual(state, int(train.labels[i]["cls"].reshape(-1)[0]))
            prev = item["prev_state"]
            self.assertEqual(float(prev.sum()), 1.0)
            self.assertIn(int(prev.argmax()), preds[state])
        batch = StateDataset.collate_fn([train[0], train[1], train[2]])
        self.assertEqual(tuple(batch["prev_state"].shape), (3, 4))
        self.assertEqual(batch["state"].dtype, torch.long)
        evaluation = StateDataset(img_path=data["train"], augment=False, rect=True, pad=0.5, **common)
        first = [int(evaluation[i]["prev_state"].argmax()) for i in range(len(evaluation))]
        again = [int(evaluation[i]["prev_state"].argmax()) for i in range(len(evaluation))]
        self.assertEqual(first, again)  # validation sees the same previous states every epoch


if __name__ == "__main__":
    unittest.main()
