"""`asmc-train`: from an `asmc build` (and its rendered dataset) to an ONNX model `asmc run` consumes."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .deps import EXIT_MISSING_DEPENDENCY, missing_dependency

DESCRIPTION = """\
Train the method's state detector on a build's rendered dataset and export it for `asmc run`.

  asmc build examples/drawer/drawer.asm -o build
  python -m asmc_render --jobs build/render/jobs.jsonl --out build/dataset      # render the images
  asmc-train --build build --model yolov9c.yaml --state-aware --supcon --epochs 150 --out runs/drawer
  asmc run --tables runs/drawer/runtime.json --model runs/drawer/model.onnx frames/

The detector is an ultralytics YOLO built from its YAML (no pretrained weights are downloaded) with two
optional additions of the method (paper section 5):

  --state-aware [FUSION]  StateVec: the previous state (one-hot over runtime.json's classes) is projected by
                          a learned matrix and fused with the neck features at every scale before the head;
                          mlp (default, the paper's), add or mul; skipped for half the training samples.
  --supcon [W]            supervised contrastive loss on neck layer 15, weight W (default 0.01), temperature 0.1.

The ablations of the paper's table 2 are flag combinations:

  baseline         asmc-train --build B --model yolov9c.yaml
  State only       asmc-train --build B --model yolov9c.yaml --state-aware
  SupCon only      asmc-train --build B --model yolov9c.yaml --supcon
  State + SupCon   asmc-train --build B --model yolov9c.yaml --state-aware --supcon

The previous state of a training image of state s (state-aware runs) is drawn anew at every visit:
  s itself                 probability P_SELF (--prev-self, default 0.5): what `asmc run` feeds while a state
                           lasts (its previous state is the last confirmed one)
  none (all zeros)         probability P_NONE (--prev-none, default 0)
  a predecessor of s       the rest, 1 - P_SELF - P_NONE, split evenly over s's predecessors: for a correct
                           state the correct states whose `next` lists it, for an error state the correct
                           state the error was made in (`return_to`, and any whose `errors` list it); the
                           start, which has none, takes itself. What `asmc run` feeds right after the user's
                           action, and `asmc eval --prev-state predecessor`'s definition.
With the defaults, an image of a state with one predecessor gets itself half the time and the predecessor half
the time; independently, StateVec skips the sample with probability --skip-prob (0.5: the features pass
unchanged, as in a plain YOLO). Validation images get a fixed draw from the same distribution (a hash of the
file name).

OUT gets: weights/last.pt and best.pt (ultralytics checkpoints), results.csv (per-epoch losses and val
metrics), model.onnx (inputs `images` and, state-aware, `prev_state`; output `output0` [1, 4+nc, A]) and
runtime.json (the build's tables with `input` set to --imgsz, for `asmc run`/`asmc eval --tables`).
`asmc-train export CKPT` re-exports a checkpoint; `asmc-train --resume --out OUT` continues a run.

--supcon --embedding adds a second output `embedding` [1, D] (the SupCon projection, unit norm) and, in the
model's metadata key asmc_embedding, each state's mean embedding over the validation images and the cosine
distance beyond which `asmc run` reports a detection as `unmodelled` (no state it knows), chosen so that a
fraction --unmodelled-false-alarm (default 0.05) of the validation images would be.
"""

EPILOG = f"""\
settings of the paper (section 6.3): --model yolov9c.yaml --imgsz 512 --batch 32 --lr 0.01 (SGD) --epochs 150,
SupCon weight 0.01 and temperature 0.1. On a CPU a yolov8n.yaml at --imgsz 128 is what fits in minutes.
Exit status: 0 done, 1 training or export failed, 2 bad arguments or inputs,
{EXIT_MISSING_DEPENDENCY} torch, ultralytics, onnx or pyyaml is missing or cannot be imported.
"""

# statevec.FUSIONS and data.PREV_SELF/PREV_NONE, whose modules import torch: parsing (and --help) must not
# (tests/test_cli.py keeps them equal).
FUSIONS = ("mlp", "add", "mul")
PREV_SELF = 0.5
PREV_NONE = 0.0
DEFAULT_FALSE_ALARM = 0.05  # embedding.DEFAULT_FALSE_ALARM
REAL_FRACTION = 0.05  # real.DEFAULT_FRACTION


def _add_real_arguments(p: argparse.ArgumentParser) -> None:
    r = p.add_argument_group(
        "real images (the paper's table 3)",
        "Labelled photos in the layout of docs/formats.md, 'Real images': REAL/data.yaml (optional `names`: each "
        "class number -> a state id of runtime.json), REAL/images/train and REAL/labels/train. Training and "
        "validation stay synthetic; score the real test split with `asmc eval --real REAL`.",
    )
    r.add_argument(
        "--real",
        type=Path,
        metavar="DIR",
        help="mix REAL/images/train into the synthetic training split (seeded by --seed, recorded in the run)",
    )
    r.add_argument(
        "--real-fraction",
        type=float,
        metavar="F",
        help="real training images = round(F x synthetic training images), drawn without replacement; fewer "
        f"real images than that is an error (default: {REAL_FRACTION}, the paper's 5%%)",
    )


def _key_value(text: str) -> tuple[str, str]:
    """KEY=VALUE; the value is read as YAML once the dependencies are checked."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError("expected KEY=VALUE, e.g. hsv_h=0.0")
    return key, value


def train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asmc-train", description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    io = p.add_argument_group("inputs and outputs")
    io.add_argument("--build", type=Path, metavar="DIR", help="the `asmc build` output (dataset.yaml, runtime.json)")
    io.add_argument("--data", type=Path, metavar="DIR", help="the rendered dataset (default: BUILD/dataset)")
    io.add_argument(
        "--out",
        type=Path,
        metavar="DIR",
        default=Path("runs/asmc-train"),
        help="run folder: checkpoints, results.csv, model.onnx, runtime.json (default: %(default)s)",
    )
    io.add_argument("--resume", action="store_true", help="continue the run in --out from weights/last.pt")
    io.add_argument("--no-export", action="store_true", help="do not write model.onnx at the end")
    m = p.add_argument_group("model")
    m.add_argument(
        "--model",
        default="yolov9c.yaml",
        metavar="YAML",
        help="ultralytics detection model YAML: yolov9c.yaml (the paper's GELAN-C), yolov8n.yaml, "
        "or a path (default: %(default)s)",
    )
    m.add_argument(
        "--state-aware",
        nargs="?",
        const="mlp",
        choices=FUSIONS,
        metavar="FUSION",
        help="add StateVec with fusion mlp (default when given bare), add or mul",
    )
    m.add_argument(
        "--supcon",
        nargs="?",
        const=0.01,
        default=0.0,
        type=float,
        metavar="W",
        help="add the SupCon loss with weight W (0.01 when given bare; 0 = off)",
    )
    m.add_argument(
        "--skip-prob",
        type=float,
        default=0.5,
        metavar="P",
        help="probability that a training sample skips StateVec (default: %(default)s)",
    )
    m.add_argument("--temperature", type=float, default=0.1, metavar="T", help="SupCon temperature (default: 0.1)")
    m.add_argument(
        "--prev-self",
        type=float,
        default=PREV_SELF,
        metavar="P",
        help="probability that a training image's previous state is its own state (default: %(default)s)",
    )
    m.add_argument(
        "--prev-none",
        type=float,
        default=PREV_NONE,
        metavar="P",
        help="probability that it is none, all zeros (default: %(default)s); "
        "the rest is split evenly over the state's predecessors",
    )
    m.add_argument(
        "--no-self-prev",
        dest="prev_self",
        action="store_const",
        const=0.0,
        help="the same as --prev-self 0: previous states are the predecessors (or none) only",
    )
    t = p.add_argument_group("training")
    t.add_argument("--epochs", type=int, default=150, metavar="N", help="default: %(default)s")
    t.add_argument("--imgsz", type=int, default=512, metavar="PX", help="square input size (default: %(default)s)")
    t.add_argument("--batch", type=int, default=32, metavar="N", help="default: %(default)s")
    t.add_argument("--lr", type=float, default=0.01, metavar="LR", help="SGD initial learning rate (default: 0.01)")
    t.add_argument("--seed", type=int, default=0, help="seed of every random choice (default: 0)")
    t.add_argument("--device", default="cpu", help="cpu, or a CUDA device such as 0 (default: cpu)")
    t.add_argument("--workers", type=int, default=2, help="dataloader workers on a GPU (CPU runs use 0)")
    t.add_argument(
        "--patience",
        type=int,
        default=100,
        metavar="N",
        help="stop after N epochs without a better val mAP (default: %(default)s)",
    )
    t.add_argument(
        "--set",
        type=_key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other ultralytics training argument, e.g. --set hsv_h=0.0 (repeatable)",
    )
    _embedding_arguments(p)
    _add_real_arguments(p)
    return p


def _embedding_arguments(p: argparse.ArgumentParser) -> None:
    e = p.add_argument_group("unmodelled detections (the runtime's `unmodelled` event)")
    e.add_argument(
        "--embedding",
        action="store_true",
        help="export the SupCon projection as a second output `embedding` [1, D], with each class's mean "
        "embedding over the validation images and a distance threshold in the metadata key asmc_embedding "
        "(needs --supcon)",
    )
    e.add_argument(
        "--unmodelled-false-alarm",
        type=float,
        metavar="F",
        help="the fraction of validation images farther than the threshold from the mean of the other images "
        "of their state, i.e. the runtime's false-alarm rate on known states it aims at "
        f"(default: {DEFAULT_FALSE_ALARM})",
    )


def _embedding_choice(a: argparse.Namespace, recorded) -> tuple[bool, float] | str:
    """(--embedding, F) from the arguments, else the run's record; or the usage error."""
    embedding = a.embedding or bool(recorded and recorded.embedding)
    false_alarm = a.unmodelled_false_alarm
    if false_alarm is None:
        false_alarm = recorded.unmodelled_false_alarm if recorded else DEFAULT_FALSE_ALARM
    if not 0.0 <= false_alarm < 1.0:
        return "--unmodelled-false-alarm must be at least 0 and below 1, e.g. 0.05"
    return embedding, false_alarm


def export_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="asmc-train export",
        description="Export an asmc-train checkpoint to ONNX for `asmc run`, with runtime.json at its input size.",
        epilog="Exit status: 0 done, 1 export failed, 2 bad arguments or inputs, "
        f"{EXIT_MISSING_DEPENDENCY} torch, ultralytics, onnx or pyyaml is missing or cannot be imported.",
    )
    p.add_argument("checkpoint", type=Path, metavar="CKPT", help="e.g. OUT/weights/best.pt")
    p.add_argument(
        "--build", type=Path, metavar="DIR", help="the build (for runtime.json; default: the one the run recorded)"
    )
    p.add_argument("--imgsz", type=int, metavar="PX", help="input size (default: the training size)")
    p.add_argument("--out", type=Path, metavar="DIR", help="where model.onnx and runtime.json go (default: the run)")
    p.add_argument(
        "--data", type=Path, metavar="DIR", help="the rendered dataset, for --embedding (default: the run's)"
    )
    _embedding_arguments(p)
    return p


def _fail(message: str, code: int = 2) -> int:
    print(f"asmc-train: error: {message}", file=sys.stderr)
    return code


def run_export(argv: list[str]) -> int:
    a = export_parser().parse_args(argv)
    missing = missing_dependency()
    if missing:
        return _fail(missing, EXIT_MISSING_DEPENDENCY)
    from .export import export_run
    from .trainer import TrainConfig

    if not a.checkpoint.is_file():
        return _fail(f"{a.checkpoint}: no such checkpoint")
    run_dir = a.checkpoint.resolve().parent.parent  # OUT/weights/x.pt
    recorded = None
    try:
        recorded = TrainConfig.load(run_dir)
    except FileNotFoundError:
        pass
    build = a.build or (recorded.build_dir if recorded else None)
    imgsz = a.imgsz or (recorded.imgsz if recorded else None)
    if build is None or imgsz is None:
        return _fail(f"{run_dir} has no asmc-train.json; pass --build and --imgsz")
    from .graph import TablesError

    choice = _embedding_choice(a, recorded)
    if isinstance(choice, str):
        return _fail(choice)
    try:
        data = a.data or (Path(recorded.data) if recorded else Path(build) / "dataset")
        embedding = (data, choice[1]) if choice[0] else None
        trained_on = recorded.build_id if recorded else None
        onnx_path, tables_path = export_run(a.out or run_dir, a.checkpoint, Path(build), imgsz, trained_on, embedding)
    # Not our checkpoint, tables of another build, --embedding without a SupCon head, unreadable images.
    except (TypeError, ValueError, TablesError) as e:
        return _fail(str(e))
    print(f"asmc-train: wrote {onnx_path} and {tables_path}", file=sys.stderr)
    return 0


def run_train(argv: list[str]) -> int:
    a = train_parser().parse_args(argv)
    missing = missing_dependency()
    if missing:
        return _fail(missing, EXIT_MISSING_DEPENDENCY)
    import yaml

    from .offline import quiet_settings
    from .trainer import TrainConfig

    if a.resume:
        try:
            config = TrainConfig.load(a.out)
        except FileNotFoundError as e:
            return _fail(str(e))
        last = a.out / "weights" / "last.pt"
        if not last.is_file():
            return _fail(f"{last}: no checkpoint to resume from")
        results = a.out / "results.csv"
        done = len(results.read_text().splitlines()) - 1 if results.is_file() else 0
        if done >= config.epochs:
            return _fail(f"the run in {a.out} has finished its {config.epochs} epochs; nothing to resume")
    else:
        if a.build is None:
            return _fail("--build DIR is required (the folder `asmc build -o` wrote)")
        for what, value, low in (("--epochs", a.epochs, 1), ("--imgsz", a.imgsz, 32), ("--batch", a.batch, 2)):
            if value < low:
                return _fail(f"{what} must be at least {low}")
        if not 0.0 <= a.skip_prob <= 1.0:
            return _fail("--skip-prob must be between 0 and 1")
        if not (0.0 <= a.prev_self <= 1.0 and 0.0 <= a.prev_none <= 1.0 and a.prev_self + a.prev_none <= 1.0):
            return _fail("--prev-self and --prev-none must be between 0 and 1, with a sum of at most 1")
        if a.supcon < 0:
            return _fail("--supcon must not be negative")
        choice = _embedding_choice(a, None)
        if isinstance(choice, str):
            return _fail(choice)
        if choice[0] and a.supcon == 0:
            from .embedding import NO_SUPCON_HEAD

            return _fail(NO_SUPCON_HEAD)
        if a.real_fraction is not None and a.real is None:
            return _fail("--real-fraction needs --real DIR, the folder of real labelled images")
        real_fraction = REAL_FRACTION if a.real_fraction is None else a.real_fraction
        if not 0.0 <= real_fraction <= 1.0:
            return _fail("--real-fraction must be between 0 and 1 (0.05: 5% of the synthetic training images)")
        if a.real is not None and not (a.real / "images" / "train").is_dir():
            return _fail(f"--real {a.real}: no images/train folder (see `asmc-train --help`, real images)")
        config = TrainConfig(
            build=str(a.build),
            data=str(a.data or a.build / "dataset"),
            model=a.model,
            state_aware=a.state_aware,
            supcon=a.supcon,
            epochs=a.epochs,
            imgsz=a.imgsz,
            batch=a.batch,
            lr=a.lr,
            seed=a.seed,
            out=str(a.out),
            device=str(a.device),
            workers=a.workers,
            skip_prob=a.skip_prob,
            temperature=a.temperature,
            prev_self=a.prev_self,
            prev_none=a.prev_none,
            patience=a.patience,
            ultralytics={key: yaml.safe_load(value) for key, value in a.set},
            embedding=choice[0],
            unmodelled_false_alarm=choice[1],
            real=None if a.real is None else str(a.real),
            real_fraction=real_fraction,
        )
    quiet_settings()
    from ultralytics.nn.tasks import yaml_model_load

    try:
        yaml_model_load(config.model)  # the lookup the model build does: a path or a YAML shipped with ultralytics
    except FileNotFoundError:
        return _fail(f"no model YAML {config.model!r}: use e.g. yolov9c.yaml or yolov8n.yaml, or a path to a YAML")
    from .data import DatasetError
    from .export import export_run
    from .graph import TablesError
    from .trainer import StateTrainer

    overrides = config.overrides()
    if a.resume:
        overrides["resume"] = str(a.out / "weights" / "last.pt")
    started = time.time()
    try:
        trainer = StateTrainer(config, overrides)
        config.save()
        trainer.train()
    except (TablesError, DatasetError) as e:
        return _fail(str(e))
    seconds = time.time() - started
    summary = {"seconds": round(seconds, 1), "config": json.loads((config.out_dir / "asmc-train.json").read_text())}
    if not a.no_export:
        ckpt = trainer.best if trainer.best.exists() else trainer.last
        embedding = (Path(config.data), config.unmodelled_false_alarm) if config.embedding else None
        onnx_path, tables_path = export_run(
            config.out_dir, ckpt, config.build_dir, config.imgsz, config.build_id, embedding
        )
        summary.update(checkpoint=str(ckpt), onnx=str(onnx_path), tables=str(tables_path))
        print(
            f"asmc-train: wrote {onnx_path} (from {ckpt.name}) and {tables_path}\n"
            f"  run it:  asmc run --tables {tables_path} --model {onnx_path} FRAMES...",
            file=sys.stderr,
        )
    (config.out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(f"asmc-train: done in {seconds:.0f} s", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["export"]:
        return run_export(argv[1:])
    return run_train(argv)


if __name__ == "__main__":
    sys.exit(main())
