"""Build heads from configs and datasets: delta timestamps, normalisation stats, the policy itself."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.common import ACTION, STATE, K_key, T_key, depth_key, image_key
from policies.data import episode_bounds
from policies.preprocess import Preprocess

__all__ = ["delta_timestamps", "compute_stats", "make_policy", "dataset_image_size"]


def delta_timestamps(config: Any, preprocess: Preprocess, fps: int, features: Mapping[str, object]) -> dict[str, list[float]]:
    """LeRobot ``delta_timestamps`` for a head: every observation stream the preprocessing reads at
    the head's observation steps, and the action chunk."""
    obs = [i / fps for i in config.observation_delta_indices]
    keys = [STATE] + preprocess.required_features()
    # Optional streams a head may use when present (e.g. DDA reads depth if the dataset has it).
    for c in preprocess.cameras:
        for k in (K_key(c), T_key(c)) + ((depth_key(c),) if getattr(config, "uses_depth", False) else ()):
            if k in features and k not in keys:
                keys.append(k)
    out = {k: obs for k in keys}
    out[ACTION] = [i / fps for i in config.action_delta_indices]
    return out


def compute_stats(dataset: Any, config: Any) -> dict[str, dict[str, np.ndarray]]:
    """Min / max of ``observation.state`` and of the actions the head is trained on.

    Absolute actions use the dataset's stored stats; relative actions (``action - state`` on the
    configured dims, over every chunk the dataset yields, episode edges padded as LeRobot pads)
    are computed from the parquet columns, vectorised.
    """
    st = dataset.meta.stats
    out = {STATE: {"min": np.asarray(st[STATE]["min"]), "max": np.asarray(st[STATE]["max"])},
           ACTION: {"min": np.asarray(st[ACTION]["min"]), "max": np.asarray(st[ACTION]["max"])}}
    if getattr(config, "action_mode", "absolute") != "relative":
        return out
    cols = dataset.hf_dataset.select_columns([ACTION, STATE, "episode_index"]).with_format("numpy")[:]
    act = np.stack(cols[ACTION]).astype(np.float64)
    state = np.stack(cols[STATE]).astype(np.float64)
    ep = np.asarray(cols["episode_index"])
    order = np.argsort(ep, kind="stable")
    act, state, ep = act[order], state[order], ep[order]
    s, e = episode_bounds(ep)
    i = np.arange(len(ep))
    ref = np.zeros_like(act)
    a_dims = list(config.relative_action_dims)
    s_dims = list(config.relative_state_dims or config.relative_action_dims)
    ref[:, a_dims] = state[:, s_dims]
    lo, hi = np.full(act.shape[1], np.inf), np.full(act.shape[1], -np.inf)
    for k in config.action_delta_indices:
        j = np.clip(i + k, s, e - 1)
        rel = act[j] - ref
        lo, hi = np.minimum(lo, rel.min(0)), np.maximum(hi, rel.max(0))
    out[ACTION] = {"min": lo.astype(np.float32), "max": hi.astype(np.float32)}
    return out


def dataset_image_size(features: Mapping[str, Mapping[str, Any]], cameras: list[str]) -> tuple[int, int]:
    """``(H, W)`` of the cameras' images from LeRobot feature specs (``(H, W, 3)`` or ``(3, H, W)``)."""
    sizes = set()
    for c in cameras:
        k = image_key(c)
        if k not in features:
            raise ValueError(f"dataset.cameras lists {c!r} but the dataset has no {k}; cameras in it: "
                             f"{sorted(x.removeprefix('observation.images.') for x in features if x.startswith('observation.images.'))}")
        shp = tuple(features[k]["shape"])
        sizes.add(shp[:2] if shp[-1] in (1, 3) else shp[1:])
    if len(sizes) != 1:
        raise ValueError(f"all dataset.cameras must share one image size; got {sorted(sizes)}")
    return tuple(int(x) for x in sizes.pop())  # type: ignore[return-value]


def make_policy(config: Any, preprocess: Preprocess, state_dim: int, action_dim: int, image_size: tuple[int, int],
                stats: Mapping[str, Mapping[str, object]] | None = None) -> nn.Module:
    """Head for ``config`` (a :class:`~policies.dp.DPConfig` or :class:`~policies.dda.DDAConfig`) from parts already
    built: a LeRobot policy (``argus_dp`` / ``argus_dda``) whose config then records the dims (set
    ``config.preprocess`` to the preprocessing's Hydra node, as :func:`policies.build.build` does, for it to be
    rebuilt from the config alone). ``DiffusionPolicyHead(config)`` builds everything from a complete config."""
    name = getattr(config, "name", None)
    if name == "dp":
        from policies.dp import DiffusionPolicyHead

        return DiffusionPolicyHead(config, preprocess, state_dim, action_dim, image_size, stats)
    if name == "dda":
        from policies.dda import DiffuserActorHead

        return DiffuserActorHead(config, preprocess, state_dim, action_dim, image_size, stats)
    raise ValueError(f"policy config must be a DPConfig or DDAConfig (name 'dp' / 'dda'); got {type(config).__name__}")


def batch_to_device(batch: Mapping[str, Any], device: torch.device) -> dict[str, Any]:
    """Tensors to ``device`` (non-blocking), others as they are; depth ``[B, T, 1, H, W]`` -> ``[B, T, H, W]``."""
    out = {}
    for k, v in batch.items():
        if isinstance(v, torch.Tensor):
            if k.startswith("observation.depth.") and v.ndim == 5 and v.shape[2] == 1:
                v = v[:, :, 0]
            v = v.to(device, non_blocking=True)
        out[k] = v
    return out
