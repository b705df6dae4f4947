"""The real-image layout (`asmc-train --real`): names by state id or class index, the errors, the seeded share."""

import shutil
import tempfile
import unittest
from pathlib import Path

import asmc_train  # noqa: F401
from asmc_train import cli
from asmc_train.graph import load_tables
from asmc_train.real import (
    DEFAULT_FRACTION,
    RealDataError,
    choose,
    mix,
    nearest_states,
    read_split,
    real_count,
)

from .synthetic import write_build


def write_real(root: Path, names: str | None, labels: dict[str, str]) -> Path:
    """A real-image folder: data.yaml with `names` (None: no data.yaml) and one image per label text."""
    (root / "images" / "train").mkdir(parents=True)
    (root / "labels" / "train").mkdir(parents=True)
    if names is not None:
        (root / "data.yaml").write_text(f"names: {names}\n")
    for stem, text in labels.items():
        (root / "images" / "train" / f"{stem}.jpg").write_bytes(b"\xff\xd8 not decoded here")
        (root / "labels" / "train" / f"{stem}.txt").write_text(text)
    return root


class RealTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name)
        self.tables = load_tables(write_build(self.dir / "b", {"train": 1}) / "runtime.json")

    def tearDown(self):
        self.tmp.cleanup()

    def read(self, names, labels):
        real = self.dir / "real"
        if real.exists():
            shutil.rmtree(real)
        return read_split(write_real(real, names, labels), "train", self.tables)

    def test_names_by_state_id_map_to_the_build_s_classes(self):
        box = " 0.5 0.5 0.2 0.2\n"
        for names in ("[E0, S1]", "{0: E0, 1: S1}"):
            images = self.read(names, {"a": "0" + box + "0" + box, "b": "1" + box, "c": ""})
            self.assertEqual([(i.image.name, i.state) for i in images], [("a.jpg", 3), ("b.jpg", 1), ("c.jpg", -1)])
            self.assertEqual(images[0].labels, ("3 0.5 0.5 0.2 0.2", "3 0.5 0.5 0.2 0.2"))

    def test_without_names_the_numbers_are_class_indices(self):
        for names in (None, "null"):
            images = self.read(names, {"a": "2 0.5 0.5 0.2 0.2\n"})
            self.assertEqual((images[0].state, images[0].labels), (2, ("2 0.5 0.5 0.2 0.2",)))

    def test_an_unknown_state_lists_the_nearest(self):
        self.assertEqual(nearest_states("s2", self.tables), ["S2", "S0", "S1"])
        with self.assertRaises(RealDataError) as e:
            self.read("[S0, E1]", {"a": "0 0.5 0.5 0.2 0.2\n"})
        self.assertIn("class 1 names 'E1', which is no state of", str(e.exception))
        self.assertIn("nearest state ids: E0, S1, S0", str(e.exception))
        name = self.tables.classes[2].name
        with self.assertRaises(RealDataError) as e:
            self.read(f"[S0, {name!r}]", {"a": "0 0.5 0.5 0.2 0.2\n"})
        hint = f"class 1 names {name!r}, the name of state S2: `names` holds state ids; write S2"
        self.assertIn(hint, str(e.exception))
        (self.dir / "real" / "data.yaml").write_text("- S0\n- S1\n")
        with self.assertRaisesRegex(RealDataError, r"data\.yaml: not a mapping; write `names: \[STATE_ID, \.\.\.\]`"):
            read_split(self.dir / "real", "train", self.tables)

    def test_classes_out_of_range_and_bad_lines_name_file_and_line(self):
        for names, text, message in (
            (
                None,
                "0 0.5 0.5 0.2 0.2\n4 0.5 0.5 0.2 0.2\n",
                "a.txt:2: class 4 is out of range; known are class indices",
            ),
            ("[S1]", "1 0.5 0.5 0.2 0.2\n", "a.txt:1: class 1 is out of range; known are the classes data.yaml"),
            (None, "0 0.5 0.5 1.2 0.2\n", "a.txt:1: expected `class cx cy w h`"),
            (None, "x 0.5 0.5 0.2 0.2\n", "a.txt:1: expected `class cx cy w h`"),
            (None, "0 1 2 0.5 0.5 0.2 0.2\n", "a.txt:1: expected"),
            (None, "0 0.5 0.5 0.2 0.2\n1 0.5 0.5 0.2 0.2\n", "a.txt: boxes of 2 states ([0, 1])"),
        ):
            with self.subTest(text), self.assertRaises(RealDataError) as e:
                self.read(names, {"a": text})
            self.assertIn(message, str(e.exception))

    def test_a_missing_label_file_and_twin_stems_are_errors(self):
        real = write_real(self.dir / "real", None, {"a": ""})
        (real / "images" / "train" / "b.png").write_bytes(b"")
        with self.assertRaisesRegex(RealDataError, r"b\.txt: missing; every real image needs its label file"):
            read_split(real, "train", self.tables)
        (real / "images" / "train" / "b.png").rename(real / "images" / "train" / "a.png")
        with self.assertRaisesRegex(RealDataError, "images a have two files each"):
            read_split(real, "train", self.tables)

    def test_the_fraction_is_exact_and_the_draw_seeded(self):
        images = self.read(None, {f"r{k:02d}": "1 0.5 0.5 0.2 0.2\n" for k in range(30)})
        self.assertEqual([real_count(f, 100) for f in (0.02, 0.05, 0.025, 0.0)], [2, 5, 3, 0])
        for fraction, synthetic in ((0.05, 100), (0.02, 100), (0.3, 99), (0.0, 50)):
            picked = choose(images, fraction, synthetic, seed=1)
            self.assertEqual(len(picked), real_count(fraction, synthetic))
            self.assertEqual(len({p.image for p in picked}), len(picked), "without replacement")
            self.assertEqual(picked, choose(images, fraction, synthetic, seed=1))
        self.assertNotEqual(choose(images, 0.1, 100, seed=1), choose(images, 0.1, 100, seed=2))
        with self.assertRaises(RealDataError) as e:
            choose(images, 0.05, 1000, seed=1)
        self.assertIn("asks for 50 real training images, but there are 30", str(e.exception))
        self.assertIn("--real-fraction 0.0300 or less", str(e.exception))

    def test_mix_stages_the_mapped_labels_and_keeps_a_recorded_selection(self):
        real = write_real(self.dir / "real", "[S2]", {f"r{k}": "0 0.5 0.5 0.2 0.2\n" for k in range(10)})
        dest = self.dir / "run" / "real-train"
        staged, names = mix(real, 0.2, 20, 7, self.tables, [], dest)
        self.assertEqual(staged, dest / "images" / "train")
        self.assertEqual(sorted(p.name for p in staged.iterdir()), names)
        self.assertEqual(len(names), 4)
        for name in names:
            label = dest / "labels" / "train" / name.replace(".jpg", ".txt")
            self.assertEqual(label.read_text(), "2 0.5 0.5 0.2 0.2\n")
        resumed = ["r0.jpg", "r9.jpg"]  # a resumed run keeps what it recorded, whatever the draw would give
        self.assertEqual(mix(real, 0.2, 20, 7, self.tables, resumed, dest)[1], resumed)
        self.assertEqual(sorted(p.name for p in staged.iterdir()), resumed)
        with self.assertRaisesRegex(RealDataError, "real images that are gone: gone.jpg"):
            mix(real, 0.2, 20, 7, self.tables, ["gone.jpg"], dest)

    def test_the_cli_default_is_the_module_s(self):
        self.assertEqual(cli.REAL_FRACTION, DEFAULT_FRACTION)
        text = " ".join(cli.train_parser().format_help().split())
        self.assertIn(f"(default: {DEFAULT_FRACTION}, the paper's 5%)", text)


if __name__ == "__main__":
    unittest.main()
