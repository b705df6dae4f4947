"""A tiny real training run on CPU: offline, resumable, exported in the layout `asmc run` reads."""

import contextlib
import io
import json
import os
import socket
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path
from unittest import mock

import numpy as np
import torch

import asmc_train  # noqa: F401
from asmc_train import cli
from asmc_train.export import export_onnx, load_model
from asmc_train.model import StateDetectionModel
from asmc_train.trainer import StateTrainer, TrainConfig

from .synthetic import BUILD_ID, write_build


def onnxruntime_or_skip(test):
    """ONNX Runtime, or a skip (a failure with CI set: tools/ci_train.sh installs it)."""
    try:
        import onnxruntime
    except ImportError:
        if os.environ.get("CI"):
            raise
        test.skipTest("onnxruntime is not installed (pip install -e 'train/[test]')")
    return onnxruntime


def _probe_inputs():
    """A seeded image and the previous states 2 and 0, one-hot."""
    images = np.random.default_rng(0).random((1, 3, 64, 64), dtype=np.float32)
    return images, [np.eye(4, dtype=np.float32)[[2]], np.eye(4, dtype=np.float32)[[0]]]


def _torch_output(model, images, prev):
    with torch.no_grad():
        return model.predict(torch.from_numpy(images), prev_state=torch.from_numpy(prev))[0].numpy()


def _training_images(build):
    """The first training image of each state of the tiny build, as a float batch (RGB / 255)."""
    from PIL import Image

    files = sorted((build / "dataset" / "images" / "train").glob("*-000.png"))  # one per state
    return np.stack(
        [np.asarray(Image.open(f).convert("RGB"), dtype=np.float32).transpose(2, 0, 1) / 255 for f in files]
    )


def _largest_logit_change(model, images):
    """The largest change of a class logit (before the sigmoid) between any two previous states, in the
    model's own precision."""
    dtype = next(model.parameters()).dtype
    x = torch.from_numpy(images).to(dtype)
    n = model.num_states
    with torch.no_grad():
        logits = [model.predict(x, prev_state=torch.eye(n, dtype=dtype)[[p] * len(x)])[1]["scores"] for p in range(n)]
    return max((logits[a] - logits[b]).abs().max().item() for a in range(n) for b in range(a + 1, n))


def _score_logit_change(outputs):
    """The largest change of a class logit between two [1, 4 + nc, A] outputs, from their sigmoid scores."""
    logits = [np.log(o[0, 4:].astype(np.float64)) - np.log1p(-o[0, 4:].astype(np.float64)) for o in outputs]
    return float(np.abs(logits[0] - logits[1]).max())


def _runtime_outputs(test, model_path, images, prevs):
    """The runtime's own backends on the same inputs: {backend: [output per prev]} (asmc's raw_output example).

    ASMC_RAW_OUTPUT names the example binary (tools/ci_train.sh builds it); without it the check is a skip,
    and a failure with CI set.
    """
    binary = os.environ.get("ASMC_RAW_OUTPUT")
    if not binary:
        if os.environ.get("CI"):
            test.fail("ASMC_RAW_OUTPUT is not set (tools/ci_train.sh sets it to target/debug/examples/raw_output)")
        test.skipTest("ASMC_RAW_OUTPUT is not set (cargo build --example raw_output)")
    tables = Path(test.tmp.name) / "state-probe" / "runtime.json"
    tables.write_text((test.out / "runtime.json").read_text())
    image_file = Path(test.tmp.name) / "state-probe" / "image.f32"
    image_file.write_bytes(images.astype("<f4").tobytes())
    results = {}
    for backend in ("tract", "onnxruntime"):
        results[backend] = []
        for prev in prevs:
            args = [binary, "--backend", backend, "--tables", str(tables), "--model", str(model_path)]
            args += ["--image", str(image_file), "--prev", str(int(prev.argmax()))]
            done = subprocess.run(args, capture_output=True, text=True, timeout=120)
            test.assertEqual(done.returncode, 0, done.stderr)
            raw = json.loads(done.stdout)
            results[backend].append(np.asarray(raw["data"], dtype=np.float32).reshape(raw["shape"]))
    return results


class _Stop(Exception):
    pass


@contextlib.contextmanager
def no_network(attempts):
    def refuse(*args, **kwargs):
        attempts.append(args[:2])
        raise OSError("network access is not allowed in this test")

    with (
        mock.patch.object(socket, "getaddrinfo", refuse),
        mock.patch.object(socket, "create_connection", refuse),
        mock.patch.object(socket.socket, "connect", refuse),
    ):
        yield


class TrainingTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.build = write_build(Path(cls.tmp.name) / "build", {"train": 4, "val": 1, "test": 1})
        cls.out = Path(cls.tmp.name) / "run"
        cls.attempts = []
        with no_network(cls.attempts):
            # First run: stopped right after epoch 1 is saved, like a killed job.
            config = TrainConfig(
                build=str(cls.build),
                data=str(cls.build / "dataset"),
                model="yolov8n.yaml",
                state_aware="mlp",
                supcon=0.01,
                epochs=2,
                imgsz=64,
                batch=8,
                out=str(cls.out),
                seed=3,
                # The tiny run has 4 iterations (16 images, batch 8, 2 epochs). ultralytics 8.4 warms up for
                # min(warmup_epochs, epochs - 1) epochs with the learning rate rising from 0 (the first step
                # at exactly 0, all of epoch 1 here with the default 3), and steps the optimizer once per 64
                # images (nbs): with its defaults StateVec would hardly move. No warm-up, and a step per batch.
                ultralytics={"warmup_epochs": 0, "nbs": 8},
            )
            trainer = StateTrainer(config, config.overrides())
            config.save()
            cls.steps = []  # (smallest learning rate of the optimizer's groups, accumulate) per batch of epoch 1

            def record(t):
                cls.steps.append((min(g["lr"] for g in t.optimizer.param_groups), t.accumulate))

            trainer.add_callback("on_train_batch_end", record)

            def stop(t):
                if t.epoch == 0:
                    raise _Stop

            trainer.add_callback("on_model_save", stop)
            with contextlib.suppress(_Stop):
                trainer.train()
            cls.rows_before_resume = len((cls.out / "results.csv").read_text().splitlines()) - 1
            cls.stderr = io.StringIO()
            with contextlib.redirect_stderr(cls.stderr):
                cls.resume_rc = cli.main(["--resume", "--out", str(cls.out)])

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_nothing_touched_the_network(self):
        self.assertEqual(self.attempts, [])

    def test_importing_ultralytics_touches_no_network(self):
        # In a fresh interpreter: the other tests import ultralytics before any guard is in place.
        code = (
            "import socket\n"
            "tried = []\n"
            "def refuse(*a, **k):\n"
            "    tried.append(a[:2]); raise OSError('no network')\n"
            "socket.getaddrinfo = socket.create_connection = socket.socket.connect = refuse\n"
            "import asmc_train.trainer, asmc_train.export\n"
            "from asmc_train.offline import quiet_settings\n"
            "quiet_settings()\n"
            "print(tried)\n"
        )
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
        self.assertEqual(done.returncode, 0, done.stderr)
        self.assertEqual(done.stdout.strip().splitlines()[-1], "[]")

    def test_resumed_to_the_end(self):
        self.assertEqual(self.resume_rc, 0, self.stderr.getvalue())
        self.assertEqual(self.rows_before_resume, 1)
        rows = (self.out / "results.csv").read_text().splitlines()
        self.assertEqual(len(rows) - 1, 2)
        self.assertIn("train/supcon", rows[0])
        self.assertIn("epoch 2/2", self.stderr.getvalue())
        for name in ("model.onnx", "runtime.json", "summary.json", "weights/last.pt", "asmc-train.json"):
            self.assertTrue((self.out / name).is_file(), name)

    def test_checkpoint_keeps_the_additions(self):
        model = load_model(self.out / "weights" / "last.pt")
        self.assertTrue(model.state_aware)
        self.assertEqual(model.num_states, 4)
        self.assertEqual(model.statevec.fusion, "mlp")
        self.assertIsNotNone(model.supcon_head)
        self.assertEqual(model.supcon_head.linear.in_features, 64)  # yolov8n's layer 15

    def test_training_steps_past_the_warm_up(self):
        # Epoch 1's 2 batches are 2 optimizer steps at the full learning rate (lr0 = 0.01 x lf(0) = 1).
        self.assertEqual(len(self.steps), 2)
        for lr, accumulate in self.steps:
            self.assertAlmostEqual(lr, 0.01, places=6)
            self.assertEqual(accumulate, 1)

    def test_training_moves_the_state_input(self):
        """The trained model's class logits depend on the previous state, by a margin far above rounding.

        StateVec starts as the identity (its last conv at exactly zero), where the previous state changes
        nothing at all; the 4 steps of the tiny run move that conv to ~7e-5 and the largest class-logit change
        between two previous states to ~7e-7 (on the probe and a training image of each state). That is below float32's
        rounding of logits near 8 (~1e-6), so it is measured in float64, where rounding is ~1e-15: it must be
        at least 5e-8, and exactly 0 with the conv put back to its start. (That the export carries a previous
        state's effect, at a size float32 shows, is test_prev_state_reaches_the_exported_output's.)
        """
        model = load_model(self.out / "weights" / "last.pt").eval().double()
        for scale in model.statevec.scales:
            self.assertGreater(scale.out.weight.abs().max().item(), 1e-5)
        images = np.concatenate([_probe_inputs()[0], _training_images(self.build)])
        change = _largest_logit_change(model, images)
        self.assertGreater(change, 5e-8)
        with torch.no_grad():
            for scale in model.statevec.scales:
                scale.out.weight.zero_()
                scale.out.bias.zero_()
        self.assertEqual(_largest_logit_change(model, images), 0.0)

    def test_onnx_layout_and_values(self):
        ort = onnxruntime_or_skip(self)
        session = ort.InferenceSession(str(self.out / "model.onnx"))
        inputs = {i.name: i.shape for i in session.get_inputs()}
        self.assertEqual(inputs, {"images": [1, 3, 64, 64], "prev_state": [1, 4]})
        self.assertEqual([o.name for o in session.get_outputs()], ["output0"])
        # The build it was trained on, for `asmc run --strict` to compare with the tables'.
        self.assertEqual(session.get_modelmeta().custom_metadata_map, {"asmc_build_id": BUILD_ID})
        self.assertEqual(json.loads((self.out / "runtime.json").read_text())["build_id"], BUILD_ID)
        images, prevs = _probe_inputs()
        model = load_model(self.out / "weights" / "best.pt").eval()
        for prev in prevs:
            (out,) = session.run(None, {"images": images, "prev_state": prev})
            self.assertEqual(out.shape, (1, 4 + 4, 8 * 8 + 4 * 4 + 2 * 2))  # strides 8, 16, 32 at 64 px
            np.testing.assert_allclose(out, _torch_output(model, images, prev), atol=1e-4, rtol=1e-3)
            scores = out[0, 4:]
            self.assertTrue(((scores >= 0) & (scores <= 1)).all())

    def test_prev_state_reaches_the_exported_output(self):
        """PyTorch, ONNX Runtime and tract agree, and a different previous state changes the class scores.

        Four steps of training change a class logit by ~7e-7 only (test_training_moves_the_state_input), below
        float32's rounding, so the trained model's StateVec is given seeded weights whose effect is far above
        rounding (the state embeddings R from N(0, 1), the output convs from N(0, 0.5); about 0.26 in the
        largest class logit): the export must carry a difference of at least 0.1 in some class logit from one
        previous state to the other, on ONNX Runtime and tract alike.
        """
        ort = onnxruntime_or_skip(self)
        model = load_model(self.out / "weights" / "last.pt").eval()
        generator = torch.Generator().manual_seed(0)
        with torch.no_grad():
            for scale in model.statevec.scales:
                scale.R.copy_(torch.randn(scale.R.shape, generator=generator))
                scale.out.weight.copy_(torch.randn(scale.out.weight.shape, generator=generator) * 0.5)
        path = export_onnx(model, 64, Path(self.tmp.name) / "state-probe" / "model.onnx")
        session = ort.InferenceSession(str(path))
        images, prevs = _probe_inputs()
        outputs = [_torch_output(model, images, prev) for prev in prevs]
        change = _score_logit_change(outputs)
        self.assertGreater(change, 0.1)

        def check(backend, got):
            for expected, value in zip(outputs, got):
                np.testing.assert_allclose(value, expected, atol=1e-4, rtol=1e-3, err_msg=backend)
            # The scores are small (the untrained class bias), so the tolerance above alone would pass an
            # export that dropped the previous state: its effect on the logits must be there too.
            self.assertAlmostEqual(_score_logit_change(got), change, delta=0.01 * change, msg=backend)

        check("onnxruntime (Python)", [session.run(None, {"images": images, "prev_state": p})[0] for p in prevs])
        for backend, got in _runtime_outputs(self, path, images, prevs).items():
            check(backend, got)

    def test_runtime_tables_at_the_model_size(self):
        tables = json.loads((self.out / "runtime.json").read_text())
        self.assertEqual(tables["input"], {"width": 64, "height": 64})
        self.assertEqual(len(tables["classes"]), 4)

    def test_export_subcommand(self):
        other = Path(self.tmp.name) / "again"
        with contextlib.redirect_stderr(io.StringIO()):
            rc = cli.main(["export", str(self.out / "weights" / "last.pt"), "--out", str(other)])
        self.assertEqual(rc, 0)
        self.assertTrue((other / "model.onnx").is_file() and (other / "runtime.json").is_file())
        with contextlib.redirect_stderr(io.StringIO()) as err:
            rc = cli.main(
                ["export", str(self.out / "weights" / "last.pt"), "--build", self.tmp.name, "--out", str(other)]
            )
        self.assertEqual(rc, 2)
        self.assertIn("runtime.json: no such file", err.getvalue())
        # The tables of another build (the same classes, rebuilt after a change) are refused.
        rebuilt = Path(self.tmp.name) / "rebuilt"
        rebuilt.mkdir()
        tables = json.loads((self.build / "runtime.json").read_text())
        (rebuilt / "runtime.json").write_text(json.dumps({**tables, "build_id": "feed" * 16}))
        with contextlib.redirect_stderr(io.StringIO()) as err:
            last = str(self.out / "weights" / "last.pt")
            rc = cli.main(["export", last, "--build", str(rebuilt), "--out", str(other)])
        self.assertEqual(rc, 2, err.getvalue())
        self.assertIn(f"trained on images of build {BUILD_ID[:12]}, but", err.getvalue())

    def test_plain_model_exports_one_input(self):
        ort = onnxruntime_or_skip(self)
        path = export_onnx(
            StateDetectionModel("yolov8n.yaml", nc=4, verbose=False), 64, Path(self.tmp.name) / "plain.onnx"
        )
        session = ort.InferenceSession(str(path))
        self.assertEqual([i.name for i in session.get_inputs()], ["images"])
        self.assertEqual(session.get_outputs()[0].shape, [1, 8, 84])

    def test_help_teaches_the_ablations(self):
        text = cli.train_parser().format_help()
        for words in ("State + SupCon", "--state-aware --supcon", "asmc run", "prev_state", "--resume"):
            self.assertIn(words, text)

    def test_usage_errors(self):
        with contextlib.redirect_stderr(io.StringIO()) as err:
            self.assertEqual(cli.main(["--model", "yolov8n.yaml"]), 2)
            self.assertEqual(cli.main(["--resume", "--out", str(Path(self.tmp.name) / "none")]), 2)
            self.assertEqual(cli.main(["--build", str(self.build), "--epochs", "0"]), 2)
            self.assertEqual(cli.main(["--resume", "--out", str(self.out)]), 2)
            self.assertEqual(cli.main(["--build", str(self.build), "--model", "yolov99z.yaml"]), 2)
        self.assertIn("--build DIR is required", err.getvalue())
        self.assertIn("finished its 2 epochs", err.getvalue())
        self.assertIn("no model YAML 'yolov99z.yaml'", err.getvalue())
        self.assertIn("asmc-train.json", err.getvalue())


if __name__ == "__main__":
    unittest.main()
