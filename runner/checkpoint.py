"""Training checkpoints of a policy: format and config checks (the weights utilities are :mod:`policies.weights`); the writer, reader and RNG state are
:mod:`training.engine`'s (shared with the VGGT trainer), re-exported here.

A checkpoint is one ``torch.save`` dict (``format`` = :data:`CHECKPOINT_FORMAT`) with the model,
optimizer, scheduler and EMA states, the data position, every RNG the loop uses and the
``signature`` (policy / preprocess config, dims, image size) the head is rebuilt from. Files are
written to a temporary sibling, fsync'ed and renamed, so a crash never leaves a torn file.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from argus.io import atomic_torch_save, atomic_write_text, json_hash  # noqa: F401 - writers re-exported: one implementation
from training import engine
from training.engine import rng_state, set_rng_state  # noqa: F401 - re-exported: the one implementation

__all__ = ["CHECKPOINT_FORMAT", "atomic_torch_save", "atomic_write_text", "check_signature", "code_version", "config_hash",
           "load_checkpoint", "rng_state", "set_rng_state"]

CHECKPOINT_FORMAT = "argus-policy-checkpoint/1"


# Where a run writes or how fast it goes, not what it learns: left out of config_hash.
_VOLATILE = ("paths", "output_dir", "progress", "resume", "checkpoint_path", "logger", "num_workers", "device",
             "torch_threads", "dist_timeout_min", "save_freq", "keep_freq", "log_freq", "eval_freq", "env", "final_eval", "debug", "method", "row", "value_checks")


def config_hash(config: Mapping[str, Any]) -> str:
    """Short sha256 of a training config without run-local entries (paths, logging, evaluation, dataset.root).

    Two runs with the same hash trained the same thing (same data generator, preprocessing, head,
    optimisation and seed); the study's results files record it.
    """
    c = {k: v for k, v in config.items() if k not in _VOLATILE}
    if isinstance(c.get("dataset"), Mapping):
        c["dataset"] = {k: v for k, v in c["dataset"].items() if k not in ("root", "repo_id", "in_memory")}
    return json_hash(c)


def code_version(repo: str | Path | None = None) -> str | None:
    """``git`` commit of the code that runs (``+dirty`` with uncommitted changes), or None outside a checkout."""
    import subprocess

    root = Path(repo) if repo is not None else Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return sha.stdout.strip() + ("+dirty" if dirty else "")


def _diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        for k in sorted(set(a) | set(b)):
            key = f"{prefix}.{k}" if prefix else str(k)
            if k not in a or k not in b:
                out.append(f"{key}: {a.get(k, '<missing>')!r} vs {b.get(k, '<missing>')!r}")
            else:
                out += _diff(a[k], b[k], key)
        return out
    return [] if a == b else [f"{prefix}: {a!r} vs {b!r}"]


def check_signature(stored: Mapping[str, Any], current: Mapping[str, Any], path: str | Path) -> None:
    """ValueError listing what differs between a checkpoint's config and the current one (compare the signatures
    through :func:`policies.base.with_policy_defaults` so that defaults left out equal defaults spelled out)."""
    diffs = _diff(stored, current)
    if diffs:
        shown = "; ".join(diffs[:6]) + (f"; ... ({len(diffs) - 6} more)" if len(diffs) > 6 else "")
        raise ValueError(f"checkpoint {path} was trained with another config (checkpoint vs now): {shown}. "
                         "Use the same policy/preprocess/dataset overrides, or a new output_dir.")


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and sanity-check a checkpoint file (ValueError with the reason if it is not one of ours)."""
    return engine.load_checkpoint(path, CHECKPOINT_FORMAT, "an ARGUS policy checkpoint", map_location)
