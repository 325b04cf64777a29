"""Track head (optional; ARGUS does not use it): DPT feature maps + an iterative point tracker.

Mirrors the official ``TrackHead`` / ``BaseTrackerPredictor`` / ``EfficientUpdateFormer`` (from
CoTracker / VGGSfM) with the checkpoint's parameter names, including its typo ``virual_tracks``.
It exists so that the full official checkpoint (1797 keys) loads strictly; its outputs are not
covered by the tiny reference (that model has no track head).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from argus.models.vggt.config import TrackHeadConfig
from argus.models.vggt.heads.dpt import DPTHead
from argus.models.vggt.layers import Mlp

__all__ = ["TrackHead"]


def _bilinear_sampler(x: Tensor, coords: Tensor, padding_mode: str = "border") -> Tensor:
    """``grid_sample`` with pixel coordinates (x, y), align_corners=True: 0 is the first pixel's centre."""
    coords = coords.to(x.dtype)
    H, W = x.shape[-2:]
    scale = torch.tensor([2 / max(W - 1, 1), 2 / max(H - 1, 1)], device=coords.device, dtype=coords.dtype)
    return F.grid_sample(x, coords * scale - 1, align_corners=True, padding_mode=padding_mode)


def _sample_features4d(x: Tensor, coords: Tensor) -> Tensor:
    """Features ``[B, R, C]`` of ``x [B, C, H, W]`` at ``coords [B, R, 2]`` (bilinear, border)."""
    B = x.shape[0]
    feats = _bilinear_sampler(x, coords.unsqueeze(2))  # [B, C, R, 1]
    return feats.permute(0, 2, 1, 3).reshape(B, -1, feats.shape[1] * feats.shape[3])


def _sincos_1d(embed_dim: int, pos: Tensor) -> Tensor:
    omega = torch.arange(embed_dim // 2, dtype=torch.float64, device=pos.device) / (embed_dim / 2.0)
    omega = 1.0 / 10000**omega
    out = torch.einsum("m,d->md", pos.reshape(-1).double(), omega)
    return torch.cat([torch.sin(out), torch.cos(out)], dim=1)[None].float()


def _sincos_2d_grid(embed_dim: int, h: int, w: int, device: torch.device) -> Tensor:
    """``[1, embed_dim, h, w]``: first half encodes x (column), second half y (row)."""
    gy = torch.arange(h, dtype=torch.float32, device=device)
    gx = torch.arange(w, dtype=torch.float32, device=device)
    grid = torch.stack(torch.meshgrid(gx, gy, indexing="xy"), dim=0).reshape(2, 1, h, w)
    emb = torch.cat([_sincos_1d(embed_dim // 2, grid[0]), _sincos_1d(embed_dim // 2, grid[1])], dim=2)
    return emb.reshape(1, h, w, -1).permute(0, 3, 1, 2)


def _embed_2d(xy: Tensor, C: int) -> Tensor:
    """``xy [B, N, 2]`` -> ``[B, N, 2C]`` interleaved sin/cos of x then y."""
    B, N, _ = xy.shape
    div = (torch.arange(0, C, 2, device=xy.device, dtype=torch.float32) * (1000.0 / C)).reshape(1, 1, C // 2)
    x, y = xy[..., 0:1], xy[..., 1:2]
    pe_x = torch.stack([torch.sin(x * div), torch.cos(x * div)], dim=-1).reshape(B, N, C)
    pe_y = torch.stack([torch.sin(y * div), torch.cos(y * div)], dim=-1).reshape(B, N, C)
    return torch.cat([pe_x, pe_y], dim=2)


class AttnBlock(nn.Module):
    """``x = norm1(x); x += MHA(x); x += mlp(norm2(x))`` (note: the residual is the *normalised* x, as upstream)."""

    def __init__(self, hidden: int, num_heads: int, mlp_ratio: float = 4.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(hidden)
        self.norm2 = nn.LayerNorm(hidden)
        self.attn = nn.MultiheadAttention(embed_dim=hidden, num_heads=num_heads, batch_first=True)
        self.mlp = Mlp(hidden, int(hidden * mlp_ratio))

    def forward(self, x: Tensor) -> Tensor:
        x = self.norm1(x)
        x = x + self.attn(x, x, x, need_weights=False)[0]
        return x + self.mlp(self.norm2(x))


class CrossAttnBlock(nn.Module):
    """Cross-attention of ``x`` to ``context``, same layout as :class:`AttnBlock`."""

    def __init__(self, hidden: int, num_heads: int, mlp_ratio: float = 4.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(hidden)
        self.norm_context = nn.LayerNorm(hidden)
        self.norm2 = nn.LayerNorm(hidden)
        self.cross_attn = nn.MultiheadAttention(embed_dim=hidden, num_heads=num_heads, batch_first=True)
        self.mlp = Mlp(hidden, int(hidden * mlp_ratio))

    def forward(self, x: Tensor, context: Tensor) -> Tensor:
        x = self.norm1(x)
        context = self.norm_context(context)
        x = x + self.cross_attn(x, context, context, need_weights=False)[0]
        return x + self.mlp(self.norm2(x))


class EfficientUpdateFormer(nn.Module):
    """Time attention per track, space attention through ``num_virtual_tracks`` virtual tracks."""

    def __init__(
        self, depth: int, input_dim: int, hidden: int, output_dim: int, num_heads: int = 8, num_virtual_tracks: int = 64
    ) -> None:
        super().__init__()
        self.num_virtual_tracks = num_virtual_tracks
        self.input_norm = nn.LayerNorm(input_dim)
        self.input_transform = nn.Linear(input_dim, hidden)
        self.output_norm = nn.LayerNorm(hidden)
        self.flow_head = nn.Linear(hidden, output_dim)
        self.virual_tracks = nn.Parameter(torch.randn(1, num_virtual_tracks, 1, hidden))  # sic (checkpoint name)
        self.time_blocks = nn.ModuleList([AttnBlock(hidden, num_heads) for _ in range(depth)])
        self.space_virtual_blocks = nn.ModuleList([AttnBlock(hidden, num_heads) for _ in range(depth)])
        self.space_point2virtual_blocks = nn.ModuleList([CrossAttnBlock(hidden, num_heads) for _ in range(depth)])
        self.space_virtual2point_blocks = nn.ModuleList([CrossAttnBlock(hidden, num_heads) for _ in range(depth)])

    def forward(self, x: Tensor) -> Tensor:
        """``x [B, N, T, input_dim]`` -> ``[B, N, T, output_dim]``."""
        tokens = self.input_transform(self.input_norm(x))
        init_tokens = tokens
        B, _, T, _ = tokens.shape
        tokens = torch.cat([tokens, self.virual_tracks.repeat(B, 1, T, 1)], dim=1)
        N = tokens.shape[1]
        nv = self.num_virtual_tracks
        every = len(self.time_blocks) // len(self.space_virtual_blocks)
        j = 0
        for i, blk in enumerate(self.time_blocks):
            tokens = blk(tokens.contiguous().view(B * N, T, -1)).view(B, N, T, -1)
            if i % every == 0:
                space = tokens.permute(0, 2, 1, 3).contiguous().view(B * T, N, -1)
                point, virtual = space[:, : N - nv], space[:, N - nv :]
                virtual = self.space_virtual2point_blocks[j](virtual, point)
                virtual = self.space_virtual_blocks[j](virtual)
                point = self.space_point2virtual_blocks[j](point, virtual)
                tokens = torch.cat([point, virtual], dim=1).view(B, T, N, -1).permute(0, 2, 1, 3)
                j += 1
        tokens = tokens[:, : N - nv] + init_tokens
        return self.flow_head(self.output_norm(tokens))


class _CorrPyramid:
    """Correlation of track features with average-pooled feature pyramids, sampled around each point."""

    def __init__(self, fmaps: Tensor, num_levels: int, radius: int) -> None:
        self.radius = radius
        self.levels = [fmaps]
        cur = fmaps
        for _ in range(num_levels - 1):
            B, S, C, H, W = cur.shape
            cur = F.avg_pool2d(cur.reshape(B * S, C, H, W), kernel_size=2, stride=2)
            cur = cur.reshape(B, S, C, *cur.shape[-2:])
            self.levels.append(cur)
        r = radius
        d = torch.linspace(-r, r, 2 * r + 1, device=fmaps.device, dtype=fmaps.dtype)
        self.delta = torch.stack(torch.meshgrid(d, d, indexing="ij"), dim=-1)

    def sample(self, targets: Tensor, coords: Tensor) -> Tensor:
        """``targets [B, S, N, C]``, ``coords [B, S, N, 2]`` -> ``[B, S, N, levels * (2r+1)^2]``."""
        B, S, N, _ = targets.shape
        k = 2 * self.radius + 1
        out = []
        for i, fm in enumerate(self.levels):
            _, _, C, H, W = fm.shape
            corr = torch.matmul(targets, fm.view(B, S, C, H * W)) / math.sqrt(C)
            grid = coords.reshape(B * S * N, 1, 1, 2) / (2**i) + self.delta.to(coords.dtype).view(1, k, k, 2)
            sampled = _bilinear_sampler(corr.reshape(B * S * N, 1, H, W), grid, padding_mode="zeros")
            out.append(sampled.view(B, S, N, -1))
        return torch.cat(out, dim=-1).contiguous()


class TrackerPredictor(nn.Module):
    """Official ``BaseTrackerPredictor`` (stride, correlation pyramid, update transformer)."""

    def __init__(self, cfg: TrackHeadConfig, depth: int = 6, max_scale: int = 518) -> None:
        super().__init__()
        latent = cfg.features
        self.stride = cfg.stride
        self.latent_dim = latent
        self.corr_levels = cfg.corr_levels
        self.corr_radius = cfg.corr_radius
        self.max_scale = max_scale
        self.predict_conf = cfg.predict_conf
        self.flows_emb_dim = latent // 2
        self.corr_mlp = Mlp(cfg.corr_levels * (2 * cfg.corr_radius + 1) ** 2, cfg.hidden_size, latent)
        self.transformer_dim = 3 * latent + 4
        self.query_ref_token = nn.Parameter(torch.randn(1, 2, self.transformer_dim))
        self.updateformer = EfficientUpdateFormer(depth, self.transformer_dim, cfg.hidden_size, latent + 2)
        self.fmap_norm = nn.LayerNorm(latent)
        self.ffeat_norm = nn.GroupNorm(1, latent)
        self.ffeat_updater = nn.Sequential(nn.Linear(latent, latent), nn.GELU())
        self.vis_predictor = nn.Sequential(nn.Linear(latent, 1))
        if cfg.predict_conf:
            self.conf_predictor = nn.Sequential(nn.Linear(latent, 1))

    def forward(self, query_points: Tensor, fmaps: Tensor, iters: int) -> tuple[list[Tensor], Tensor, Tensor | None]:
        B, N, _ = query_points.shape
        _, S, C, HH, WW = fmaps.shape
        fmaps = self.fmap_norm(fmaps.permute(0, 1, 3, 4, 2)).permute(0, 1, 4, 2, 3)
        query_points = query_points / float(self.stride)
        coords = query_points.clone().reshape(B, 1, N, 2).repeat(1, S, 1, 1)
        query_feat = _sample_features4d(fmaps[:, 0], coords[:, 0])
        track_feats = query_feat.unsqueeze(1).repeat(1, S, 1, 1)
        coords0 = coords[:, 0].clone()
        corr = _CorrPyramid(fmaps, self.corr_levels, self.corr_radius)
        pos_embed = _sincos_2d_grid(self.transformer_dim, HH, WW, fmaps.device)
        sampled_pos = _sample_features4d(pos_embed.expand(B, -1, -1, -1), coords[:, 0]).reshape(B * N, 1, -1)
        ref = torch.cat([self.query_ref_token[:, 0:1], self.query_ref_token[:, 1:2].expand(-1, S - 1, -1)], dim=1)
        preds = []
        for _ in range(iters):
            coords = coords.detach()
            fcorrs = corr.sample(track_feats, coords)
            fcorrs = self.corr_mlp(fcorrs.permute(0, 2, 1, 3).reshape(B * N, S, fcorrs.shape[3]))
            flows = (coords - coords[:, 0:1]).permute(0, 2, 1, 3).reshape(B * N, S, 2)
            flows_emb = torch.cat(
                [_embed_2d(flows, self.flows_emb_dim), flows / self.max_scale, flows / self.max_scale], dim=-1
            )
            tf = track_feats.permute(0, 2, 1, 3).reshape(B * N, S, self.latent_dim)
            x = torch.cat([flows_emb, fcorrs, tf], dim=2) + sampled_pos
            x = x + ref.to(x.dtype)
            delta = self.updateformer(x.reshape(B, N, S, -1)).reshape(B * N, S, -1)
            d_coords, d_feats = delta[..., :2], delta[..., 2:]
            tf = tf.reshape(B * N * S, self.latent_dim)
            tf = self.ffeat_updater(self.ffeat_norm(d_feats.reshape(B * N * S, self.latent_dim))) + tf
            track_feats = tf.reshape(B, N, S, self.latent_dim).permute(0, 2, 1, 3)
            coords = coords + d_coords.reshape(B, N, S, 2).permute(0, 2, 1, 3)
            coords = torch.cat([coords0[:, None], coords[:, 1:]], dim=1)
            preds.append(coords * self.stride)
        flat = track_feats.reshape(B * S * N, self.latent_dim)
        vis = torch.sigmoid(self.vis_predictor(flat).reshape(B, S, N))
        conf = torch.sigmoid(self.conf_predictor(flat).reshape(B, S, N)) if self.predict_conf else None
        return preds, vis, conf


class TrackHead(nn.Module):
    """``feature_extractor`` (DPT, features only, 1/2 resolution, no UV embedding) + ``tracker``."""

    def __init__(
        self,
        dim_in: int,
        patch_size: int,
        cfg: TrackHeadConfig,
        intermediate_layer_idx: tuple[int, ...],
        out_channels: tuple[int, ...],
    ) -> None:
        super().__init__()
        self.iters = cfg.iters
        self.feature_extractor = DPTHead(
            dim_in,
            patch_size=patch_size,
            features=cfg.features,
            out_channels=out_channels,
            intermediate_layer_idx=intermediate_layer_idx,
            feature_only=True,
            down_ratio=2,
            pos_embed=False,
        )
        self.tracker = TrackerPredictor(cfg)

    def forward(
        self,
        tokens: list[Tensor | None],
        image_size: tuple[int, int],
        patch_start_idx: int,
        query_points: Tensor,
        iters: int | None = None,
    ) -> tuple[list[Tensor], Tensor, Tensor | None]:
        """Track ``query_points [B, N, 2]`` (pixels of frame 0) through all frames.

        Returns per-iteration tracks ``[B, S, N, 2]`` (pixels), visibility and confidence ``[B, S, N]``.
        """
        fmaps = self.feature_extractor(tokens, image_size, patch_start_idx)
        return self.tracker(query_points, fmaps, self.iters if iters is None else iters)
