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
        # S0 -> S1 -> S2; E0 (3) made in S0 (its return_to), meant to reach S1 (its then). A correct state's
        # predecessors are on the correct graph (S1's is S0, not E0 repaired into it); E0's is S0, where the
        # error was made, not S1; the start has none.
        self.assertEqual(t.predecessors(), [[], [0], [1], [0]])
        self.assertEqual(t.num_states, 4)
        self.assertEqual(t.names[3], "wrong")

    def test_an_error_state_follows_the_state_it_was_made_in(self):
        path = self.root / "runtime.json"
        raw = json.loads(path.read_text())
        # E1 (4): made in S1 (listed in S1's errors, return_to 1), meant to reach S2 (then 2).
        # E2 (5): one configuration reached by an error in S0 and in S1 (both list it); return_to names S0.
        # E3 (6): listed in no `errors`, only its return_to (S2) says where it was made.
        raw["classes"][1]["errors"] = [4, 5]
        raw["classes"][0]["errors"] = [3, 5]
        for index, return_to, then in ((4, 1, 2), (5, 0, 1), (6, 2, None)):
            raw["classes"].append(
                {**raw["classes"][3], "index": index, "state": f"E{index}", "return_to": return_to, "then": then}
            )
        path.write_text(json.dumps(raw))
        t = load_tables(path)
        self.assertEqual(t.predecessors(), [[], [0], [1], [0], [1], [0, 1], [2]])
        for c in t.classes:
            if c.kind == "error":
                self.assertIn(c.return_to, t.predecessors()[c.index])
                self.assertTrue(all(t.classes[p].kind == "correct" for p in t.predecessors()[c.index]))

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
