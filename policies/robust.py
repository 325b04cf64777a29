"""The fault-robust ARGUS row (``row=dp_argus_robust``): DP + ARGUS trained with the faults as augmentation.

:class:`RobustArgusPreprocess` is :class:`~policies.preprocess.ArgusPreprocess` whose training batches first meet
the evaluation's faults (:mod:`argus_bench.faults`, the same torch functions): each (sample, camera) pose bumped by
one of the ``extrinsic`` levels (:func:`~argus_bench.faults.perturb_poses`, one bump for all the sample's
observation steps, as a bumped camera is), and each sample's depth through the depth sensor at one of the ``depth``
levels (:func:`~argus_bench.faults.corrupt_depth`). The layer then renders the corrupted input online (a frame's
view is no longer a function of the frame: ``precompute_views=false``). In eval mode it is ArgusPreprocess exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor, nn

from argus.schema import K_key, T_key, depth_key
from argus_bench.faults import DepthSensor, corrupt_depth, perturb_poses
from policies.preprocess import PRECOMPUTED_VIEWS, ArgusPreprocess

__all__ = ["FaultAugment", "RobustArgusPreprocess"]


def _levels(levels: Sequence[Mapping[str, Any]], keys: tuple[str, ...], name: str) -> Tensor:
    """``[L, len(keys)]`` float64 from config entries (ValueError naming ``preprocess.augment.<name>``)."""
    rows = []
    for i, e in enumerate(levels or []):
        if not isinstance(e, Mapping) or sorted(e) != sorted(keys):
            raise ValueError(f"preprocess.augment.{name}[{i}] must map exactly {list(keys)}; got {e!r}")
        vals = [e[k] for k in keys]
        if not all(not isinstance(v, bool) and isinstance(v, (int, float)) and 0 <= v < math.inf for v in vals):
            raise ValueError(f"preprocess.augment.{name}[{i}] must hold non-negative numbers; got {e!r}")
        rows.append([float(v) for v in vals])
    return torch.tensor(rows, dtype=torch.float64).reshape(-1, len(keys))


@dataclass
class FaultAugment:
    """The training-time faults of ``dp_argus_robust`` (``preprocess.augment``).

    Attributes:
        p_extrinsic: probability that a (sample, camera) is bumped; ``extrinsic``: its levels, each
            ``{translation_cm, rotation_deg}`` (configs/fault/extrinsic.yaml's form), one drawn uniformly per bump.
        p_depth: probability that a (sample, camera)'s depth goes through the sensor; ``depth``: its levels, each
            ``{noise, holes}`` (configs/fault/depth.yaml's form); ``sensor``: :class:`~argus_bench.faults.DepthSensor`.
    """

    p_extrinsic: float = 0.0
    extrinsic: list = field(default_factory=list)
    p_depth: float = 0.0
    depth: list = field(default_factory=list)
    sensor: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for k in ("p_extrinsic", "p_depth"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"preprocess.augment.{k} must be a probability in [0, 1]; got {v!r}")
        self.extrinsic_levels = _levels(self.extrinsic, ("translation_cm", "rotation_deg"), "extrinsic")
        self.depth_levels = _levels(self.depth, ("noise", "holes"), "depth")
        for k, n in (("extrinsic", self.extrinsic_levels), ("depth", self.depth_levels)):
            if getattr(self, f"p_{k}") > 0 and not len(n):
                raise ValueError(f"preprocess.augment.{k} must list at least one level when p_{k} > 0; got none")
        if bool((self.depth_levels[:, 1:] > 1).any()) if len(self.depth_levels) else False:
            raise ValueError("preprocess.augment.depth holes must be fractions in [0, 1]")
        self.sensor_model = DepthSensor(**dict(self.sensor or {}))

    @property
    def active(self) -> bool:
        return self.p_extrinsic > 0 or self.p_depth > 0

    def _pick(self, levels: Tensor, p: float, n: int, like: Tensor) -> tuple[Tensor, Tensor]:
        """Per row (``n``): whether it is augmented ``[n]`` bool and its level's values ``[n, k]``."""
        do = torch.rand(n, device=like.device) < p
        idx = torch.randint(len(levels), (n,), device=like.device)
        return do, levels.to(like.device, like.dtype)[idx] * do[:, None]

    def __call__(self, batch: Mapping[str, Tensor], cameras: Sequence[str]) -> dict[str, Tensor]:
        """A copy of ``batch`` (``[B, T, ...]`` streams) with its cameras' ``T_world_cam`` and depth corrupted."""
        out = dict(batch)
        for c in cameras:
            if self.p_extrinsic > 0:
                T = batch[T_key(c)]  # [B, T, 16]
                B, Tn = T.shape[:2]
                M = T.reshape(B, Tn, 4, 4).double()
                do, lv = self._pick(self.extrinsic_levels, self.p_extrinsic, B, M)
                M0 = M[:, 0]
                M1 = perturb_poses(M0, lv[:, 1] * math.pi / 180, lv[:, 0] / 100)  # the device's global RNG
                D = M1[:, :3, :3] @ M0[:, :3, :3].transpose(-1, -2)  # the bump, applied to every step of the sample
                moved = M.clone()
                moved[..., :3, :3] = D[:, None] @ M[..., :3, :3]
                moved[..., :3, 3] = M[..., :3, 3] + (M1[:, :3, 3] - M0[:, :3, 3])[:, None]
                moved = torch.where(do[:, None, None, None], moved, M)
                out[T_key(c)] = moved.reshape(B, Tn, 16).to(T.dtype)
            if self.p_depth > 0 and depth_key(c) in batch:
                d = batch[depth_key(c)]
                dd = d[:, :, 0] if d.ndim == 5 else d  # [B, T, H, W]
                B, Tn, H, W = dd.shape
                do, lv = self._pick(self.depth_levels, self.p_depth, B, dd)
                K = batch[K_key(c)].reshape(B, Tn, 3, 3).to(dd.dtype)
                rep = lambda x: x[:, None].expand(B, Tn).reshape(-1)  # noqa: E731 - one level per sample, all steps
                noisy = corrupt_depth(dd.reshape(-1, H, W), K.reshape(-1, 3, 3), rep(lv[:, 0]), rep(lv[:, 1]), self.sensor_model)
                noisy = torch.where(do[:, None, None, None], noisy.view(B, Tn, H, W), dd)
                out[depth_key(c)] = noisy[:, :, None] if d.ndim == 5 else noisy
        return out


class RobustArgusPreprocess(ArgusPreprocess):
    """:class:`~policies.preprocess.ArgusPreprocess` with :class:`FaultAugment` on its training batches.

    Args: those of ArgusPreprocess, and ``augment`` (a mapping of :class:`FaultAugment`'s fields). In eval mode, or
    with every probability 0, it is ArgusPreprocess exactly.
    """

    @property
    def augments(self) -> bool:
        return True

    def __init__(self, layer: nn.Module, cameras: Sequence[str], augment: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(layer, cameras, **kwargs)
        aug = dict(augment or {})
        unknown = sorted(set(aug) - set(FaultAugment.__dataclass_fields__))
        if unknown:
            raise ValueError(f"preprocess.augment has unknown keys {unknown}; it takes {list(FaultAugment.__dataclass_fields__)}")
        self.augment = FaultAugment(**aug)

    def forward(self, batch: Mapping[str, Tensor]) -> dict[str, Tensor]:
        if self.training and self.augment.active:
            if PRECOMPUTED_VIEWS in batch:
                raise ValueError("preprocess.augment corrupts the layer's input, so the views render online: "
                                 "precompute_views must be false (and cache.enabled false); got precomputed views")
            batch = self.augment(batch, self.cameras)
        return super().forward(batch)
