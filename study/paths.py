"""Where the study finds the checkout it runs from: resolved here once, used by every module of :mod:`study`.

The study is not installed; it runs from a checkout and reads that checkout's ``configs/`` (Hydra, the study
rows), ``train.py`` / ``eval.py`` (launched per cell) and ``checkpoints/`` (the committed benchmark VGGT).
``$ARGUS_REPO`` points it at another checkout. Result and output paths given on the command line stay
relative to the working directory, as for every tool of the project.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

__all__ = ["ENV", "checkpoints_dir", "config_dir", "eval_script", "repo_root", "train_script"]

ENV = "ARGUS_REPO"


@functools.lru_cache(maxsize=None)
def repo_root() -> Path:
    """The repository checkout: ``$ARGUS_REPO``, else the one holding this ``study/`` package."""
    env = os.environ.get(ENV)
    root = Path(env).expanduser().resolve() if env else Path(__file__).resolve().parent.parent
    if not (root / "configs" / "train.yaml").is_file():
        raise ValueError(f"{ENV} must name a checkout of the repository (with configs/train.yaml); got {str(root)!r}")
    return root


def config_dir() -> Path:
    """``<repo>/configs``: the Hydra configs train.py composes (and the study rows, ``configs/row/``)."""
    return repo_root() / "configs"


def train_script() -> Path:
    return repo_root() / "train.py"


def eval_script() -> Path:
    return repo_root() / "eval.py"


def checkpoints_dir() -> Path:
    """``<repo>/checkpoints``: committed model weights (``vggt_bench``)."""
    return repo_root() / "checkpoints"
