"""A train.py run as a LeRobot ``pretrained_model/`` folder, beside its ``checkpoints/``.

``<run>/pretrained_model/`` holds ``config.json`` (the head's config: hyper-parameters, the preprocessing's
Hydra node, features), ``model.safetensors`` (the EMA weights when the run keeps an EMA, which evaluation
uses by default; without the frozen reconstruction, rebuilt from the config) and the processor pipelines'
JSON / safetensors files. ``DiffusionPolicyHead.from_pretrained(dir)``, ``eval.py policy_path=<dir>``,
``lerobot-eval --policy.path=<dir>`` and ``lerobot-train --policy.path=<dir>`` load it.

The folder is written to a temporary sibling and swapped in with ``os.replace``, so a crash leaves the
previous complete folder (or, between the two renames, its ``.old`` sibling), never a torn one.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from torch import Tensor, nn

from policies.weights import ema_pairs, policy_state_dict

__all__ = ["ema_state_dict", "export_pretrained"]


def ema_state_dict(policy: nn.Module, ema: Any | None) -> dict[str, Tensor]:
    """The policy's state dict (frozen reconstruction left out) with its trainable parameters replaced by the
    EMA's shadow copies (the EMA of train.py runs over the trainable parameters, in order)."""
    sd = policy_state_dict(policy)
    if ema is not None:
        sd.update({n: s.detach() for n, _, s in ema_pairs(policy, ema.shadow_params, "ema")})
    return sd


def export_pretrained(policy: nn.Module, out_dir: str | Path, ema: Any | None = None) -> Path:
    """Write ``policy`` (EMA weights when ``ema`` is given) as a LeRobot ``pretrained_model`` folder at ``out_dir``."""
    from policies.base import ArgusPolicyMixin
    from policies.lerobot_pipeline import make_argus_pre_post_processors

    if not isinstance(policy, ArgusPolicyMixin):
        raise ValueError(f"policy must be an argus_dp / argus_dda head; got {type(policy).__name__}")
    if not isinstance(policy.config.preprocess, Mapping):  # a head built from a bare module cannot be rebuilt
        raise ValueError("policy.config.preprocess must hold the preprocessing's Hydra node (runner.build sets it); "
                         f"got {policy.config.preprocess!r}")
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    for p in (tmp, old):
        shutil.rmtree(p, ignore_errors=True)
    tmp.mkdir()
    try:
        policy.save_pretrained(tmp, state_dict=ema_state_dict(policy, ema))
        pre, post = make_argus_pre_post_processors(policy.config)
        pre.save_pretrained(tmp)
        post.save_pretrained(tmp)
        _fsync_tree(tmp)
        if out.exists():
            os.replace(out, old)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(old, ignore_errors=True)
    return out


def _fsync_tree(root: Path) -> None:
    for p in root.iterdir():
        with open(p, "rb") as f:
            os.fsync(f.fileno())
    fd = os.open(root, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
