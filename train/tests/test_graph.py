"""Predecessors from runtime.json, and the tables' checks."""

import json
import tempfile
import unittest
from pathlib import Path

import asmc_train  # noqa: F401
from asmc_train.graph import TablesError, load_tables, tables_for_model

from .synthetic import write_build


class GraphTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.root = write_build(Path(self.tmp.name) / "b", {})

    def tearDown(self):
        self.tmp.cleanup()

    def test_predecessors(self):
        t = load_tables(self.root / "runtime.json")
        # S0 -> S1 -> S2; E0 (3) made from S0, returns to S0, goes on to S1.
        self.assertEqual(t.predecessors(include_self=False), [[3], [0, 3], [1], [0]])
        self.assertEqual(t.predecessors(), [[0, 3], [0, 1, 3], [1, 2], [0, 3]])
        self.assertEqual(t.num_states, 4)
        self.assertEqual(t.names[3], "wrong")

    def test_tables_for_model_changes_only_the_input(self):
        t = load_tables(self.root / "runtime.json")
        raw = tables_for_model(t, 128)
        self.assertEqual(raw["input"], {"width": 128, "height": 128})
        self.assertEqual(
            {k: v for k, v in raw.items() if k != "input"}, {k: v for k, v in t.raw.items() if k != "input"}
        )

    def test_bad_tables_are_explained(self):
        path = self.root / "runtime.json"
        raw = json.loads(path.read_text())
        for change, words in (
            (lambda r: r.update(format="asmc-graph/1"), "expected asmc-runtime/1"),
            (lambda r: r["classes"][0].update(next=[9]), "class indices below 4"),
            (lambda r: r["classes"][3].update(return_to="S0"), "class index below 4"),
            (lambda r: r["classes"][1].update(index=5), "index 1"),
            (lambda r: r.update(prev_state_encoding="embedding"), "not supported"),
        ):
            bad = json.loads(json.dumps(raw))
            change(bad)
            path.write_text(json.dumps(bad))
            with self.assertRaises(TablesError) as e:
                load_tables(path)
            self.assertIn(words, str(e.exception))
        path.write_text("{")
        with self.assertRaises(TablesError):
            load_tables(path)
        with self.assertRaises(TablesError) as e:
            load_tables(self.root / "missing.json")
        self.assertIn("asmc build", str(e.exception))


if __name__ == "__main__":
    unittest.main()
