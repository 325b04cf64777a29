"""An in-memory view of a LeRobot dataset with LeRobot's ``delta_timestamps`` semantics.

``LeRobotDataset.__getitem__`` queries the Arrow table once per key and time offset; on small
image datasets that costs far more than the model step (0.1-0.3 s per sample on 2 CPU cores).
:class:`InMemoryFrames` reads the needed columns once (images as uint8) and gathers windows with
numpy, returning exactly what LeRobot returns: ``key [T, ...]`` (images float ``[T, 3, H, W]`` in
[0, 1]), ``key_is_pad [T]`` where the window leaves the episode (the edge frame is repeated).
Video-backed datasets are not loaded this way; use the ``LeRobotDataset`` itself for those.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from argus.schema import DEPTH_PREFIX, IMAGE_PREFIX, K_key, T_key, depth_key, is_depth_key
from policies.stats import episode_bounds



def can_load_in_memory(dataset: Any, keys: Sequence[str], max_bytes: float = 4e9) -> bool:
    """True when the columns (video streams decoded: uint8 RGB, float32 depth) fit in ``max_bytes``."""
    total = 0
    for k in keys:
        ft = dataset.meta.features[k]
        n = int(np.prod(ft["shape"]))
        rgb = ft["dtype"] in ("image", "video") and not is_depth_key(k)
        total += n * (1 if rgb else 4)
    return total * dataset.num_frames <= max_bytes


class InMemoryFrames(torch.utils.data.Dataset):
    """``dataset[i]`` of a ``LeRobotDataset`` opened with ``delta_timestamps``, from RAM.

    Args:
        dataset: the ``LeRobotDataset`` (its ``hf_dataset`` is read once).
        delta_timestamps: ``{key: [seconds, ...]}``, multiples of ``1 / fps``.
    """

    def __init__(self, dataset: Any, delta_timestamps: Mapping[str, Sequence[float]]) -> None:
        self.meta = dataset.meta
        fps = dataset.meta.fps
        self.keys = list(delta_timestamps)
        self.deltas = {k: np.round(np.asarray(v, dtype=np.float64) * fps).astype(np.int64) for k, v in delta_timestamps.items()}
        for k, v in delta_timestamps.items():
            if not np.allclose(np.asarray(v) * fps, self.deltas[k], atol=1e-4):
                raise ValueError(f"delta_timestamps[{k!r}] must be multiples of 1/fps = {1 / fps:.4g} s; got {list(v)}")
        from argus.io import read_frames

        cols = read_frames(dataset, self.keys + ["episode_index", "index"])  # video streams decoded once
        self.image_keys = [k for k in self.keys if dataset.meta.features[k]["dtype"] in ("image", "video")
                           and k.startswith(IMAGE_PREFIX)]
        self.data: dict[str, torch.Tensor] = {k: torch.from_numpy(np.ascontiguousarray(cols[k])) for k in self.keys}
        ep = np.asarray(cols["episode_index"])
        self.index = torch.from_numpy(np.asarray(cols["index"]))
        self.episode_index = torch.from_numpy(ep)
        self.start, self.end = episode_bounds(ep)

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        i = int(i)
        out: dict[str, torch.Tensor] = {"index": self.index[i], "episode_index": self.episode_index[i]}
        s, e = self.start[i], self.end[i]
        for k in self.keys:
            q = i + self.deltas[k]
            pad = (q < s) | (q >= e)
            x = self.data[k][np.clip(q, s, e - 1)]
            if k in self.image_keys:
                x = x.permute(0, 3, 1, 2).float().div_(255.0) if x.dtype == torch.uint8 else x.float()
            out[k] = x
            out[f"{k}_is_pad"] = torch.from_numpy(pad)
        return out


def precompute_views(frames: InMemoryFrames, preprocess: Any, batch_size: int = 64, progress: bool = True) -> None:
    """Render every frame's canonical view once with ``preprocess`` (an ``ArgusPreprocess``) and serve it
    instead of the raw streams it was made from.

    Adds the uint8 column ``PRECOMPUTED_VIEWS`` (read at the observation steps, like the images) and
    drops the camera images and depth from what ``frames[i]`` returns, so training neither renders
    nor collates them; ``ArgusPreprocess.forward`` uses the precomputed views when the batch has them.
    Calibration and state stay. Costs one layer call per frame (about a minute for 8k frames on a CPU).
    """
    from tqdm.auto import tqdm

    from policies.preprocess import PRECOMPUTED_VIEWS

    raw = [k for k in frames.keys if k.startswith((IMAGE_PREFIX, DEPTH_PREFIX))]
    n = len(frames)
    views = None
    preprocess.eval()
    with torch.no_grad():
        for s in tqdm(range(0, n, batch_size), desc="precompute canonical views", disable=not progress):
            sl = slice(s, min(s + batch_size, n))
            batch = {}
            for k in frames.keys:
                x = frames.data[k][sl]
                if k in frames.image_keys:
                    x = x.permute(0, 3, 1, 2).float().div_(255.0) if x.dtype == torch.uint8 else x
                batch[k] = x[:, None].float()  # [b, T=1, ...]
            v = preprocess(batch)["views"][:, 0, 0]  # [b, C, h, w] in [0, 1]
            v8 = (v.clamp(0, 1) * 255 + 0.5).to(torch.uint8).permute(0, 2, 3, 1)
            if views is None:
                views = torch.empty((n, *v8.shape[1:]), dtype=torch.uint8)
            views[sl] = v8
    frames.data[PRECOMPUTED_VIEWS] = views
    frames.deltas[PRECOMPUTED_VIEWS] = frames.deltas[raw[0]] if raw else np.zeros(1, np.int64)
    frames.keys = [k for k in frames.keys if k not in raw] + [PRECOMPUTED_VIEWS]
    frames.image_keys = [k for k in frames.image_keys if k not in raw] + [PRECOMPUTED_VIEWS]
    for k in raw:
        del frames.data[k]


# --- controls (row dp3): DP3's cloud sampled once per frame, as precompute_views renders the canonical view once ---
def precompute_clouds(frames: InMemoryFrames, preprocess: Any, batch_size: int = 64, progress: bool = True) -> None:
    """Sample every frame's cloud once with ``preprocess`` (a ``PointCloudPreprocess``: no parameters, deterministic)
    and serve it instead of the raw streams: adds ``PRECOMPUTED_POINTS`` (float32 ``[N, 3]``) and ``PRECOMPUTED_MASK``
    (bool ``[N]``) per frame, read at the observation steps, and drops the camera images and depth from what
    ``frames[i]`` returns (``PointCloudPreprocess.forward`` uses the precomputed cloud when the batch has it).
    Calibration and state stay. Costs one lifting + farthest point sampling per frame."""
    from tqdm.auto import tqdm

    from policies.preprocess import PRECOMPUTED_MASK, PRECOMPUTED_POINTS

    raw = [k for k in frames.keys if k.startswith((IMAGE_PREFIX, DEPTH_PREFIX))]
    n = len(frames)
    points = torch.empty((n, preprocess.num_points, 3), dtype=torch.float32)
    mask = torch.empty((n, preprocess.num_points), dtype=torch.bool)
    dev = preprocess.workspace.device if preprocess.workspace is not None else torch.device("cpu")
    preprocess.eval()
    with torch.no_grad():
        for s in tqdm(range(0, n, batch_size), desc="precompute clouds", disable=not progress):
            sl = slice(s, min(s + batch_size, n))
            cams = preprocess.cameras
            depth = torch.stack([frames.data[depth_key(c)][sl].float().reshape(-1, *frames.data[depth_key(c)].shape[-2:])
                                 for c in cams], 1)  # [b, V, H, W] ([b, 1, H, W] columns too)
            K = torch.stack([frames.data[K_key(c)][sl].float().reshape(-1, 3, 3) for c in cams], 1)
            T = torch.stack([frames.data[T_key(c)][sl].float().reshape(-1, 4, 4) for c in cams], 1)
            pts, msk = preprocess.cloud(depth.to(dev), K.to(dev), T.to(dev))
            points[sl], mask[sl] = pts.cpu(), msk.cpu()
    delta = frames.deltas[raw[0]] if raw else np.zeros(1, np.int64)
    for k, v in ((PRECOMPUTED_POINTS, points), (PRECOMPUTED_MASK, mask)):
        frames.data[k], frames.deltas[k] = v, delta
    frames.keys = [k for k in frames.keys if k not in raw] + [PRECOMPUTED_POINTS, PRECOMPUTED_MASK]
    frames.image_keys = [k for k in frames.image_keys if k not in raw]
    for k in raw:
        del frames.data[k]
