"""Normalisation statistics of a head: min / max of the state and of the actions it is trained on."""

from __future__ import annotations

from typing import Any

import numpy as np

from argus.schema import ACTION, STATE

__all__ = ["compute_stats", "episode_bounds"]


def episode_bounds(ep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame ``[start, end)`` of its episode, for an ``episode_index`` column whose episodes are
    contiguous (as in a LeRobot v3 dataset, or after a stable sort)."""
    ep = np.asarray(ep)
    change = np.flatnonzero(np.diff(ep)) + 1
    starts, ends = np.concatenate([[0], change]), np.concatenate([change, [len(ep)]])
    which = np.searchsorted(starts, np.arange(len(ep)), side="right") - 1
    return starts[which], ends[which]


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
