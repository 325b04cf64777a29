"""The policy checkpoints of ``train.py``: format, atomic writers, the run's provenance and the resume check.

A checkpoint is one ``torch.save`` dict (``format`` = :data:`CHECKPOINT_FORMAT`) with the model,
optimizer, scheduler and EMA states, the data position, every RNG the loop uses and the head's
LeRobot config as a dict (``policy_config``: what ``config.json`` of an exported ``pretrained_model``
holds, the preprocessing's node and the dims included). :func:`save_training_checkpoint` writes it
(every save of the loop), :func:`policy_from_checkpoint` rebuilds the head from it through its policy
class (resume checks, ``eval.py``, the probes). Files are written to a temporary sibling, fsync'ed and
renamed, so a crash never leaves a torn file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from argus.io import atomic_torch_save, atomic_write_text, json_hash  # noqa: F401 - writers re-exported: one implementation
from policies.base import config_dict, config_from_dict, policy_class
from policies.weights import check_reconstruction, ema_pairs, load_weights, policy_state_dict, reconstruction_identity
from training import engine
from training.engine import EMA, rng_state, set_rng_state, training_state  # noqa: F401 - re-exported: the one implementation

__all__ = ["CHECKPOINT_FORMAT", "LoopState", "RunRecord", "atomic_torch_save", "atomic_write_text", "check_policy_config",
           "code_version", "config_hash", "load_checkpoint", "policy_from_checkpoint", "rng_state", "save_training_checkpoint",
           "set_rng_state"]

CHECKPOINT_FORMAT = "argus-policy-checkpoint/2"
OLDER_FORMATS = ("argus-policy-checkpoint/1",)
"""Formats of earlier versions (/1 described the head by a ``signature`` of Hydra nodes and dims): refused by name."""

#: LeRobot config fields that say where a head runs or is published, not what it is: left out of the resume check
_PLACE_FIELDS = ("device", "push_to_hub", "repo_id", "private", "tags", "license", "pretrained_path", "pretrained_revision")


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


def check_policy_config(stored: Mapping[str, Any], current: Mapping[str, Any], path: str | Path) -> None:
    """ValueError listing the keys (``policy.<field>``) in which a checkpoint's head config (:func:`config_dict`)
    differs from the one the current run builds; where the head runs (``device``, hub fields) is not compared."""
    a, b = ({k: v for k, v in d.items() if k not in _PLACE_FIELDS} for d in (stored, current))
    diffs = _diff(a, b, "policy")
    if diffs:
        shown = "; ".join(diffs[:6]) + (f"; ... ({len(diffs) - 6} more)" if len(diffs) > 6 else "")
        raise ValueError(f"checkpoint {path} was trained with another config (checkpoint vs now): {shown}. "
                         "Use the same policy/preprocess/dataset overrides, or a new output_dir.")


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read and sanity-check a checkpoint file (ValueError with the reason if it is not one of ours, or was written
    by an older version of this code)."""
    ckpt = engine.read_checkpoint(path, map_location)
    if isinstance(ckpt, dict) and ckpt.get("format") in OLDER_FORMATS:
        commit = ckpt.get("commit")
        raise ValueError(f"checkpoint {path} was written by an older version of this code (format {ckpt['format']!r}; "
                         f"this one reads {CHECKPOINT_FORMAT!r}): retrain it, or check out the commit that wrote it"
                         f"{f' ({commit})' if commit else ''} to evaluate it")
    return engine.check_format(ckpt, path, CHECKPOINT_FORMAT, "an ARGUS policy checkpoint")


def policy_from_checkpoint(ckpt: Mapping[str, Any], path: str | Path, use_ema: bool = False) -> nn.Module:
    """The head a checkpoint holds, rebuilt as LeRobot rebuilds a ``pretrained_model``: its stored config through its
    policy class (``policy_class(config)(config)``), the reconstruction checked against the one it was trained
    with, the weights (the EMA's with ``use_ema`` when the run kept one) loaded. In train mode, on the CPU."""
    config = config_from_dict(ckpt["policy_config"], f"checkpoint {path}: policy_config")
    policy = policy_class(config)(config)
    check_reconstruction(ckpt.get("reconstruction"), policy, path)
    load_weights(policy, ckpt["model"], path)
    if use_ema and ckpt.get("ema") is not None:
        with torch.no_grad():
            for _, p, s in ema_pairs(policy, ckpt["ema"]["shadow_params"], f"checkpoint {path}"):
                p.copy_(s)
    return policy


@dataclass
class LoopState:
    """Where the training loop is: optimizer ``step`` s done, the data position (``epoch``, the next
    ``batch_in_epoch``) and ``train_seconds``, the wall time in the loop over this and earlier (resumed) segments."""

    step: int = 0
    epoch: int = 0
    batch_in_epoch: int = 0
    train_seconds: float = 0.0


@dataclass
class RunRecord:
    """What a checkpoint records of its run besides the training state: the composed train ``config`` (resolved,
    plain), the ``commit`` that began it and whether anything else ran (``dirty``), the logger's ``run_id``, the
    dataset's frame count and the global batch (``batch_size`` x ``world_size``)."""

    config: dict[str, Any]
    commit: str | None
    dirty: bool
    dataset_frames: int
    batch_size: int
    world_size: int = 1
    run_id: str | None = None


def save_training_checkpoint(path: str | Path, policy: nn.Module, optimizer: torch.optim.Optimizer, scheduler: Any,
                             ema: EMA | None, state: LoopState, record: RunRecord,
                             rng_per_rank: Sequence[Mapping[str, Any]] | None = None, keep: str | Path | None = None) -> Path:
    """Write the exact-resume checkpoint of ``policy`` (unwrapped) at ``state`` to ``path``, atomically.

    ``rng_per_rank``: every rank's :func:`rng_state` under DDP (None: this process's alone). ``keep``: also write a
    copy for evaluation only (learning curves) there, without optimizer, scheduler and RNG state."""
    ck = {
        "format": CHECKPOINT_FORMAT,
        **training_state(state.step, state.epoch, state.batch_in_epoch, policy_state_dict(policy), optimizer, scheduler, ema),
        "policy_config": config_dict(policy.config), "reconstruction": reconstruction_identity(policy),
        "config": record.config, "run_id": record.run_id, "train_seconds": float(state.train_seconds),
        "commit": record.commit, "dirty": record.dirty, "config_hash": config_hash(record.config),
        "dataset_frames": record.dataset_frames, "samples_seen": state.step * record.batch_size * record.world_size,
    }
    if rng_per_rank is not None:  # DDP: a single process's checkpoint has neither (WORLD_SIZE 1 when read)
        ck.update(world_size=record.world_size, rng_per_rank=list(rng_per_rank))
    atomic_torch_save(ck, path)
    if keep is not None:
        atomic_torch_save({k: v for k, v in ck.items() if k not in ("optimizer", "scheduler", "rng", "rng_per_rank")}, keep)
    return Path(path)
