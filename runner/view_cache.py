"""Canonical-view cache: ARGUS outputs of a dataset, computed once, stored as a new LeRobot dataset.

The reconstruction is frozen, so the canonical view of every frame is a pure function of the
frame and the preprocessing config. This module writes a copy of a dataset with one more camera,
``observation.images.canonical``; DP (or any LeRobot policy) then trains on it as fast as on
raw images (``train.py ... cache.enabled=true``, or point ``dataset.root`` at it with
``preprocess=none dataset.cameras=[canonical]``). With ``cache.raw=false`` the copy keeps only the
canonical view of the cameras (no raw images, no depth maps), so LeRobot's stock policies train on it:
``lerobot-train --policy.type=diffusion --dataset.root=<cache>/dataset``.

    python -m runner.view_cache preprocess=argus dataset=tabletop [reconstruction=vggt] [shard=i num_shards=n]
    python -m runner.view_cache ... merge=true            # after all shards finished

Arguments are ``train.py``'s Hydra overrides plus ``shard``, ``num_shards``, ``merge``, ``batch_size``
and ``device``. Shards split the episodes (episode e goes to shard e mod n), so a DROID-scale
dataset is built by many GPUs at once, one process per shard (e.g. a SLURM array job running
``python -m runner.view_cache ... shard=$SLURM_ARRAY_TASK_ID num_shards=n``; this entry point is not a
Hydra app, so it does not take ``-m``/launcher sweeps itself); ``merge=true`` then aggregates the
shards into one dataset.

Layout: ``<cache.root>/<key>/shards/<i>-of-<n>/`` and ``<cache.root>/<key>/dataset/``, where
``key`` hashes the resolved preprocessing config (reconstruction, canonical camera, renderer)
and the source dataset's identity. A changed config gives a new key, i.e. invalidates the cache.
Every finished dataset carries ``meta/argus_cache.json``; shards and the merge are written to a
temporary directory and renamed when complete.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from argus.cli import run_tool
from argus.schema import DEPTH_PREFIX, IMAGE_PREFIX, calibration_keys
from training.configs import config_dir

log = logging.getLogger("argus.cache")

CANONICAL = "canonical"
MARKER = "meta/argus_cache.json"
__all__ = ["cache_key", "cache_paths", "build_shard", "merge_shards", "ensure_cache", "main"]


def _source_identity(root: Path) -> dict[str, Any]:
    info = json.loads((root / "meta" / "info.json").read_text())
    return {"root": str(root.resolve()), "total_frames": info.get("total_frames"), "total_episodes": info.get("total_episodes"),
            "fps": info.get("fps"), "features": sorted(info.get("features", {}))}


def cache_key(cfg: Any) -> str:
    """Hash of the resolved preprocessing config and the source dataset (12 hex digits)."""
    from omegaconf import OmegaConf

    from hydra.utils import get_class

    from policies.preprocess import ArgusPreprocess

    pre = OmegaConf.to_container(cfg.preprocess, resolve=True)
    try:
        cls = get_class(str(pre.get("_target_", "")))
    except Exception:  # noqa: BLE001 - any unresolvable target is "not ARGUS"
        cls = None
    if not (isinstance(cls, type) and issubclass(cls, ArgusPreprocess)):
        raise ValueError(f"the canonical-view cache needs preprocess=argus; got preprocess._target_={pre.get('_target_')!r}")
    raw = bool((cfg.get("cache") or {}).get("raw", True))
    blob = json.dumps({"preprocess": pre, "source": _source_identity(Path(str(cfg.dataset.root))), **({} if raw else {"raw": False})},
                      sort_keys=True, default=str)
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def cache_paths(cfg: Any) -> dict[str, Path]:
    base = Path(str(cfg.cache.root)) / cache_key(cfg)
    return {"base": base, "shards": base / "shards", "dataset": base / "dataset"}


def _complete(root: Path) -> dict | None:
    p = root / MARKER
    return json.loads(p.read_text()) if p.exists() else None


def _frames_to_numpy(cols: Mapping[str, np.ndarray], features: Mapping[str, Any], i: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, ft in features.items():
        if k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
            continue
        v = np.asarray(cols[k][i])
        shape = tuple(ft["shape"])
        if ft["dtype"] == "image" and v.shape != shape and v.size == int(np.prod(shape)):
            v = v.reshape(shape)
        elif ft["dtype"] not in ("image", "video"):
            v = v.astype(ft["dtype"]).reshape(shape)
        out[k] = v
    return out


def build_shard(cfg: Any, shard: int = 0, num_shards: int = 1, batch_size: int = 16, device: str = "auto") -> Path:
    """Write shard ``shard`` of ``num_shards`` (episodes ``e % num_shards == shard``); returns its root."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from omegaconf import OmegaConf

    from argus.io import read_frames
    from policies.base import build_preprocess
    from policies.common import depth_key, image_key
    from policies.features import batch_to_device
    from policies.preprocess import ArgusPreprocess
    from runner.datasets import open_dataset_meta
    from runner.distributed import resolve_device

    if not (0 <= shard < num_shards):
        raise ValueError(f"shard must be in [0, num_shards={num_shards}); got {shard}")
    paths = cache_paths(cfg)
    out = paths["shards"] / f"{shard:04d}-of-{num_shards:04d}"
    if _complete(out):
        log.info("shard %s already complete", out)
        return out
    dev = resolve_device(device)
    meta = open_dataset_meta(cfg.dataset)
    pre = build_preprocess(OmegaConf.to_container(cfg.preprocess, resolve=True))  # as a head's config builds it
    if not isinstance(pre, ArgusPreprocess):
        raise ValueError("the canonical-view cache needs preprocess=argus")
    if pre.trainable:
        raise ValueError("the canonical-view cache needs a frozen layer; preprocess.features > 0 or canonical.learnable=true "
                         "train it (they render online: cache.enabled=false)")
    pre.check_features(meta.features, dataset=f"dataset {cfg.dataset.root}")
    pre = pre.to(dev).eval()
    src = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), depth_output_unit="m")
    h, w = pre.canonical_size()
    drop = {"timestamp", "frame_index", "episode_index", "index", "task_index"}
    if not bool((cfg.get("cache") or {}).get("raw", True)):  # canonical view only: what stock LeRobot policies train on
        drop |= {k for k in meta.features if k.startswith((IMAGE_PREFIX, DEPTH_PREFIX))}
    feats = {k: dict(v) for k, v in meta.features.items() if k not in drop}
    for v in feats.values():
        v["shape"] = tuple(v["shape"])
        if v["dtype"] == "video":  # decoded from the source, written as image frames
            v["dtype"] = "image"
            v.pop("video_info", None)
    feats[image_key(CANONICAL)] = {"dtype": "image", "shape": (h, w, 3), "names": ["height", "width", "channels"],
                                   "info": {"convention": "ARGUS canonical view (runner.view_cache); config in meta/argus_cache.json"}}
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    dst = LeRobotDataset.create(repo_id=f"argus_cache/{paths['base'].name}_{shard}", fps=meta.fps, features=feats, root=tmp,
                                robot_type=meta.robot_type, use_videos=False)
    tasks = {int(r): t for t, r in zip(meta.tasks.index, meta.tasks["task_index"])}
    ep = meta.episodes
    cams = pre.cameras
    n_frames = 0
    for e in range(meta.total_episodes):
        if e % num_shards != shard:
            continue
        lo, hi = int(ep["dataset_from_index"][e]), int(ep["dataset_to_index"][e])
        cols = read_frames(src, list(meta.features), rows=np.arange(lo, hi))  # PNG and video streams alike
        for s in range(0, hi - lo, batch_size):
            sl = slice(s, min(s + batch_size, hi - lo))
            batch: dict[str, torch.Tensor] = {}
            for c in cams:
                img = torch.from_numpy(np.ascontiguousarray(cols[image_key(c)][sl]))
                batch[image_key(c)] = img.permute(0, 3, 1, 2).float().div(255.0)[:, None]
                for k in calibration_keys(c):
                    batch[k] = torch.from_numpy(np.asarray(cols[k][sl], dtype=np.float32))[:, None]
                if pre.use_depth:
                    d = np.asarray(cols[depth_key(c)][sl], dtype=np.float32)
                    batch[depth_key(c)] = torch.from_numpy(d.reshape(d.shape[0], *d.shape[1:3]))[:, None]
            with torch.no_grad():
                views = pre(batch_to_device(batch, dev))["views"][:, 0, 0, :3]
            canon = (views.clamp(0, 1) * 255).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()
            for j in range(canon.shape[0]):
                i = s + j
                frame = _frames_to_numpy(cols, {k: v for k, v in feats.items() if k != image_key(CANONICAL)}, i)
                frame[image_key(CANONICAL)] = canon[j]
                frame["task"] = tasks[int(cols["task_index"][i])]
                dst.add_frame(frame)
                n_frames += 1
        dst.save_episode()
    dst.finalize()
    (tmp / MARKER).write_text(json.dumps({
        "key": paths["base"].name, "shard": shard, "num_shards": num_shards, "frames": n_frames,
        "preprocess": OmegaConf.to_container(cfg.preprocess, resolve=True), "source": _source_identity(Path(str(cfg.dataset.root))),
    }, indent=1, default=str))
    shutil.rmtree(out, ignore_errors=True)
    os.replace(tmp, out)
    log.info("wrote shard %s (%d frames)", out, n_frames)
    return out


def merge_shards(cfg: Any, num_shards: int) -> Path:
    """Aggregate the ``num_shards`` finished shards into ``<key>/dataset`` (LeRobot's aggregate)."""
    from lerobot.datasets.aggregate import aggregate_datasets

    paths = cache_paths(cfg)
    out = paths["dataset"]
    if _complete(out):
        return out
    shards = [paths["shards"] / f"{i:04d}-of-{num_shards:04d}" for i in range(num_shards)]
    missing = [str(s) for s in shards if not _complete(s)]
    if missing:
        raise ValueError(f"merge needs all {num_shards} shards finished; missing {missing}. Build them with shard=i num_shards={num_shards}")
    infos = [_complete(s) for s in shards]
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    if num_shards == 1:
        shutil.copytree(shards[0], tmp)
    else:
        repo_ids = [f"argus_cache/{paths['base'].name}_{i}" for i in range(num_shards)]
        try:
            aggregate_datasets(repo_ids=repo_ids, aggr_repo_id=f"argus_cache/{paths['base'].name}", roots=shards, aggr_root=tmp)
        except Exception as e:  # noqa: BLE001 - lerobot's aggregate cannot concat some column types (2-D arrays)
            log.warning("lerobot aggregate_datasets failed (%s: %s); merging by rewriting the episodes", type(e).__name__, e)
            shutil.rmtree(tmp, ignore_errors=True)
            _rewrite_merge(shards, tmp, f"argus_cache/{paths['base'].name}")
    marker = dict(infos[0], shard=None, num_shards=num_shards, frames=sum(i["frames"] for i in infos))
    (tmp / "meta").mkdir(parents=True, exist_ok=True)
    (tmp / MARKER).write_text(json.dumps(marker, indent=1, default=str))
    os.replace(tmp, out)
    log.info("merged %d shard(s) into %s", num_shards, out)
    return out


def _rewrite_merge(shards: Sequence[Path], out: Path, repo_id: str) -> None:
    """Merge datasets with identical features by re-adding their episodes in shard order."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    srcs = [LeRobotDataset(f"{repo_id}_{i}", root=s) for i, s in enumerate(shards)]
    meta = srcs[0].meta
    feats = {k: dict(v, shape=tuple(v["shape"])) for k, v in meta.features.items()
             if k not in ("timestamp", "frame_index", "episode_index", "index", "task_index")}
    dst = LeRobotDataset.create(repo_id=repo_id, fps=meta.fps, features=feats, root=out, robot_type=meta.robot_type, use_videos=False)
    for src in srcs:
        tasks = {int(r): t for t, r in zip(src.meta.tasks.index, src.meta.tasks["task_index"])}
        ep = src.meta.episodes
        for e in range(src.meta.total_episodes):
            lo, hi = int(ep["dataset_from_index"][e]), int(ep["dataset_to_index"][e])
            cols = src.hf_dataset.select(range(lo, hi)).with_format("numpy")[:]
            for i in range(hi - lo):
                frame = _frames_to_numpy(cols, src.meta.features, i)
                frame["task"] = tasks[int(cols["task_index"][i])]
                dst.add_frame(frame)
            dst.save_episode()
    dst.finalize()


def ensure_cache(cfg: Any, build: bool = True):
    """For ``cache.enabled=true``: build the cache if needed (``build``; one process: under torchrun
    rank 0 builds, the others wait and call with ``build=False``) and return a config that trains on
    it (``preprocess=none`` on the ``canonical`` camera of the cached dataset)."""
    from omegaconf import OmegaConf, open_dict

    paths = cache_paths(cfg)
    if not _complete(paths["dataset"]):
        if not build:
            raise ValueError(f"the canonical-view cache {paths['dataset']} is missing or incomplete (rank 0 builds it)")
        log.info("building the canonical-view cache %s", paths["dataset"])
        build_shard(cfg, 0, 1, device=str(cfg.get("device", "auto")))
        merge_shards(cfg, 1)
    new = OmegaConf.create(OmegaConf.to_container(cfg, resolve=False))
    with open_dict(new):
        new.dataset.root = str(paths["dataset"])
        new.dataset.repo_id = f"argus_cache/{paths['base'].name}"
        new.dataset.cameras = [CANONICAL]
        new.dataset.generate = None
        new.preprocess = {"_target_": "policies.preprocess.NonePreprocess", "cameras": [CANONICAL]}
        new.cache.enabled = False
        new.cache.key = paths["base"].name
    return new



def main(argv: Sequence[str] | None = None) -> int:
    """``python -m runner.view_cache <train overrides> [shard=i num_shards=n] [merge=true]``."""
    logging.basicConfig(level=logging.INFO, format="[%(name)s] %(message)s")

    def body(a: tuple[dict[str, Any], Any]) -> None:
        own, cfg = a
        if own["merge"]:
            print(merge_shards(cfg, own["num_shards"]))
        else:
            p = build_shard(cfg, own["shard"], own["num_shards"], batch_size=own["batch_size"], device=own["device"])
            if own["num_shards"] == 1:
                p = merge_shards(cfg, 1)
            print(p)

    return run_tool(argv, parse_args, body, __doc__)


CLI_OPTIONS = {"shard": 0, "num_shards": 1, "merge": False, "batch_size": 16, "device": "auto"}
"""This entry point's own ``key=value`` options; every other argument is a ``train.py`` Hydra override."""


def parse_args(argv: Sequence[str]) -> tuple[dict[str, Any], Any]:
    """Split the arguments into this tool's own typed options and ``train.py``'s overrides, and compose the
    training config from the latter (ValueError, one line, on a bad option or an override Hydra refuses)."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from argus.cli import convert

    own, rest = dict(CLI_OPTIONS), []
    for a in argv:
        k, sep, v = a.partition("=")
        if sep and k in own:
            own[k] = convert(k, v, CLI_OPTIONS[k])
        else:
            rest.append(a)
    if own["num_shards"] < 1 or not 0 <= own["shard"] < own["num_shards"]:
        raise ValueError(f"shard must be in [0, num_shards) and num_shards >= 1; got shard={own['shard']}, "
                         f"num_shards={own['num_shards']}")
    if own["batch_size"] < 1:
        raise ValueError(f"batch_size must be >= 1; got {own['batch_size']}")
    try:
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("train", overrides=rest)
    except (HydraException, OmegaConfBaseException) as e:
        first = next((ln.strip() for ln in str(e).splitlines() if ln.strip()), type(e).__name__)
        raise ValueError(f"bad train.py override among {rest}: {first}") from None
    return own, cfg

if __name__ == "__main__":
    sys.exit(main())
