"""Where the study finds things: the checkout it runs from, its tasks, and where a cell's results file lives.

The study is not installed; it runs from a checkout and reads that checkout's ``configs/`` (Hydra, the study
rows), ``train.py`` / ``eval.py`` (launched per cell) and ``checkpoints/`` (the committed benchmark VGGT). The
checkout is the one holding :func:`training.configs.config_dir` (``$ARGUS_CONFIG_DIR`` points it at another: the
project's one environment variable for it). Result and output paths given on the command line stay relative to the
working directory, as for every tool of the project.
"""

from __future__ import annotations

import functools
from pathlib import Path

from argus_bench import benchmark_of
from training.configs import config_dir

__all__ = ["FAULTS_DIR", "STUDY_TASKS", "benchmark_dir", "cell_path", "checkpoints_dir", "config_dir", "eval_script", "fault_levels",
           "fault_path", "repo_root", "train_script"]


def repo_root() -> Path:
    """The repository checkout: the folder holding :func:`config_dir`."""
    return config_dir().parent


def train_script() -> Path:
    return repo_root() / "train.py"


def eval_script() -> Path:
    return repo_root() / "eval.py"


def checkpoints_dir() -> Path:
    """``<repo>/checkpoints``: committed model weights (``vggt_bench``)."""
    return repo_root() / "checkpoints"

STUDY_TASKS: dict[str, tuple[str, ...]] = {
    "tabletop": ("pick_place",),
    "metaworld": ("pick-place-v3", "peg-insert-side-v3", "shelf-place-v3", "pick-place-wall-v3", "push-v3"),
}
"""The viewpoint study's tasks per benchmark: what ``python -m study run benchmark=<b>`` trains unless told
``tasks=``, and the rows of the benchmark's figures."""


def benchmark_dir(task: str) -> Path:
    """The study's folder of ``task``'s benchmark: ``.`` for the tabletop (the first benchmark, at the top of
    ``results/`` and ``outputs/study/``), ``metaworld`` for Meta-World's tasks (ValueError for an unknown task)."""
    bench = benchmark_of(str(task))
    return Path(".") if bench == "tabletop" else Path(bench)


def cell_path(results_dir: str | Path, task: str, regime: str, method: str, seed: int) -> Path:
    """Where the study keeps one cell's evaluation: ``<results_dir>/[<benchmark>/]<task>/<regime>/<method>/seed<S>.json``
    (:func:`benchmark_dir`: ``results/pick_place/...``, ``results/metaworld/pick-place-v3/...``)."""
    for name, v in (("task", task), ("regime", regime), ("method", method)):
        if not v or "/" in str(v) or str(v).startswith("."):
            raise ValueError(f"{name} must be a plain name (no '/'); got {v!r}")
    if int(seed) < 0:
        raise ValueError(f"seed must be >= 0; got {seed}")
    return Path(results_dir) / benchmark_dir(task) / str(task) / str(regime) / str(method) / f"seed{int(seed)}.json"


FAULTS_DIR = "faults"
"""The fault sweep's folder under ``results/`` (``python -m study faults``: :mod:`study.faults`)."""


def fault_path(results_dir: str | Path, task: str, regime: str, method: str, seed: int, fault: str, level: int) -> Path:
    """One fault-sweep file: ``<results_dir>/faults/[<benchmark>/]<task>/<regime>/<method>/seed<S>/<fault>_<level>.json``
    (:func:`cell_path`'s folders; ``none_0.json``: the clean run)."""
    if not str(fault).isalpha() or int(level) < 0:
        raise ValueError(f"fault must be a fault's name and level >= 0; got {fault!r}, {level!r}")
    return cell_path(Path(results_dir) / FAULTS_DIR, task, regime, method, seed).with_suffix("") / f"{fault}_{int(level)}.json"


@functools.lru_cache(maxsize=None)
def fault_levels(name: str) -> int:
    """How many levels ``configs/fault/<name>.yaml`` lists under ``severities`` (levels 1..n; level 0 = clean)."""
    from omegaconf import OmegaConf

    from argus_bench.faults import FAULTS

    if name not in FAULTS:
        raise ValueError(f"faults must be among {[f for f in FAULTS if f != 'none']}; got {name!r}")
    return len(OmegaConf.load(config_dir() / "fault" / f"{name}.yaml").get("severities") or [])
