"""DPT head (Ranftl et al. 2021) as used by VGGT for depth, point maps and track features.

Four aggregator outputs are normalised, projected to ``out_channels`` and resized to 4x, 2x, 1x and
1/2x the patch grid, fused coarse-to-fine by RefineNet-style blocks, upsampled to the image size
and mapped to the output channels. A sinusoidal UV embedding (x 0.1) is added after each
projection and after the final upsampling (``pos_embed=True``). Frames are processed in chunks to
bound memory.

Note, mirrored from upstream: the residual conv units use an *in-place* ReLU on their input, so
the skip connection adds ``relu(x)``, not ``x``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from argus.models.vggt.heads.activations import activate_head
from argus.models.vggt.heads.pos_embed import create_uv_grid, position_grid_to_embed

__all__ = ["DPTHead", "custom_interpolate"]

_INT_MAX = 1610612736


def custom_interpolate(
    x: Tensor, size: tuple[int, int] | None = None, scale_factor: float | None = None, align_corners: bool = True
) -> Tensor:
    """Bilinear ``F.interpolate`` by output size, split along the batch when the output would pass INT_MAX elements."""
    if size is None:
        assert scale_factor is not None
        size = (int(x.shape[-2] * scale_factor), int(x.shape[-1] * scale_factor))
    n = size[0] * size[1] * x.shape[0] * x.shape[1]
    if n > _INT_MAX:
        chunks = torch.chunk(x, chunks=(n // _INT_MAX) + 1, dim=0)
        out = [F.interpolate(c, size=size, mode="bilinear", align_corners=align_corners) for c in chunks]
        return torch.cat(out, dim=0).contiguous()
    return F.interpolate(x, size=size, mode="bilinear", align_corners=align_corners)


class ResidualConvUnit(nn.Module):
    """``conv2(relu(conv1(relu(x)))) + relu(x)`` (upstream's in-place ReLU makes the skip ``relu(x)``)."""

    def __init__(self, features: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(features, features, kernel_size=3, stride=1, padding=1, bias=True)
        self.conv2 = nn.Conv2d(features, features, kernel_size=3, stride=1, padding=1, bias=True)

    def forward(self, x: Tensor) -> Tensor:
        x = F.relu(x)
        out = self.conv2(F.relu(self.conv1(x)))
        return out + x


class FeatureFusionBlock(nn.Module):
    """``out_conv(upsample(rcu2(x0 + rcu1(x1))))``; the coarsest block has no ``x1`` (``has_residual=False``)."""

    def __init__(self, features: int, has_residual: bool = True) -> None:
        super().__init__()
        self.out_conv = nn.Conv2d(features, features, kernel_size=1, stride=1, padding=0, bias=True)
        self.has_residual = has_residual
        if has_residual:
            self.resConfUnit1 = ResidualConvUnit(features)
        self.resConfUnit2 = ResidualConvUnit(features)

    def forward(self, x: Tensor, skip: Tensor | None = None, size: Sequence[int] | None = None) -> Tensor:
        out = x
        if self.has_residual:
            out = out + self.resConfUnit1(skip)
        out = self.resConfUnit2(out)
        if size is None:
            out = custom_interpolate(out, scale_factor=2, align_corners=True)
        else:
            out = custom_interpolate(out, size=(int(size[0]), int(size[1])), align_corners=True)
        return self.out_conv(out)


class DPTHead(nn.Module):
    """Dense prediction from aggregator tokens (official ``DPTHead``; parameter names as the checkpoint).

    Args:
        dim_in: token width (``2 * embed_dim``).
        patch_size: ViT patch size.
        output_dim: channels predicted (values + 1 confidence), ignored with ``feature_only``.
        activation, conf_activation: see :func:`activate_head`.
        features: fusion width.
        out_channels: projection widths of the four levels.
        intermediate_layer_idx: which aggregator outputs feed the four levels.
        pos_embed: add the UV sinusoidal embedding.
        feature_only: return the fused features ``[B, S, features, H/down, W/down]`` (track head).
        down_ratio: output downsampling.
    """

    def __init__(
        self,
        dim_in: int,
        patch_size: int = 14,
        output_dim: int = 4,
        activation: str = "inv_log",
        conf_activation: str = "expp1",
        features: int = 256,
        out_channels: Sequence[int] = (256, 512, 1024, 1024),
        intermediate_layer_idx: Sequence[int] = (4, 11, 17, 23),
        pos_embed: bool = True,
        feature_only: bool = False,
        down_ratio: int = 1,
    ) -> None:
        super().__init__()
        self.patch_size = patch_size
        self.activation = activation
        self.conf_activation = conf_activation
        self.pos_embed = pos_embed
        self.feature_only = feature_only
        self.down_ratio = down_ratio
        self.intermediate_layer_idx = tuple(int(i) for i in intermediate_layer_idx)
        oc = list(out_channels)
        self.norm = nn.LayerNorm(dim_in)
        self.projects = nn.ModuleList([nn.Conv2d(dim_in, c, kernel_size=1, stride=1, padding=0) for c in oc])
        self.resize_layers = nn.ModuleList(
            [
                nn.ConvTranspose2d(oc[0], oc[0], kernel_size=4, stride=4, padding=0),
                nn.ConvTranspose2d(oc[1], oc[1], kernel_size=2, stride=2, padding=0),
                nn.Identity(),
                nn.Conv2d(oc[3], oc[3], kernel_size=3, stride=2, padding=1),
            ]
        )
        scratch = nn.Module()
        for i, c in enumerate(oc, start=1):
            setattr(scratch, f"layer{i}_rn", nn.Conv2d(c, features, kernel_size=3, stride=1, padding=1, bias=False))
        scratch.refinenet1 = FeatureFusionBlock(features)
        scratch.refinenet2 = FeatureFusionBlock(features)
        scratch.refinenet3 = FeatureFusionBlock(features)
        scratch.refinenet4 = FeatureFusionBlock(features, has_residual=False)
        if feature_only:
            scratch.output_conv1 = nn.Conv2d(features, features, kernel_size=3, stride=1, padding=1)
        else:
            scratch.output_conv1 = nn.Conv2d(features, features // 2, kernel_size=3, stride=1, padding=1)
            scratch.output_conv2 = nn.Sequential(
                nn.Conv2d(features // 2, 32, kernel_size=3, stride=1, padding=1),
                nn.ReLU(inplace=True),
                nn.Conv2d(32, output_dim, kernel_size=1, stride=1, padding=0),
            )
        self.scratch = scratch

    def forward(
        self,
        tokens: Sequence[Tensor | None],
        image_size: tuple[int, int],
        patch_start_idx: int,
        frames_chunk_size: int | None = 8,
    ) -> Tensor | tuple[Tensor, Tensor]:
        """Predict per-pixel values.

        Args:
            tokens: aggregator outputs, ``[B, S, P, dim_in]`` at least at ``intermediate_layer_idx``.
            image_size: ``(H, W)`` of the images the tokens came from.
            patch_start_idx: index of the first patch token.
            frames_chunk_size: frames per chunk (None or >= S: all at once).

        Returns:
            ``feature_only``: features ``[B, S, C, H/d, W/d]``; otherwise ``(values [B, S, H, W, output_dim-1],
            conf [B, S, H, W])``.
        """
        S = next(t for t in tokens if t is not None).shape[1]
        if frames_chunk_size is None or frames_chunk_size >= S:
            return self._forward_impl(tokens, image_size, patch_start_idx, 0, S)
        if frames_chunk_size <= 0:
            raise ValueError(f"frames_chunk_size must be positive or None; got {frames_chunk_size}")
        outs = [
            self._forward_impl(tokens, image_size, patch_start_idx, s, min(s + frames_chunk_size, S))
            for s in range(0, S, frames_chunk_size)
        ]
        if self.feature_only:
            return torch.cat(outs, dim=1)  # type: ignore[arg-type]
        return torch.cat([o[0] for o in outs], dim=1), torch.cat([o[1] for o in outs], dim=1)

    def _forward_impl(
        self, tokens: Sequence[Tensor | None], image_size: tuple[int, int], patch_start_idx: int, s0: int, s1: int
    ) -> Tensor | tuple[Tensor, Tensor]:
        H, W = image_size
        ph, pw = H // self.patch_size, W // self.patch_size
        feats = []
        for dpt_idx, layer_idx in enumerate(self.intermediate_layer_idx):
            t = tokens[layer_idx]
            if t is None:
                raise ValueError(f"DPT head needs aggregator output {layer_idx}, which was not kept")
            x = t[:, s0:s1, patch_start_idx:]
            B, S = x.shape[:2]
            x = self.norm(x.reshape(B * S, -1, x.shape[-1]))
            x = x.permute(0, 2, 1).reshape(B * S, x.shape[-1], ph, pw)
            x = self.projects[dpt_idx](x)
            if self.pos_embed:
                x = self._apply_pos_embed(x, W, H)
            feats.append(self.resize_layers[dpt_idx](x))
        out = self._fuse(feats)
        out = custom_interpolate(
            out,
            (int(ph * self.patch_size / self.down_ratio), int(pw * self.patch_size / self.down_ratio)),
            align_corners=True,
        )
        if self.pos_embed:
            out = self._apply_pos_embed(out, W, H)
        if self.feature_only:
            return out.view(B, S, *out.shape[1:])
        out = self.scratch.output_conv2(out)
        preds, conf = activate_head(out, self.activation, self.conf_activation)
        return preds.view(B, S, *preds.shape[1:]), conf.view(B, S, *conf.shape[1:])

    def _apply_pos_embed(self, x: Tensor, W: int, H: int, ratio: float = 0.1) -> Tensor:
        ph, pw = x.shape[-2], x.shape[-1]
        grid = create_uv_grid(pw, ph, aspect_ratio=W / H, dtype=x.dtype, device=x.device)
        emb = position_grid_to_embed(grid, x.shape[1]) * ratio
        return x + emb.permute(2, 0, 1)[None].expand(x.shape[0], -1, -1, -1)

    def _fuse(self, feats: list[Tensor]) -> Tensor:
        s = self.scratch
        l1, l2, l3, l4 = (s.layer1_rn(feats[0]), s.layer2_rn(feats[1]), s.layer3_rn(feats[2]), s.layer4_rn(feats[3]))
        out = s.refinenet4(l4, size=l3.shape[2:])
        out = s.refinenet3(out, l3, size=l2.shape[2:])
        out = s.refinenet2(out, l2, size=l1.shape[2:])
        out = s.refinenet1(out, l1)
        return s.output_conv1(out)
