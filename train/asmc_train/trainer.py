"""Training: ultralytics' DetectionTrainer/DetectionValidator with the state-aware dataset and model."""

from __future__ import annotations

import json
import sys
import time
from copy import copy
from dataclasses import asdict, dataclass, field
from pathlib import Path

from torch import nn
from ultralytics.models.yolo.detect import DetectionTrainer, DetectionValidator
from ultralytics.utils import colorstr
from ultralytics.utils.torch_utils import unwrap_model

from .data import StateDataset, count_images, load_data_dict
from .graph import load_tables
from .model import SUPCON_LAYER, StateDetectionModel
from .real import DEFAULT_FRACTION, mix

RUN_FILE = "asmc-train.json"
REAL_STAGE = "real-train"  # OUT/real-train/{images,labels}/train: the real images mixed in, labels mapped


@dataclass
class TrainConfig:
    """Everything a run needs; saved as OUT/asmc-train.json so `--resume` and `export` can rebuild it."""

    build: str
    data: str
    model: str = "yolov9c.yaml"
    state_aware: str | None = None
    supcon: float = 0.0
    epochs: int = 150
    imgsz: int = 512
    batch: int = 32
    lr: float = 0.01
    seed: int = 0
    out: str = "runs/asmc-train"
    device: str = "cpu"
    workers: int = 2
    skip_prob: float = 0.5
    temperature: float = 0.1
    supcon_layer: int = SUPCON_LAYER
    prev_self: float = 0.5  # data.PREV_SELF
    prev_none: float = 0.0  # data.PREV_NONE
    patience: int = 100
    ultralytics: dict = field(default_factory=dict)  # extra trainer arguments (key=value from the CLI)
    build_id: str | None = None  # the build of the images trained on; `export` checks the tables against it
    embedding: bool = False  # export the SupCon projection and its statistics (embedding.py)
    unmodelled_false_alarm: float = 0.05  # embedding.DEFAULT_FALSE_ALARM
    real: str | None = None  # --real: the real-image folder whose train split is mixed in
    real_fraction: float = DEFAULT_FRACTION
    real_train: list[str] = field(default_factory=list)  # the real images drawn (file names): --resume keeps them

    @property
    def build_dir(self) -> Path:
        return Path(self.build)

    @property
    def out_dir(self) -> Path:
        return Path(self.out)

    def save(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        (self.out_dir / RUN_FILE).write_text(json.dumps(asdict(self), indent=2) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, out_dir: Path) -> TrainConfig:
        path = Path(out_dir) / RUN_FILE
        try:
            fields = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: no such file; is {out_dir} the --out of an asmc-train run?") from None
        if "self_prev" in fields:  # a run file from before --prev-self: --no-self-prev was self_prev false
            if not fields.pop("self_prev"):
                fields.setdefault("prev_self", 0.0)
        return cls(**fields)

    def overrides(self) -> dict:
        """ultralytics trainer arguments.

        One state per image is what the previous-state input and the image-level SupCon label mean, so
        mosaic, mixup and cutmix are off; so is the horizontal flip, which turns a left part into a right one.
        Validation uses the method's protocol (conf 0.001, NMS IoU 0.45).
        """
        args = dict(
            task="detect",
            mode="train",
            model=self.model,
            data=str(self.build_dir / "dataset.yaml"),
            epochs=self.epochs,
            imgsz=self.imgsz,
            batch=self.batch,
            optimizer="SGD",
            lr0=self.lr,
            seed=self.seed,
            deterministic=True,
            device=self.device,
            workers=self.workers,
            save_dir=str(self.out_dir),
            exist_ok=True,
            pretrained=False,
            amp=False,
            plots=False,
            mosaic=0.0,
            close_mosaic=0,
            mixup=0.0,
            cutmix=0.0,
            fliplr=0.0,
            conf=0.001,
            iou=0.45,
            patience=self.patience,
            verbose=True,
        )
        args.update(self.ultralytics)
        return args


class _PrevStateFeed(nn.Module):
    """What the validator calls `model`: passes the batch's previous states to the wrapped detector.

    ultralytics' validation loop calls `model(images)`; the batch's `prev_state` is handed over here by
    `StateValidator.preprocess` just before. `module` is the attribute `unwrap_model` looks through.
    """

    def __init__(self, module: StateDetectionModel):
        super().__init__()
        self.module = module
        self.prev_state = None

    def forward(self, img, augment=False):
        return self.module.predict(
            img, augment=augment, prev_state=self.prev_state if self.module.state_aware else None
        )

    def loss(self, batch, preds=None):
        return self.module.loss(batch, preds)


class StateValidator(DetectionValidator):
    def get_model(self, model, trainer=None, **kwargs):
        self._feed = _PrevStateFeed(super().get_model(model, trainer))
        return self._feed

    def preprocess(self, batch):
        batch = super().preprocess(batch)
        if getattr(self, "_feed", None) is not None:
            self._feed.prev_state = batch.get("prev_state")
        return batch


class StateTrainer(DetectionTrainer):
    def __init__(self, config: TrainConfig, overrides: dict, _callbacks=None):
        self.config = config
        self.tables = load_tables(config.build_dir / "runtime.json")
        self.predecessors = self.tables.predecessors()
        super().__init__(overrides=overrides, _callbacks=_callbacks)
        self.add_callback("on_fit_epoch_end", _print_epoch)

    def get_dataset(self):
        data = load_data_dict(self.config.build_dir / "dataset.yaml", Path(self.config.data), self.tables)
        for note in (data["val_note"], data["build_note"]):
            if note:
                print(f"asmc-train: {note}", file=sys.stderr)
        self.config.build_id = data["build_id"]
        if self.config.real:
            self._mix_real(data)
        return data

    def _mix_real(self, data: dict) -> None:
        """Adds the real training images to the synthetic train split; validation stays synthetic, as the
        paper selects its checkpoints on synthetic images."""
        c = self.config
        synthetic = count_images(Path(data["train"]))
        staged, c.real_train = mix(
            Path(c.real), c.real_fraction, synthetic, c.seed, self.tables, c.real_train, c.out_dir / REAL_STAGE
        )
        data["train"] = [data["train"], str(staged)]
        print(
            f"asmc-train: {synthetic} synthetic + {len(c.real_train)} real training images "
            f"({c.real_fraction:g} of {synthetic}, seed {c.seed}, from {c.real})",
            file=sys.stderr,
        )

    def get_model(self, cfg=None, weights=None, verbose=True):
        c = self.config
        model = StateDetectionModel(
            cfg,
            nc=self.data["nc"],
            ch=3,
            verbose=verbose,
            num_states=self.tables.num_states,
            fusion=c.state_aware,
            skip_prob=c.skip_prob,
            supcon_weight=c.supcon,
            supcon_layer=c.supcon_layer,
            temperature=c.temperature,
        )
        model = self.set_model_names_for_load(model)
        if weights:
            model.load(weights)
        return model

    def build_dataset(self, img_path, mode="train", batch=None):
        gs = max(int(unwrap_model(self.model).stride.max()), 32)
        train = mode == "train"
        # Validation letterboxes to the square input like `asmc run` does, not to ultralytics' rectangular
        # shapes with half a stride of padding (which turn a 96 px input into 128 px).
        return StateDataset(
            img_path=img_path,
            imgsz=self.args.imgsz,
            batch_size=batch,
            augment=train,
            hyp=self.args,
            rect=self.args.rect and train,
            cache=self.args.cache or None,
            single_cls=False,
            stride=gs,
            pad=0.0 if train else 0.5,
            prefix=colorstr(f"{mode}: "),
            task="detect",
            classes=self.args.classes,
            data=self.data,
            fraction=self.args.fraction if train else 1.0,
            predecessors=self.predecessors,
            num_states=self.tables.num_states,
            prev_self=self.config.prev_self,
            prev_none=self.config.prev_none,
        )

    def get_validator(self):
        return StateValidator(self.test_loader, save_dir=self.save_dir, args=copy(self.args), _callbacks=self.callbacks)

    def final_eval(self):
        """Reports the best epoch instead of re-validating best.pt.

        ultralytics' final evaluation reloads best.pt through its AutoBackend, which feeds images only;
        the best epoch was validated with the previous states when it was saved.
        """
        best = None
        if self.csv.exists():
            rows = [line.split(",") for line in self.csv.read_text().splitlines()]
            header, rows = [h.strip() for h in rows[0]], rows[1:]
            if "metrics/mAP50-95(B)" in header and rows:
                col = header.index("metrics/mAP50-95(B)")
                best = max(reversed(rows), key=lambda r: float(r[col]))  # best.pt: the last of equals
                best = dict(zip(header, (v.strip() for v in best)))
        if best:
            print(
                f"asmc-train: best epoch {best['epoch']}: val mAP50 {float(best['metrics/mAP50(B)']):.4f}, "
                f"mAP50-95 {float(best['metrics/mAP50-95(B)']):.4f} -> {self.best}",
                file=sys.stderr,
            )


def _print_epoch(trainer: StateTrainer) -> None:
    """One line per epoch on stderr, next to ultralytics' own progress bars and results.csv."""
    losses = " ".join(f"{k.removesuffix('_loss')} {float(v):.3f}" for k, v in (trainer.tloss or {}).items())
    m = trainer.metrics or {}
    now = time.time()
    print(
        f"asmc-train: epoch {trainer.epoch + 1}/{trainer.epochs}  train {losses}  "
        f"val mAP50 {m.get('metrics/mAP50(B)', 0.0):.4f} mAP50-95 {m.get('metrics/mAP50-95(B)', 0.0):.4f}  "
        f"{now - trainer.train_time_start:.0f} s",
        file=sys.stderr,
        flush=True,
    )
