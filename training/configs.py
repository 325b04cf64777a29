"""Where the project's Hydra configs live: the one :func:`config_dir` every entry point and tool uses (train.py's
schemas, the heads' presets, the VGGT trainer, the study, the performance scripts)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CONFIG_DIR_ENV", "config_dir"]

CONFIG_DIR_ENV = "ARGUS_CONFIG_DIR"


def config_dir() -> Path:
    """The Hydra config directory: ``$ARGUS_CONFIG_DIR``, else ``configs/`` of this checkout, else of the cwd."""
    env = os.environ.get(CONFIG_DIR_ENV)
    for c in (env, Path(__file__).resolve().parents[1] / "configs", Path.cwd() / "configs"):
        if c and (Path(c) / "train.yaml").is_file():
            return Path(c)
    where = f"{CONFIG_DIR_ENV}={env!r} has no train.yaml" if env else "no configs/train.yaml beside the package or in the cwd"
    raise ValueError(f"the project's configs were not found ({where}): run from the repository root or set "
                     f"{CONFIG_DIR_ENV}=<checkout>/configs")
