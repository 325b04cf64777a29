"""A head's weights: its state dict without the frozen, rebuildable reconstruction, the EMA's parameter pairs, a
strict load that names the file. Shared by LeRobot's ``save_pretrained`` / ``from_pretrained`` and the run machinery."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from argus.reconstruction.base import Reconstruction

__all__ = ["check_reconstruction", "ema_pairs", "frozen_prefixes", "load_weights", "policy_state_dict", "reconstruction_identity"]


def frozen_prefixes(policy: nn.Module) -> list[str]:
    """State-dict prefixes of frozen reconstructions that their config rebuilds (their weights stay out
    of checkpoints: VGGT-1B would add ~5 GB to every one)."""
    return [f"{n}." for n, m in policy.named_modules() if isinstance(m, Reconstruction) and m.reloadable and n]


def policy_state_dict(policy: nn.Module, state_dict: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``state_dict`` (default ``policy.state_dict()``) without the frozen, rebuildable reconstruction of ``policy``
    (see :func:`frozen_prefixes`)."""
    skip = tuple(frozen_prefixes(policy))
    sd = policy.state_dict() if state_dict is None else state_dict
    return {k: v for k, v in sd.items() if not (skip and k.startswith(skip))}


def reconstruction_identity(policy: nn.Module) -> dict[str, Any] | None:
    """The identity (class, weights, hash) of the policy's reconstruction backend, if it has one."""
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
