"""Files: writes that are never torn (temporary sibling, fsync, ``os.replace``), and reading LeRobot columns."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from argus.schema import DEPTH_SCALE_TO_M, depth_unit_of, is_depth_key

__all__ = ["atomic_torch_save", "atomic_write_text", "json_hash", "read_frames"]


def atomic_torch_save(obj: Any, path: str | Path) -> None:
    """``torch.save`` to a temporary sibling, fsync, then ``os.replace`` (never a torn file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save(obj, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_write_text(text: str, path: str | Path) -> Path:
    """Write ``text`` to a temporary sibling, fsync, then ``os.replace`` (results files are never torn)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def json_hash(obj: Any) -> str:
    """16 hex digits of the sha256 of ``obj`` as canonical JSON (sorted keys; non-JSON values by ``str``)."""
    import hashlib
    import json

    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def read_frames(dataset: Any, keys: list[str], rows: Any = None) -> dict[str, Any]:
    """Columns of a ``LeRobotDataset`` as numpy arrays, image and video streams alike.

    RGB streams come as uint8 ``[N, H, W, 3]``, depth maps as float32 ``[N, H, W]`` (in the unit the
    dataset was opened with), other features as stored. ``rows`` (sorted dataset indices) defaults to
    all. Video streams are decoded once per episode through LeRobot's own reader (the frames at the
    rows' timestamps), so training and the cache read PNG and video datasets the same way.
    """
    import numpy as np

    n = len(dataset.hf_dataset)
    rows = np.arange(n) if rows is None else np.asarray(rows)
    video = [k for k in keys if k in set(dataset.meta.video_keys or [])]
    plain = [k for k in keys if k not in video]
    cols = dataset.hf_dataset.select(rows.tolist()).with_format("numpy")
    out: dict[str, Any] = {}
    want = str(getattr(dataset, "depth_output_unit", "m"))
    for k in plain:
        a = np.asarray(cols[k])
        if is_depth_key(k):
            if a.ndim == 4 and a.shape[-1] == 1:
                a = a[..., 0]  # (N, H, W, 1) depth images -> (N, H, W)
            stored = depth_unit_of(dataset.meta.features, k)
            if stored != want:  # parquet holds the stored unit; convert to the one the dataset was opened with
                a = a.astype(np.float32) * (DEPTH_SCALE_TO_M[stored] / DEPTH_SCALE_TO_M[want])
        out[k] = a
    if video:
        ep = np.asarray(cols["episode_index"])
        ts = np.asarray(cols["timestamp"], dtype=np.float64)
        reader = dataset._ensure_reader()  # LeRobot's decoder (dequantises depth maps to the opened unit)
        parts: dict[str, list] = {k: [] for k in video}
        for e in np.unique(ep):
            sel = ep == e
            frames = reader._query_videos({k: ts[sel].tolist() for k in video}, int(e))
            for k in video:
                f = frames[k]
                if f.ndim == 3:  # one frame: [C, H, W]
                    f = f[None]
                if is_depth_key(k):
                    parts[k].append(f[:, 0].float().numpy())
                else:
                    x = f if f.dtype == torch.uint8 else (f.clamp(0, 1) * 255).round().to(torch.uint8)
                    parts[k].append(x.permute(0, 2, 3, 1).numpy())
        for k in video:
            out[k] = np.concatenate(parts[k]) if parts[k] else np.zeros((0,))
    return out
