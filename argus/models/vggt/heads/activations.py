"""Output activations of the VGGT heads (official ``head_act``)."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["inverse_log_transform", "activate_pose", "activate_head"]


def inverse_log_transform(y: Tensor) -> Tensor:
    """``sign(y) * (exp(|y|) - 1)``."""
    return torch.sign(y) * torch.expm1(torch.abs(y))


def _act(x: Tensor, kind: str) -> Tensor:
    if kind == "linear":
        return x
    if kind == "inv_log":
        return inverse_log_transform(x)
    if kind == "exp":
        return torch.exp(x)
    if kind == "relu":
        return F.relu(x)
    raise ValueError(f"activation must be one of linear, inv_log, exp, relu; got {kind!r}")


def activate_pose(
    pose_enc: Tensor, trans_act: str = "linear", quat_act: str = "linear", fl_act: str = "linear"
) -> Tensor:
    """Activate ``[..., 9]`` = translation (3), quaternion (4), field of view (2), each with its own activation."""
    t, q, fl = pose_enc[..., :3], pose_enc[..., 3:7], pose_enc[..., 7:]
    return torch.cat([_act(t, trans_act), _act(q, quat_act), _act(fl, fl_act)], dim=-1)


def activate_head(out: Tensor, activation: str, conf_activation: str = "expp1") -> tuple[Tensor, Tensor]:
    """Split ``out [N, C, H, W]`` into values ``[N, H, W, C-1]`` and confidence ``[N, H, W]``.

    Value activations: ``exp`` (depth), ``inv_log`` (points), ``linear``, ``relu``, ``norm_exp``.
    Confidence activations: ``expp1`` (``1 + exp``), ``expp0``, ``sigmoid``, ``linear``.
    """
    fmap = out.permute(0, 2, 3, 1)
    xyz, conf = fmap[..., :-1], fmap[..., -1]
    if activation == "norm_exp":
        d = xyz.norm(dim=-1, keepdim=True).clamp(min=1e-8)
        pts = (xyz / d) * torch.expm1(d)
    else:
        pts = _act(xyz, activation)
    if conf_activation == "expp1":
        c = 1 + conf.exp()
    elif conf_activation == "expp0":
        c = conf.exp()
    elif conf_activation == "sigmoid":
        c = torch.sigmoid(conf)
    elif conf_activation == "linear":
        c = conf
    else:
        raise ValueError(f"conf_activation must be one of expp1, expp0, sigmoid, linear; got {conf_activation!r}")
    return pts, c
