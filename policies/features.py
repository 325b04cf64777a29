"""What a head reads from a dataset: the ``delta_timestamps`` of its streams, the cameras' image size, batches on a device."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch

from policies.common import ACTION, STATE, K_key, T_key, depth_key, image_key
from policies.preprocess import Preprocess

__all__ = ["batch_to_device", "dataset_image_size", "delta_timestamps"]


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
