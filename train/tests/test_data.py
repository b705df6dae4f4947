"""dataset.yaml against runtime.json, the val fallback, and the per-sample previous states."""

import json
import random
import shutil
import tempfile
import unittest
from collections import Counter
from pathlib import Path

import torch

import asmc_train  # noqa: F401
from asmc_train.data import DatasetError, PrevStateSampler, StateDataset, fixed_uniform, load_data_dict
from asmc_train.graph import load_tables

from .synthetic import BUILD_ID, write_build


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

    def test_a_dataset_of_another_build_is_refused(self):
        self.assertEqual((self.load()["build_id"], self.load()["build_note"]), (BUILD_ID, None))
        stamp = self.root / "dataset" / "labels" / "asmc-build.json"
        stamp.write_text(json.dumps({"build_id": "0123456789abcdef"}))
        with self.assertRaises(DatasetError) as e:
            self.load()
        self.assertIn("rendered from build 0123456789ab", str(e.exception))
        self.assertIn(f"is of build {BUILD_ID[:12]}", str(e.exception))
        stamp.unlink()
        data = self.load()
        self.assertIn("cannot be checked", data["build_note"])
        text = (self.root / "dataset.yaml").read_text()
        (self.root / "dataset.yaml").write_text(text.replace(BUILD_ID, "feed" * 16))
        with self.assertRaises(DatasetError) as e:
            self.load()
        self.assertIn("of one build", str(e.exception))

    def datasets(self, **prev):
        from ultralytics.cfg import get_cfg

        data = self.load()
        hyp = get_cfg(overrides={"mosaic": 0.0, "fliplr": 0.0, "imgsz": 64})
        common = dict(
            imgsz=64,
            batch_size=4,
            hyp=hyp,
            stride=32,
            task="detect",
            data=data,
            predecessors=self.tables.predecessors(),
            num_states=4,
            **prev,
        )
        train = StateDataset(img_path=data["train"], augment=True, pad=0.0, **common)
        evaluation = StateDataset(img_path=data["train"], augment=False, rect=True, pad=0.5, **common)
        return train, evaluation

    def test_samples_carry_state_and_a_previous_state(self):
        train, evaluation = self.datasets()
        allowed = {0: {0}, 1: {1, 0}, 2: {2, 1}, 3: {3, 0}}  # self, or the predecessor (E0's: S0, where it was made)
        for i in range(len(train)):
            item = train[i]
            state = int(item["state"])
            self.assertEqual(state, int(train.labels[i]["cls"].reshape(-1)[0]))
            prev = item["prev_state"]
            self.assertEqual(float(prev.sum()), 1.0)
            self.assertIn(int(prev.argmax()), allowed[state])
        batch = StateDataset.collate_fn([train[0], train[1], train[2]])
        self.assertEqual(tuple(batch["prev_state"].shape), (3, 4))
        self.assertEqual(batch["state"].dtype, torch.long)

    def draw_counts(self, dataset, draws):
        """{state: Counter of previous states} over `draws` visits of every image."""
        counts = {}
        for _ in range(draws):
            for i in range(len(dataset)):
                state = dataset.image_state(i)
                counts.setdefault(state, Counter())[dataset.previous_state(i, state)] += 1
        return counts

    def assert_frequencies(self, counts, expected, tolerance=0.015):
        for state, want in expected.items():
            total = sum(counts[state].values())
            self.assertEqual(set(counts[state]), set(want), state)
            for prev, p in want.items():
                self.assertAlmostEqual(counts[state][prev] / total, p, delta=tolerance, msg=(state, prev))

    def test_training_draws_follow_the_documented_distribution(self):
        # 3 images per state x 2,500 visits: 7,500 draws per state, a standard error of at most 0.006.
        random.seed(1)
        train, _ = self.datasets()  # the defaults: self 0.5, none 0, the rest over the predecessors
        half = {1: {1: 0.5, 0: 0.5}, 2: {2: 0.5, 1: 0.5}, 3: {3: 0.5, 0: 0.5}}
        self.assert_frequencies(self.draw_counts(train, 2500), {0: {0: 1.0}, **half})  # the start: itself
        random.seed(2)
        train, _ = self.datasets(prev_self=0.2, prev_none=0.3)
        expected = {0: {0: 0.7, None: 0.3}}
        for state, pred in ((1, 0), (2, 1), (3, 0)):
            expected[state] = {state: 0.2, None: 0.3, pred: 0.5}
        self.assert_frequencies(self.draw_counts(train, 2500), expected)
        for item in (train[0], train[len(train) - 1]):
            self.assertIn(float(item["prev_state"].sum()), (0.0, 1.0))  # none is all zeros

    def test_sampler_splits_the_rest_evenly_over_several_predecessors(self):
        sampler = PrevStateSampler([[], [0, 2, 3], [0], [1]], p_self=0.4, p_none=0.1)
        want = {1: 0.4, None: 0.1, 0: 0.5 / 3, 2: 0.5 / 3, 3: 0.5 / 3}
        self.assertEqual(set(sampler.probabilities(1)), set(want))
        for prev, p in want.items():
            self.assertAlmostEqual(sampler.probabilities(1)[prev], p)
        rng = random.Random(0)
        got = Counter(sampler.choose(1, rng.random()) for _ in range(40000))
        for prev, p in want.items():
            self.assertAlmostEqual(got[prev] / 40000, p, delta=0.01, msg=prev)
        self.assertEqual(sampler.probabilities(0), {0: 0.9, None: 0.1})
        self.assertIsNone(sampler.choose(-1, 0.0))  # an image without a label has no state
        self.assertEqual(PrevStateSampler([[], [0]], p_self=1.0).probabilities(1), {1: 1.0})
        self.assertEqual(PrevStateSampler([[], [0]], p_self=0.0).probabilities(1), {0: 1.0})
        for bad in ((-0.1, 0.0), (0.7, 0.4), (1.5, 0.0)):
            with self.assertRaises(ValueError):
                PrevStateSampler([[]], *bad)

    def test_evaluation_is_fixed_and_follows_the_distribution(self):
        _, evaluation = self.datasets()
        random.seed(5)
        first = [evaluation[i]["prev_state"].tolist() for i in range(len(evaluation))]
        random.seed(6)  # the training draw's generator plays no part
        again = [evaluation[i]["prev_state"].tolist() for i in range(len(evaluation))]
        self.assertEqual(first, again)  # validation sees the same previous states every epoch
        self.assertEqual(self.draw_counts(evaluation, 1), self.draw_counts(evaluation, 1))
        # Over many file names the fixed draws have the training distribution.
        sampler = PrevStateSampler([[], [0]], p_self=0.5)
        got = Counter(sampler.choose(1, fixed_uniform(f"S1-test-{k:05d}.png")) for k in range(8000))
        self.assertAlmostEqual(got[1] / 8000, 0.5, delta=0.03)
        self.assertAlmostEqual(got[0] / 8000, 0.5, delta=0.03)


if __name__ == "__main__":
    unittest.main()
