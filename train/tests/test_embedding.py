"""`--embedding`: the SupCon projection as a second ONNX output, the per-class statistics in the metadata."""

import contextlib
import io
import json
import random
import tempfile
import unittest
from pathlib import Path

import cv2
import numpy as np
import torch
from ultralytics.data.augment import LetterBox

from asmc_train import cli
from asmc_train.data import DatasetError
from asmc_train.embedding import (
    EMBEDDING_KEY,
    Calibration,
    labelled_images,
    letterbox,
    summary_line,
    threshold_for,
)
from asmc_train.export import BUILD_ID_KEY, export_onnx
from asmc_train.graph import load_tables
from asmc_train.model import StateDetectionModel
from asmc_train.trainer import TrainConfig

from .synthetic import BUILD_ID, CLASSES, write_build
from .test_training import onnxruntime_or_skip

IMGSZ = 64


def _model(supcon: bool, state_aware: bool = True) -> StateDetectionModel:
    """An untrained model. Its layer-15 features are tiny (~1e-6) before any training, so the projection's
    bias alone would set the embedding (every image at cosine 1 from every other): without it, the
    embeddings of the images differ by what the features do and the statistics have something to show."""
    torch.manual_seed(0)
    model = StateDetectionModel(
        "yolov8n.yaml",
        nc=4,
        verbose=False,
        num_states=4,
        fusion="mlp" if state_aware else None,
        supcon_weight=0.01 if supcon else 0.0,
    ).eval()
    if supcon:
        with torch.no_grad():
            model.supcon_head.linear.bias.zero_()
    return model


def _checkpoint(path: Path, model: StateDetectionModel) -> Path:
    """A checkpoint as ultralytics saves one (the model under `model`), without a training run."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"model": model, "train_args": {}}, path)
    return path


class ThresholdTest(unittest.TestCase):
    def test_cli_default_is_the_module_s(self):
        from asmc_train.embedding import DEFAULT_FALSE_ALARM

        self.assertEqual(cli.DEFAULT_FALSE_ALARM, DEFAULT_FALSE_ALARM)
        self.assertEqual(TrainConfig(build="b", data="d").unmodelled_false_alarm, DEFAULT_FALSE_ALARM)

    def test_the_documented_rule(self):
        distances = [i / 100 for i in range(1, 21)]
        random.Random(0).shuffle(distances)
        self.assertEqual(threshold_for(distances, 0.05), 0.19)  # 19th smallest: one of 20 (5 %) above
        self.assertEqual(threshold_for(distances, 0.1), 0.18)
        self.assertEqual(threshold_for(distances, 0.0), 0.20)  # none above: the largest
        self.assertEqual(threshold_for(distances[:10], 0.05), max(distances[:10]))  # 5 % of 10 rounds to 0
        self.assertEqual(threshold_for([0.3, 0.1, 0.4, 0.2], 0.25), 0.3)
        self.assertEqual(threshold_for([0.5], 0.99), 0.5)

    def test_bad_inputs(self):
        with self.assertRaisesRegex(ValueError, "no distances"):
            threshold_for([], 0.05)
        with self.assertRaisesRegex(ValueError, r"in \[0, 1\)"):
            threshold_for([0.1], 1.0)


class EmbeddingExportTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        root = Path(cls.tmp.name)
        # 80 px images into a 64 px input: the statistics go through a real letterbox resize.
        cls.build = write_build(root / "build", {"train": 1, "val": 3}, size=80)
        cls.tables = load_tables(cls.build / "runtime.json")
        cls.model = _model(supcon=True)
        calibration = Calibration(cls.build / "dataset", cls.tables, 0.25)
        cls.err = io.StringIO()
        with contextlib.redirect_stderr(cls.err):
            cls.path = export_onnx(cls.model, IMGSZ, root / "emb" / "model.onnx", BUILD_ID, calibration)
        cls.plain = export_onnx(cls.model, IMGSZ, root / "plain" / "model.onnx", BUILD_ID)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def _session(self, path):
        return onnxruntime_or_skip(self).InferenceSession(str(path))

    def test_letterbox_is_ultralytics(self):
        for shape in ((80, 80), (50, 90), (90, 37)):
            image = np.random.default_rng(1).integers(0, 256, (*shape, 3), dtype=np.uint8)
            path = Path(self.tmp.name) / f"lb-{shape[0]}x{shape[1]}.png"
            cv2.imwrite(str(path), image)
            expected = LetterBox((IMGSZ, IMGSZ), auto=False)(image=image)[:, :, ::-1].transpose(2, 0, 1) / 255.0
            np.testing.assert_array_equal(letterbox(path, IMGSZ), expected.astype(np.float32))

    def test_embedding_output_is_the_projection(self):
        session = self._session(self.path)
        self.assertEqual([o.name for o in session.get_outputs()], ["output0", "embedding"])
        dim = self.model.supcon_head.linear.out_features
        self.assertEqual(session.get_outputs()[1].shape, [1, dim])
        plain = self._session(self.plain)
        path, state = labelled_images(self.build / "dataset", "val")[0]
        image = letterbox(path, IMGSZ)[None]
        prev = np.eye(4, dtype=np.float32)[[state]]
        output0, z = session.run(None, {"images": image, "prev_state": prev})
        self.assertEqual(z.dtype, np.float32)
        self.assertAlmostEqual(float(np.linalg.norm(z)), 1.0, places=5)
        # The training path: the feature map the SupCon loss reads, through the projection head.
        with torch.no_grad():
            _, preds = self.model.predict(torch.from_numpy(image), prev_state=torch.from_numpy(prev))
            expected = self.model.supcon_head(preds["supcon_feat"]).numpy()
        np.testing.assert_allclose(z, expected, atol=1e-4)
        # Whatever previous state the runtime feeds, the embedding is the same (taken before StateVec):
        # the statistics hold for the first frames of a state as for the later ones.
        other = np.eye(4, dtype=np.float32)[[(state + 1) % 4]]
        _, z_other = session.run(None, {"images": image, "prev_state": other})
        np.testing.assert_array_equal(z_other, z)
        # output0 is the detector's, as without --embedding.
        (plain0,) = plain.run(None, {"images": image, "prev_state": prev})
        np.testing.assert_allclose(output0, plain0, atol=1e-5)

    def test_metadata_is_the_statistics_of_the_exported_model(self):
        session = self._session(self.path)
        meta = session.get_modelmeta().custom_metadata_map
        self.assertEqual(set(meta), {BUILD_ID_KEY, EMBEDDING_KEY})
        stats = json.loads(meta[EMBEDDING_KEY])
        items = labelled_images(self.build / "dataset", "val")
        self.assertEqual(len(items), 12)
        # Recomputed from the ONNX model, as the runtime will see the images.
        z = {}
        for path, state in items:
            inputs = {"images": letterbox(path, IMGSZ)[None], "prev_state": np.eye(4, dtype=np.float32)[[state]]}
            z.setdefault(state, []).append(session.run(None, inputs)[1][0].astype(np.float64))

        def unit(v):
            return v / np.linalg.norm(v)

        means = {c: unit(np.mean(vs, 0)) for c, vs in z.items()}
        # Each image against the mean of the other two of its state.
        distances = sorted(1 - v @ unit(np.sum(vs, 0) - v) for vs in z.values() for v in vs)
        self.assertEqual(
            [k for k in stats], ["format", "metric", "dim", "target_false_alarm", "threshold", "calibration", "classes"]
        )
        self.assertEqual(stats["format"], "asmc-embedding/1")
        self.assertEqual(stats["metric"], "cosine")
        self.assertEqual(stats["dim"], self.model.supcon_head.linear.out_features)
        self.assertEqual(stats["target_false_alarm"], 0.25)
        self.assertEqual(stats["calibration"], {"split": "val", "images": 12, "distances": 12})
        self.assertGreater(distances[-1], 1e-3)  # the images' embeddings differ
        self.assertAlmostEqual(stats["threshold"], distances[9 - 1], delta=1e-4)  # ceil(0.75 x 12) = 9th
        self.assertEqual([c["class"] for c in stats["classes"]], [0, 1, 2, 3])
        self.assertEqual([c["state"] for c in stats["classes"]], [c["state"] for c in CLASSES])
        for entry in stats["classes"]:
            self.assertEqual(entry["images"], 3)
            mean = np.asarray(entry["mean"])
            self.assertEqual(len(mean), stats["dim"])
            self.assertAlmostEqual(float(np.linalg.norm(mean)), 1.0, places=5)
            np.testing.assert_allclose(mean, means[entry["class"]], atol=1e-4)
        line = "asmc-train: embedding statistics of 12 validation images over 4 classes; threshold"
        self.assertIn(line, self.err.getvalue())
        self.assertIn("(target false-alarm 0.25)", self.err.getvalue())
        self.assertNotIn("warning", self.err.getvalue())  # the embeddings differ (above)

    def test_embeddings_that_hardly_differ_are_warned_of(self):
        stats = {"calibration": {"split": "val", "images": 8}, "classes": [{}], "threshold": 0.0}
        line = summary_line({**stats, "target_false_alarm": 0.05})
        self.assertIn("warning: the images of a state have (nearly) the same embedding", line)
        self.assertIn("train longer", line)

    def test_statistics_are_deterministic(self):
        with contextlib.redirect_stderr(io.StringIO()):
            again = export_onnx(
                self.model,
                IMGSZ,
                Path(self.tmp.name) / "again" / "model.onnx",
                BUILD_ID,
                Calibration(self.build / "dataset", self.tables, 0.25),
            )
        self.assertEqual(again.read_bytes(), self.path.read_bytes())

    def test_without_embedding_nothing_changes(self):
        session = self._session(self.plain)
        self.assertEqual([o.name for o in session.get_outputs()], ["output0"])
        self.assertEqual(session.get_modelmeta().custom_metadata_map, {BUILD_ID_KEY: BUILD_ID})

    def test_a_model_without_the_previous_state_has_the_embedding_too(self):
        path = Path(self.tmp.name) / "stateless" / "model.onnx"
        with contextlib.redirect_stderr(io.StringIO()):
            export_onnx(
                _model(supcon=True, state_aware=False),
                IMGSZ,
                path,
                BUILD_ID,
                Calibration(self.build / "dataset", self.tables, 0.25),
            )
        session = self._session(path)
        self.assertEqual([i.name for i in session.get_inputs()], ["images"])
        self.assertEqual([o.name for o in session.get_outputs()], ["output0", "embedding"])
        image = letterbox(labelled_images(self.build / "dataset", "val")[0][0], IMGSZ)[None]
        _, z = session.run(None, {"images": image})
        self.assertAlmostEqual(float(np.linalg.norm(z)), 1.0, places=5)
        stats = json.loads(session.get_modelmeta().custom_metadata_map[EMBEDDING_KEY])
        self.assertEqual(stats["calibration"], {"split": "val", "images": 12, "distances": 12})

    def test_without_two_validation_images_of_a_state_the_training_split_calibrates(self):
        for name, splits in (("no-val", {"train": 2}), ("one-val", {"train": 2, "val": 1})):
            build = write_build(Path(self.tmp.name) / name, splits)
            split, items = Calibration(build / "dataset", self.tables).images()
            self.assertEqual((split, len(items)), ("train", 8), name)
            self.assertEqual(sorted({state for _, state in items}), [0, 1, 2, 3])
        with self.assertRaisesRegex(DatasetError, r"no state has two labelled images in .*images/val \(nor in train\)"):
            Calibration(Path(self.tmp.name) / "elsewhere", self.tables).images()

    def test_export_subcommand_keeps_the_recorded_choice(self):
        run = Path(self.tmp.name) / "run"
        ckpt = _checkpoint(run / "weights" / "best.pt", self.model)
        build, data = str(self.build), str(self.build / "dataset")
        config = TrainConfig(build, data, "yolov8n.yaml", "mlp", 0.01, imgsz=IMGSZ, out=str(run), build_id=BUILD_ID)
        config.embedding, config.unmodelled_false_alarm = True, 0.25
        config.save()
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(cli.main(["export", str(ckpt)]), 0, err.getvalue())
        self.assertIn("embedding statistics of 12 validation images", err.getvalue())
        meta = self._session(run / "model.onnx").get_modelmeta().custom_metadata_map
        self.assertEqual(json.loads(meta[EMBEDDING_KEY])["target_false_alarm"], 0.25)
        self.assertEqual((run / "model.onnx").read_bytes(), self.path.read_bytes())

    def test_embedding_needs_the_supcon_head(self):
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(cli.main(["--build", str(self.build), "--embedding", "--out", self.tmp.name]), 2)
        self.assertIn("--embedding exports the SupCon projection head", err.getvalue())
        self.assertIn("train with --supcon", err.getvalue())
        ckpt = _checkpoint(Path(self.tmp.name) / "plain-run" / "weights" / "last.pt", _model(supcon=False))
        args = ["export", str(ckpt), "--build", str(self.build), "--imgsz", str(IMGSZ), "--embedding"]
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(cli.main(args), 2)
        self.assertIn("train with --supcon", err.getvalue())
        self.assertEqual(sorted(p.name for p in ckpt.parent.parent.iterdir()), ["weights"])  # nothing written
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(cli.main(args[:-1] + ["--unmodelled-false-alarm", "1"]), 2)
        self.assertIn("--unmodelled-false-alarm must be", err.getvalue())


if __name__ == "__main__":
    unittest.main()
