"""Policy checkpoints: format and config checks, weights; the writer, reader and RNG state are
:mod:`training.engine`'s (shared with the VGGT trainer), re-exported here.

A checkpoint is one ``torch.save`` dict (``format`` = :data:`CHECKPOINT_FORMAT`) with the model,
optimizer, scheduler and EMA states, the data position, every RNG the loop uses and the
``signature`` (policy / preprocess config, dims, image size) the head is rebuilt from. Files are
written to a temporary sibling, fsync'ed and renamed, so a crash never leaves a torn file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from argus.io import atomic_torch_save, atomic_write_text, json_hash  # noqa: F401 - writers re-exported: one implementation
from training import engine
from training.engine import rng_state, set_rng_state  # noqa: F401 - re-exported: the one implementation

__all__ = ["CHECKPOINT_FORMAT", "atomic_torch_save", "atomic_write_text", "check_reconstruction", "check_signature", "ema_pairs",
           "code_version", "config_hash", "load_checkpoint", "load_weights", "policy_state_dict", "reconstruction_identity",
           "rng_state", "set_rng_state"]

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


def frozen_prefixes(policy: nn.Module) -> list[str]:
    """State-dict prefixes of frozen reconstructions that their config rebuilds (their weights stay out
    of checkpoints: VGGT-1B would add ~5 GB to every one)."""
    from argus.reconstruction.base import Reconstruction

    return [f"{n}." for n, m in policy.named_modules() if isinstance(m, Reconstruction) and m.reloadable and n]


def policy_state_dict(policy: nn.Module, state_dict: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``state_dict`` (default ``policy.state_dict()``) without the frozen, rebuildable reconstruction of ``policy``
    (see :func:`frozen_prefixes`)."""
    skip = tuple(frozen_prefixes(policy))
    sd = policy.state_dict() if state_dict is None else state_dict
    return {k: v for k, v in sd.items() if not (skip and k.startswith(skip))}


def reconstruction_identity(policy: nn.Module) -> dict[str, Any] | None:
    """The identity (class, weights, hash) of the policy's reconstruction backend, if it has one."""
    from argus.reconstruction.base import Reconstruction

    recs = [m for m in policy.modules() if isinstance(m, Reconstruction)]
    return recs[0].identity() if recs else None


def ema_pairs(policy: nn.Module, shadow: Sequence[torch.Tensor], where: str) -> list[tuple[str, nn.Parameter, torch.Tensor]]:
    """``(name, parameter, shadow)`` for each trainable parameter of ``policy``, in order, with the EMA's shadow copy
    (train.py's EMA runs over exactly these). ValueError naming ``where`` when the counts or a shape differ."""
    named = [(n, p) for n, p in policy.named_parameters() if p.requires_grad]
    shadow = list(shadow)
    if len(shadow) != len(named):
        raise ValueError(f"{where}: EMA holds {len(shadow)} tensors for {len(named)} trainable parameters")
    for (n, p), s in zip(named, shadow):
        if s.shape != p.shape:
            raise ValueError(f"{where}: EMA tensor for {n} must be {list(p.shape)}; got {list(s.shape)}")
    return [(n, p, s) for (n, p), s in zip(named, shadow)]


def load_weights(policy: nn.Module, state: Mapping[str, Any], path: str | Path) -> None:
    """Load a checkpoint's weights; only the frozen reconstruction's (rebuilt from its config) may be absent."""
    try:
        missing, unexpected = policy.load_state_dict(state, strict=False)
    except RuntimeError as e:
        first = str(e).splitlines()[0:3]
        raise ValueError(f"checkpoint {path} does not fit this policy (another config?): {' '.join(first)}") from None
    skip = tuple(frozen_prefixes(policy))
    missing = [k for k in missing if not (skip and k.startswith(skip))]
    if missing or unexpected:
        shown = (missing + unexpected)[:4]
        raise ValueError(f"checkpoint {path} does not fit this policy (another config?): missing {len(missing)} keys, "
                         f"unexpected {len(unexpected)} (e.g. {shown})")


def check_reconstruction(stored: Mapping[str, Any] | None, policy: nn.Module, path: str | Path) -> None:
    """ValueError when the rebuilt reconstruction is not the one the checkpoint was trained with."""
    now = reconstruction_identity(policy)
    if stored is not None and now != stored:
        raise ValueError(f"checkpoint {path} was trained with the reconstruction {dict(stored)}, but its config now "
                         f"builds {now}: restore those weights (or retrain)")
