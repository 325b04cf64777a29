"""Training samples for VGGT from LeRobot datasets with RGB, depth maps and calibration.

A sample is ``S`` views of one instant of one episode, drawn from the cameras the dataset has (the
first drawn view is the reference frame VGGT predicts in); ``S`` in ``[min_views, max_views]`` is drawn
per batch (:meth:`MultiViewFrames.views_for_batch`) so a batch stacks. Views are
resampled to the training size with one batched ``grid_sample`` that also applies the scale jitter
(a random zoom and shift, intrinsics kept exact) and colour jitter; depth is resampled by nearest
neighbour so no depth is invented at edges. Randomness is a pure function of ``(seed, epoch, index)``,
so a resumed run draws exactly the samples the uninterrupted one drew.

Keys of a sample (float32): ``images [S, 3, h, w]`` in [0, 1], ``depth [S, h, w]`` metres (0 = none),
``valid [S, h, w]`` bool, ``K [S, 3, 3]`` in VGGT's pixel convention (integer centres),
``T_cam_world [S, 4, 4]`` and ``T_world_cam [S, 4, 4]`` (robot base frame).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from argus.geometry import invert_rigid
from argus.schema import K_key, T_key, cameras_in, depth_key, image_key
from argus.models.vggt.pose_encoding import argus_to_vggt_intrinsics

__all__ = ["MultiViewFrames", "resample_views"]


def resample_views(images: Tensor, depth: Tensor, K: Tensor, out_hw: tuple[int, int], zoom: Tensor | None = None,
                   shift: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
    """Resample ``S`` views to ``out_hw``: cover-resize, then zoom by ``zoom [S]`` (>= 1) about the centre
    moved by ``shift [S, 2]`` (fractions of the spare margin, in [-1, 1]).

    Args: ``images [S, 3, H, W]``, ``depth [S, H, W]``, ``K [S, 3, 3]`` (ARGUS convention, centres at +0.5).
    Returns: ``images [S, 3, h, w]`` (bilinear), ``depth [S, h, w]`` (nearest), ``K [S, 3, 3]`` for h x w.
    """
    S, _, H, W = images.shape
    h, w = out_hw
    z = images.new_ones(S) if zoom is None else zoom.to(images)
    sh = images.new_zeros(S, 2) if shift is None else shift.to(images)
    a = max(w / W, h / H) * z  # [S] pixels out per pixel in
    spare_x, spare_y = (a * W - w) / 2, (a * H - h) / 2  # margin cropped on each side, >= 0
    ox, oy = -spare_x * (1 + sh[:, 0]), -spare_y * (1 + sh[:, 1])  # out = a * in + o
    K_out = K.clone()
    K_out[:, 0, 0], K_out[:, 1, 1] = K[:, 0, 0] * a, K[:, 1, 1] * a
    K_out[:, 0, 2], K_out[:, 1, 2] = K[:, 0, 2] * a + ox, K[:, 1, 2] * a + oy
    # output pixel centre (u + 0.5) -> input coordinate ((u + 0.5) - o) / a, normalised for grid_sample
    u = (torch.arange(w, dtype=images.dtype, device=images.device) + 0.5)[None] - ox[:, None]
    v = (torch.arange(h, dtype=images.dtype, device=images.device) + 0.5)[None] - oy[:, None]
    gx = (u / a[:, None]) / W * 2 - 1  # [S, w]
    gy = (v / a[:, None]) / H * 2 - 1  # [S, h]
    grid = torch.stack([gx[:, None, :].expand(S, h, w), gy[:, :, None].expand(S, h, w)], -1)
    img = F.grid_sample(images, grid, mode="bilinear", padding_mode="border", align_corners=False).clamp(0, 1)
    dep = F.grid_sample(depth[:, None], grid, mode="nearest", padding_mode="zeros", align_corners=False)[:, 0]
    return img, dep, K_out


def _color_jitter(images: Tensor, g: torch.Generator, strength: float, p: float = 0.9, shared: float = 0.7) -> Tensor:
    """Brightness, contrast and saturation factors in ``1 +- strength`` (the official 0.5), applied with
    probability ``p``, the same for every view of the sample with probability ``shared`` (``images [S, 3, h, w]``)."""
    if float(torch.rand(1, generator=g)) >= p:
        return images
    S = images.shape[0]
    n = 1 if float(torch.rand(1, generator=g)) < shared else S
    r = lambda: (1 + (torch.rand(n, 1, 1, 1, generator=g) * 2 - 1) * strength).expand(S, 1, 1, 1)  # noqa: E731
    x = images * r()
    mean = x.mean((1, 2, 3), keepdim=True)
    x = (x - mean) * r() + mean
    gray = x.mean(1, keepdim=True)
    return ((x - gray) * r() + gray).clamp(0, 1)


class MultiViewFrames(torch.utils.data.Dataset):
    """Multi-view RGB-D samples from one or more LeRobot datasets (read into memory once).

    Args:
        roots: dataset directories (each with ``observation.images.<cam>``, depth maps
            ``observation.depth.<cam>`` and ``camera.<cam>.K`` / ``camera.<cam>.T_world_cam``).
        image_size: ``(h, w)`` of the samples, multiples of 14.
        min_views, max_views: views per sample (``max_views`` capped by the cameras a dataset has).
        frame_stride: use every k-th frame (neighbouring frames are near duplicates).
        episodes: per root, the episode indices to use (None: all); held-out evaluation uses the others.
        augment: scale jitter (a crop of 80-100%: zoom up to ``max_zoom``) and colour jitter (``color_jitter``),
            the official augmentations (its hue jitter and 5% greyscale are left out).
        seed: base of the per-sample randomness.
    """

    def __init__(self, roots: Sequence[str | Path], image_size: tuple[int, int] = (56, 56), min_views: int = 2,
                 max_views: int = 2, frame_stride: int = 4, episodes: Sequence[Sequence[int] | None] | None = None,
                 augment: bool = True, max_zoom: float = 1.25, color_jitter: float = 0.5, seed: int = 0) -> None:
        if isinstance(roots, (str, Path)):
            roots = [roots]
        if not roots:
            raise ValueError("roots must name at least one dataset directory; got none")
        if int(min_views) < 2 or int(max_views) < int(min_views):
            raise ValueError(f"views per sample must satisfy 2 <= min_views <= max_views; got {min_views}, {max_views}")
        h, w = (int(s) for s in image_size)
        if h <= 0 or w <= 0 or h % 14 or w % 14:
            raise ValueError(f"image_size must be positive multiples of 14 (VGGT's patch); got {list(image_size)}")
        if int(frame_stride) < 1:
            raise ValueError(f"frame_stride must be >= 1; got {frame_stride}")
        self.image_size, self.min_views, self.max_views = (h, w), int(min_views), int(max_views)
        self.augment, self.max_zoom, self.color_jitter, self.seed = bool(augment), float(max_zoom), float(color_jitter), int(seed)
        self.epoch = 0
        self.sources: list[dict[str, Tensor]] = []
        self.index: list[tuple[int, int]] = []  # (source, row)
        for i, root in enumerate(roots):
            eps = None if episodes is None else episodes[i]
            src = self._load(Path(root), eps, int(frame_stride))
            if len(src["cameras"]) < self.min_views:
                raise ValueError(f"min_views={self.min_views} but dataset {root} has {len(src['cameras'])} cameras "
                                 f"({src['cameras']}): a sample holds one instant, one view per camera")
            self.index += [(i, r) for r in range(src["n"])]
            self.sources.append(src)
        if not self.index:
            raise ValueError(f"roots {list(map(str, roots))}: no frames selected (check episodes=)")

    @staticmethod
    def _load(root: Path, episodes: Sequence[int] | None, stride: int) -> dict:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        if not (root / "meta" / "info.json").exists():
            raise ValueError(f"roots: {str(root)!r} is not a LeRobot dataset (no meta/info.json)")
        ds = LeRobotDataset("argus/vggt_train", root=root, depth_output_unit="m")
        feats = ds.meta.features
        cams = cameras_in(feats)
        need = {c: [depth_key(c), K_key(c), T_key(c)] for c in cams}
        missing = sorted({k for c in cams for k in need[c] if k not in feats})
        if missing:
            raise ValueError(f"dataset {root} lacks {missing}: VGGT training needs RGB, depth maps and calibration per "
                             "camera (observation.depth.<cam>, camera.<cam>.K, camera.<cam>.T_world_cam; "
                             "python -m argus_bench.generate writes them)")
        if len(cams) < 2:
            raise ValueError(f"dataset {root} has {len(cams)} camera(s) ({cams}); a VGGT sample needs >= 2 views")
        ep = np.asarray(ds.hf_dataset["episode_index"])
        rows = np.arange(len(ep))
        if episodes is not None:
            rows = rows[np.isin(ep, np.asarray(list(episodes)))]
        rows = rows[::stride]
        from argus.io import read_frames

        cols = read_frames(ds, [k for c in cams for k in (image_key(c), *need[c])], rows)  # PNG or video
        out: dict = {"n": len(rows), "cameras": cams, "root": str(root)}
        img = np.stack([np.asarray(cols[image_key(c)]) for c in cams], 1)  # [N, V, H, W, 3] uint8
        dep = np.stack([np.asarray(cols[depth_key(c)]).reshape(len(rows), *img.shape[2:4]) for c in cams], 1)
        out["images"] = torch.from_numpy(np.ascontiguousarray(img))
        out["depth"] = torch.from_numpy(np.ascontiguousarray(dep, dtype=np.float32))
        out["K"] = torch.from_numpy(np.stack([np.asarray(cols[K_key(c)], np.float32) for c in cams], 1)).reshape(-1, len(cams), 3, 3)
        out["T_world_cam"] = torch.from_numpy(
            np.stack([np.asarray(cols[T_key(c)], np.float32) for c in cams], 1)).reshape(-1, len(cams), 4, 4)
        return out

    def set_epoch(self, epoch: int) -> None:
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.index)

    def views_for_batch(self, batch: int) -> int:
        """Views per sample of one batch (all its samples share it), drawn from ``(seed, epoch, batch)``."""
        cap = min(self.max_views, min(len(s["cameras"]) for s in self.sources))
        if cap <= self.min_views:
            return cap
        rng = np.random.default_rng([self.seed, self.epoch, int(batch), 17])
        return int(rng.integers(self.min_views, cap + 1))

    def __getitem__(self, item: int | tuple[int, int]) -> dict[str, Tensor]:
        """``dataset[i]`` (``min_views`` views) or ``dataset[i, S]``."""
        i, S = (item, None) if not isinstance(item, tuple) else item
        si, r = self.index[int(i)]
        src = self.sources[si]
        g = torch.Generator().manual_seed(int(np.random.SeedSequence([self.seed, self.epoch, int(i)]).generate_state(1)[0]))
        V = len(src["cameras"])
        S = min(V, self.min_views if S is None else int(S))
        views = torch.randperm(V, generator=g)[:S] if self.augment else torch.arange(S)
        img = src["images"][r, views].permute(0, 3, 1, 2).float() / 255.0
        dep = src["depth"][r, views]
        K, T = src["K"][r, views], src["T_world_cam"][r, views]
        zoom = shift = None
        if self.augment and self.max_zoom > 1:
            zoom = torch.exp(torch.rand(S, generator=g) * math.log(self.max_zoom))
            shift = torch.rand(S, 2, generator=g) * 2 - 1
        img, dep, K = resample_views(img, dep, K, self.image_size, zoom, shift)
        if self.augment and self.color_jitter > 0:
            img = _color_jitter(img, g, self.color_jitter)
        valid = torch.isfinite(dep) & (dep > 0)
        return {"images": img, "depth": torch.where(valid, dep, torch.zeros_like(dep)), "valid": valid,
                "K": argus_to_vggt_intrinsics(K), "T_world_cam": T, "T_cam_world": invert_rigid(T)}
