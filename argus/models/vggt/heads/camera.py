"""Camera head: iterative refinement of a 9-d pose encoding from the camera tokens.

Each of ``num_iterations`` steps embeds the current encoding (a learned empty pose at first),
turns it into adaLN shift/scale/gate (``poseLN_modulation``, the checkpoint's name), modulates the
normalised camera tokens, runs the trunk and adds the predicted delta to the encoding. The
activated encoding of every iteration is returned.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from argus.models.vggt.config import CameraHeadConfig
from argus.models.vggt.heads.activations import activate_pose
from argus.models.vggt.layers import Block, Mlp

__all__ = ["CameraHead"]


class CameraHead(nn.Module):
    """Official ``CameraHead`` with the ``absT_quaR_FoV`` encoding (9 = 3 translation + 4 quaternion + 2 FoV).

    Args:
        dim_in: token width (``2 * embed_dim``).
        cfg: trunk sizes and number of refinement iterations.
    """

    target_dim = 9

    def __init__(self, dim_in: int, cfg: CameraHeadConfig) -> None:
        super().__init__()
        self.num_iterations = cfg.num_iterations
        self.trans_act, self.quat_act, self.fl_act = "linear", "linear", "relu"
        self.trunk = nn.Sequential(
            *[Block(dim_in, cfg.num_heads, cfg.mlp_ratio, init_values=cfg.init_values) for _ in range(cfg.trunk_depth)]
        )
        self.token_norm = nn.LayerNorm(dim_in)
        self.trunk_norm = nn.LayerNorm(dim_in)
        self.empty_pose_tokens = nn.Parameter(torch.zeros(1, 1, self.target_dim))
        self.embed_pose = nn.Linear(self.target_dim, dim_in)
        self.poseLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(dim_in, 3 * dim_in, bias=True))
        self.adaln_norm = nn.LayerNorm(dim_in, elementwise_affine=False, eps=1e-6)
        self.pose_branch = Mlp(dim_in, dim_in // 2, self.target_dim)

    def forward(self, tokens: Tensor, num_iterations: int | None = None) -> list[Tensor]:
        """``tokens [B, S, P, dim_in]`` (last aggregator output) -> list of ``[B, S, 9]``, one per iteration."""
        iters = self.num_iterations if num_iterations is None else num_iterations
        pose_tokens = self.token_norm(tokens[:, :, 0])
        B, S, _ = pose_tokens.shape
        pred: Tensor | None = None
        out: list[Tensor] = []
        for _ in range(iters):
            if pred is None:
                module_input = self.embed_pose(self.empty_pose_tokens.expand(B, S, -1))
            else:
                module_input = self.embed_pose(pred.detach())
            shift, scale, gate = self.poseLN_modulation(module_input).chunk(3, dim=-1)
            x = gate * (self.adaln_norm(pose_tokens) * (1 + scale) + shift)
            x = x + pose_tokens
            x = self.trunk_norm(self.trunk(x))
            delta = self.pose_branch(x)
            pred = delta if pred is None else pred + delta
            out.append(activate_pose(pred, self.trans_act, self.quat_act, self.fl_act))
        return out
