"""Shared pieces of the policy heads: feature keys, view gathering, normalisation, obs batching.

Batches follow LeRobot: ``observation.images.<cam> [B, T, 3, H, W]``, ``observation.state [B, T, S]``,
``action [B, H, A]``, plus the project's calibration streams ``camera.<cam>.K [B, T, 9]`` and
``camera.<cam>.T_world_cam [B, T, 16]`` and depth ``observation.depth.<cam> [B, T, H, W]``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import Tensor, nn

from argus.schema import (  # noqa: F401 - the keys re-exported for the heads: one schema (argus.schema)
    ACTION, CAMERA_PREFIX, DEPTH_PREFIX, IMAGE_PREFIX, STATE, K_key, T_key, depth_key, image_key,
)


def _shape(x: Tensor) -> str:
    return "[" + ", ".join(str(s) for s in x.shape) + "]"


def require_keys(batch: Mapping[str, object], keys: Sequence[str], where: str) -> None:
    """ValueError naming the missing batch keys (and what is there)."""
    missing = [k for k in keys if k not in batch]
    if missing:
        have = sorted(k for k in batch if not k.endswith("_is_pad"))
        raise ValueError(f"{where}: batch is missing {missing}; got keys {have}")


def check_policy_batch(
    batch: Mapping[str, Tensor], n_obs_steps: int, horizon: int, state_dim: int, action_dim: int, need_action: bool, where: str
) -> None:
    """State ``[B, n_obs_steps, state_dim]`` (and action ``[B, horizon, action_dim]``) or a ValueError."""
    require_keys(batch, [STATE] + ([ACTION] if need_action else []), where)
    s = batch[STATE]
    if s.ndim != 3 or s.shape[1] != n_obs_steps or s.shape[2] != state_dim:
        raise ValueError(f"observation.state must be [B, n_obs_steps={n_obs_steps}, {state_dim}]; got {list(s.shape)}")
    if need_action:
        a = batch[ACTION]
        if a.ndim != 3 or a.shape[1] != horizon or a.shape[2] != action_dim:
            raise ValueError(f"action must be [B, horizon={horizon}, {action_dim}]; got {list(a.shape)}")


def gather_views(
    batch: Mapping[str, Tensor], cameras: Sequence[str], calibration: bool = True, depth: bool = False,
    where: str = "preprocess",
) -> dict[str, Tensor | None]:
    """Stack the per-camera streams of a ``[B, T, ...]`` batch.

    Returns ``images [B, T, V, 3, H, W]``, ``K [B, T, V, 3, 3]``, ``T_world_cam [B, T, V, 4, 4]`` and
    ``depth [B, T, V, H, W]`` (None unless requested).
    """
    keys = [image_key(c) for c in cameras]
    if calibration:
        keys += [K_key(c) for c in cameras] + [T_key(c) for c in cameras]
    if depth:
        keys += [depth_key(c) for c in cameras]
    require_keys(batch, keys, where)
    imgs = []
    for c in cameras:
        x = batch[image_key(c)]
        if not isinstance(x, Tensor) or x.ndim != 5 or x.shape[2] != 3:
            got = _shape(x) if isinstance(x, Tensor) else type(x).__name__
            raise ValueError(f"{image_key(c)} must be [B, T, 3, H, W] float in [0, 1]; got {got}")
        imgs.append(x)
    if len({tuple(x.shape) for x in imgs}) != 1:
        raise ValueError(f"{where}: all cameras must share one image size; got {[_shape(x) for x in imgs]}")
    out: dict[str, Tensor | None] = {"images": torch.stack(imgs, 2), "K": None, "T_world_cam": None, "depth": None}
    B, T = imgs[0].shape[:2]
    if calibration:
        for c in cameras:
            for k, n in ((K_key(c), 9), (T_key(c), 16)):
                v = batch[k]
                if v.shape != (B, T, n):
                    raise ValueError(f"{k} must be [B, T, {n}] = [{B}, {T}, {n}] (row-major); got {_shape(v)}")
        out["K"] = torch.stack([batch[K_key(c)].reshape(B, T, 3, 3) for c in cameras], 2).float()
        out["T_world_cam"] = torch.stack([batch[T_key(c)].reshape(B, T, 4, 4) for c in cameras], 2).float()
    if depth:
        H, W = imgs[0].shape[-2:]
        deps = []
        for c in cameras:
            v = batch[depth_key(c)]
            if v.ndim == 5 and v.shape[2] == 1:  # LeRobot depth maps come as [B, T, 1, H, W]
                v = v[:, :, 0]
            if v.shape != (B, T, H, W):
                raise ValueError(
                    f"{depth_key(c)} must be [B, T, H, W] (or [B, T, 1, H, W]) = [{B}, {T}, {H}, {W}] metres; got {_shape(v)}"
                )
            deps.append(v)
        out["depth"] = torch.stack(deps, 2).float()
    return out


class MinMaxNormalizer(nn.Module):
    """Affine map of a vector feature to [-1, 1] from its min / max (stored as buffers).

    Dimensions with max == min (e.g. a constant gripper) map to 0 and back.
    """

    def __init__(self, vmin: Tensor | np.ndarray | Sequence[float], vmax: Tensor | np.ndarray | Sequence[float], name: str):
        super().__init__()
        vmin = torch.as_tensor(np.asarray(vmin, dtype=np.float32)).flatten()
        vmax = torch.as_tensor(np.asarray(vmax, dtype=np.float32)).flatten()
        if vmin.shape != vmax.shape:
            raise ValueError(f"{name} stats: min and max must have the same shape; got {list(vmin.shape)} and {list(vmax.shape)}")
        self.name = name
        self.register_buffer("vmin", vmin)
        self.register_buffer("vmax", vmax)

    @property
    def dim(self) -> int:
        return int(self.vmin.numel())

    def _scale(self) -> Tensor:
        return (self.vmax - self.vmin).clamp(min=1e-6)

    def normalize(self, x: Tensor) -> Tensor:
        if x.shape[-1] != self.dim:
            raise ValueError(f"{self.name} must have {self.dim} values in its last dim; got {_shape(x)}")
        return (x - self.vmin) / self._scale() * 2 - 1

    def unnormalize(self, x: Tensor) -> Tensor:
        return (x + 1) / 2 * self._scale() + self.vmin


def to_float_image(x: Tensor, name: str) -> Tensor:
    """Accept ``[..., 3, H, W]`` float in [0, 1] or uint8 ``[..., H, W, 3]``; return float ``[..., 3, H, W]``."""
    if x.dtype == torch.uint8:
        if x.shape[-1] != 3:
            raise ValueError(f"{name}: uint8 images must be [..., H, W, 3]; got {_shape(x)}")
        return x.movedim(-1, -3).float() / 255.0
    if x.ndim < 3 or x.shape[-3] != 3:
        raise ValueError(f"{name} must be [..., 3, H, W] float in [0, 1] (or uint8 [..., H, W, 3]); got {_shape(x)}")
    return x.float()


def obs_to_batch(obs: Mapping[str, object], device: torch.device) -> dict[str, Tensor]:
    """One environment observation (unbatched numpy/tensors, or batched ``[B, ...]``) -> ``[B, ...]`` tensors.

    Images may be uint8 ``[H, W, 3]`` / ``[B, H, W, 3]`` or float ``[3, H, W]`` / ``[B, 3, H, W]``;
    ``camera.*`` may be flat ``(16,)`` / ``(9,)`` or matrices. Non-tensor entries (task strings) are dropped.
    """
    out: dict[str, Tensor] = {}
    for k, v in obs.items():
        if k.endswith("_is_pad") or isinstance(v, str) or (isinstance(v, (list, tuple)) and v and isinstance(v[0], str)):
            continue
        if k != STATE and not k.startswith((IMAGE_PREFIX, CAMERA_PREFIX, DEPTH_PREFIX)):  # e.g. a LeRobot batch's info / reward
            continue
        t = torch.as_tensor(np.asarray(v)) if not isinstance(v, Tensor) else v
        if k.startswith(IMAGE_PREFIX):
            t = to_float_image(t, k)
            if t.ndim == 3:
                t = t[None]
        elif k.startswith(CAMERA_PREFIX):
            n = 16 if k.endswith("T_world_cam") else 9
            if t.numel() == n:
                t = t.reshape(1, n)
            else:
                t = t.reshape(-1, n)
        elif k.startswith(DEPTH_PREFIX):
            if t.ndim == 2:  # [H, W]
                t = t[None]
            elif t.ndim == 4 and t.shape[1] == 1:  # [B, 1, H, W] (LeRobot depth maps)
                t = t[:, 0]
        elif k == STATE:
            if t.ndim == 1:
                t = t[None]
        else:
            continue
        out[k] = t.to(device=device, dtype=torch.float32)
    return out


def row_noise(generators: Sequence[torch.Generator], shape: Sequence[int], like: Tensor) -> Tensor:
    """``[B, *shape]`` standard normal noise, row i from ``generators[i]`` (CPU), on ``like``'s device/dtype."""
    if len(generators) != like.shape[0]:
        raise ValueError(f"reset(seeds=...) gave {len(generators)} seeds but the batch has {like.shape[0]} rows")
    return torch.stack([torch.randn(tuple(shape), generator=g) for g in generators]).to(like.device, like.dtype)
