"""A run's dataset: made explicitly (:func:`ensure_dataset`), then opened (:func:`open_dataset_meta`, no side effect).

A dataset config names a ``root`` and, for data the project writes itself, how to make it (``generate``: a benchmark's
demonstrations, ``kind: tabletop | metaworld``, or the ray-cast table, ``kind: synthetic``). Its own ``default_root``
is generated when missing (so ``python train.py`` works on a fresh clone); a root the user names must exist unless
``dataset.generate_missing=true`` also asks for it, otherwise the error names the path and the command that makes it.
The config's own root, when it exists but was generated otherwise than ``generate`` asks, is refused (a stale root
would train silently); a root the user names is taken as it is (its ``meta/argus_bench.json`` records how it was made).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

from argus_bench.generate import BENCHMARKS
from argus_bench.raycast import make_synthetic_dataset

__all__ = ["BENCHMARK_KINDS", "check_generated", "ensure_dataset", "generate_command", "open_dataset_meta"]

log = logging.getLogger("argus.train")

BENCHMARK_KINDS = ("tabletop", "metaworld")
"""``dataset.generate.kind`` values written by a benchmark (:data:`argus_bench.generate.BENCHMARKS`)."""


def _exists(root: Path) -> bool:
    return (root / "meta" / "info.json").is_file()


def generate_command(dcfg: Any) -> str:
    """The command that writes ``dataset.root`` as ``dataset.generate`` describes (or the config's hint)."""
    gen = dcfg.get("generate")
    if gen is not None and gen.get("kind") in BENCHMARK_KINDS:
        bench = "" if gen.kind == "tabletop" else f" benchmark={gen.kind}"
        return (f"python -m argus_bench.generate{bench} task={dcfg.task} regime={dcfg.regime} episodes={int(gen.episodes)} "
                f"image_size={int(gen.image_size)} seed={int(gen.get('seed', 0))} root={dcfg.root}")
    if gen is not None and gen.get("kind") == "synthetic":
        return f"python -m argus_bench.raycast root={dcfg.root} episodes={int(gen.episodes)} steps={int(gen.steps)}"
    return str(dcfg.get("hint") or "python -m argus_bench.generate task=<task> regime=<fixed|diverse> episodes=<N> root=<dir>")


def _own_root(dcfg: Any, root: Path) -> bool:
    """Whether ``root`` is the config's own (``default_root``), or generation was asked for (``generate_missing=true``)."""
    return dcfg.get("generate_missing", "auto") is True or (
        dcfg.get("default_root") is not None and Path(str(dcfg.default_root)) == root)


def ensure_dataset(dcfg: Any) -> Path:
    """Generate ``dataset.root`` when it is missing and may be generated (see the module doc); returns the root.

    ValueError naming the root and the command that makes it when it may not; :func:`check_generated` on one that exists.
    """
    root = Path(str(dcfg.root))
    mode = dcfg.get("generate_missing", "auto")
    if mode not in ("auto", True, False):
        raise ValueError(f"dataset.generate_missing must be auto, true or false; got {mode!r}")
    if _exists(root):
        if _own_root(dcfg, root):
            check_generated(dcfg, root)
        return root
    gen = dcfg.get("generate")
    if gen is None or mode is False or not _own_root(dcfg, root):
        why = ("no such dataset" if gen is None or mode is False else
               "a root you name is not generated unless you also pass dataset.generate_missing=true")
        raise ValueError(f"dataset.root must be a LeRobot dataset; got {str(root)!r} ({why}). Write it with: "
                         f"{generate_command(dcfg)}")
    if gen.get("kind") in BENCHMARK_KINDS:
        bench = BENCHMARKS[gen.kind]()
        log.info("generating %d %s %s/%s demonstrations at %d px in %s", int(gen.episodes), gen.kind, dcfg.task, dcfg.regime,
                 int(gen.image_size), root)
        bench.generate(bench.config(task=str(dcfg.task), regime=str(dcfg.regime), episodes=int(gen.episodes), root=str(root),
                                    repo_id=str(dcfg.repo_id), seed=int(gen.get("seed", 0)), image_size=int(gen.image_size)))
    elif gen.get("kind", "synthetic") == "synthetic":
        log.info("generating synthetic dataset at %s", root)
        make_synthetic_dataset(root, episodes=int(gen.episodes), steps=int(gen.steps), image_size=tuple(gen.image_size),
                               cameras=tuple(dcfg.cameras), regime=str(dcfg.get("regime", "fixed")), seed=int(gen.seed),
                               repo_id=str(dcfg.repo_id))
    else:
        raise ValueError(f"dataset.generate.kind must be one of {[*BENCHMARK_KINDS, 'synthetic']}; got {gen.get('kind')!r}")
    return root


def open_dataset_meta(dcfg: Any) -> LeRobotDatasetMetadata:
    """The metadata of ``dataset.root`` (which must exist: :func:`ensure_dataset` makes it)."""
    root = Path(str(dcfg.root))
    if not _exists(root):
        raise ValueError(f"dataset.root must be a LeRobot dataset; got {str(root)!r} (no meta/info.json). Write it with: "
                         f"{generate_command(dcfg)}")
    if _own_root(dcfg, root):
        check_generated(dcfg, root)
    return LeRobotDatasetMetadata(str(dcfg.repo_id), root=root)


def check_generated(dcfg: Any, root: Path) -> None:
    """ValueError when ``root`` holds a benchmark dataset generated otherwise than ``dataset.generate`` asks
    (another task, regime, demonstration count, seed or image size): a stale root would train silently on it."""
    gen = dcfg.get("generate")
    meta = root / "meta" / "argus_bench.json"
    if gen is None or gen.get("kind") not in BENCHMARK_KINDS or not meta.is_file():
        return
    have = json.loads(meta.read_text()).get("config", {})
    want = {"task": str(dcfg.task), "regime": str(dcfg.regime), "episodes": int(gen.episodes),
            "seed": int(gen.get("seed", 0)), "image_size": int(gen.image_size)}
    diff = {k: (have.get(k), v) for k, v in want.items() if k in have and have.get(k) != v}
    if diff:
        raise ValueError(f"dataset.root {str(root)!r} was generated with "
                         + ", ".join(f"{k}={a!r}" for k, (a, _) in diff.items()) + "; the config asks for "
                         + ", ".join(f"{k}={b!r}" for k, (_, b) in diff.items())
                         + "; to train on it as it is, pass " + " ".join(f"{_KEYS[k]}={a}" for k, (a, _) in diff.items())
                         + " (or point dataset.root elsewhere, or delete it to regenerate)")


_KEYS = {"task": "dataset.task", "regime": "dataset.regime", "episodes": "dataset.generate.episodes",
         "seed": "dataset.generate.seed", "image_size": "dataset.generate.image_size"}
"""The override that sets each generation parameter (named in :func:`check_generated`'s error)."""
