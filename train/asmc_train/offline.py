"""Keeps ultralytics from reaching the network or installing packages.

`asmc_train/__init__.py` calls `prepare_environment()` before anything imports ultralytics, because
ultralytics reads these variables at import time:

* `YOLO_OFFLINE=1`: its online check answers "offline" without a DNS lookup, which also turns off its
  analytics events and crash reports;
* `YOLO_AUTOINSTALL=false`: no `pip install` of a missing requirement;
* `YOLO_CONFIG_DIR`: a settings folder of our own (so the user's settings are neither read nor changed);
* no `ULTRALYTICS_API_KEY`: the Platform logging callback stays off.

`quiet_settings()` then turns off the settings that would start integrations or syncing. The remaining
downloads in ultralytics (pretrained weights, the AMP check's yolo26n.pt, the plotting font, datasets) are
avoided by what the trainer asks for: YAML models with `pretrained=False`, `amp=False`, `plots=False`,
and a data dict built without `check_det_dataset`.
"""

from __future__ import annotations

import os
from pathlib import Path


def config_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "asmc-train"


def prepare_environment() -> None:
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "false"
    os.environ["YOLO_CONFIG_DIR"] = str(config_dir())
    os.environ.pop("ULTRALYTICS_API_KEY", None)


def quiet_settings() -> None:
    from ultralytics.utils import SETTINGS

    off = {
        key: False
        for key in (
            "sync",
            "clearml",
            "comet",
            "dvc",
            "mlflow",
            "raytune",
            "tensorboard",
            "wandb",
            "vscode_msg",
            "openvino_msg",
        )
        if key in SETTINGS
    }
    if any(SETTINGS.get(k) != v for k, v in off.items()) or SETTINGS.get("api_key"):
        SETTINGS.update({**off, "api_key": ""})
