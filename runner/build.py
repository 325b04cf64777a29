"""From a composed config to a dataset, a preprocessing and a policy (``train.py``, ``eval.py``, caches).

``build(cfg)`` opens the dataset (made beforehand: :func:`runner.datasets.ensure_dataset`) with the ``delta_timestamps`` the head needs,
instantiates the preprocessing and the head, checks that they go together, computes the
normalisation statistics and, for ``precompute_views=true``, renders the canonical views once. The head's
config then describes it alone (``config.preprocess`` holds the preprocessing's node, its features the dims):
checkpoints store it and :func:`runner.checkpoint.policy_from_checkpoint` rebuilds the head from it.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import torch
from hydra.utils import instantiate
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from omegaconf import DictConfig, OmegaConf
from torch import nn

from policies.base import ArgusPolicyConfig, policy_class
from policies.common import ACTION, STATE
from policies.features import dataset_image_size, delta_timestamps
from policies.preprocess import ArgusPreprocess, PointCloudPreprocess, Preprocess
from policies.stats import compute_stats
from runner.datasets import open_dataset_meta
from runner.frames import InMemoryFrames, can_load_in_memory, precompute_clouds, precompute_views

__all__ = ["build", "check_pairing", "make_policy"]

log = logging.getLogger("argus.train")


def check_pairing(policy_config: Any, preprocess: Preprocess) -> None:
    """ValueError unless the head declares it takes this preprocessing (``accepts_preprocess``, None = any)."""
    ok = getattr(policy_config, "accepts_preprocess", None)
    if ok is not None and preprocess.name not in ok:
        want = " or ".join(f"preprocess={p}" for p in ok)
        raise ValueError(f"policy={policy_config.name} needs {want}; got preprocess={preprocess.name}")


def _instantiate(node: DictConfig, name: str) -> Any:
    """``hydra.utils.instantiate`` with a one-line ValueError naming the config group on failure."""
    from hydra.errors import InstantiationException

    try:
        return instantiate(node)
    except InstantiationException as e:
        cause = e.__cause__ or e
        if isinstance(cause, ValueError):
            raise ValueError(f"{name}: {cause}") from None
        raise ValueError(f"{name} config could not be built ({type(cause).__name__}: {cause})") from None


def build(cfg: DictConfig, device: torch.device | None = None) -> dict[str, Any]:
    """Dataset (with delta_timestamps), preprocessing and policy from a composed config."""
    meta = open_dataset_meta(cfg.dataset)
    preprocess: Preprocess = _instantiate(cfg.preprocess, "preprocess")
    if not isinstance(preprocess, Preprocess):
        raise ValueError(f"preprocess must build a policies.preprocess.Preprocess; got {type(preprocess).__name__}")
    pcfg = _instantiate(cfg.policy, "policy")
    check_pairing(pcfg, preprocess)
    if hasattr(pcfg, "resolved"):  # fields left to the preprocessing (e.g. KYC's relative actions), for the stats
        pcfg = pcfg.resolved(preprocess)
    preprocess.check_features(meta.features, dataset=f"dataset {cfg.dataset.root}")
    dts = delta_timestamps(pcfg, preprocess, meta.fps, meta.features)
    kwargs = {"depth_output_unit": "m"} if any(k.startswith("observation.depth.") for k in dts) else {}
    in_memory = cfg.dataset.get("in_memory", "auto")
    if in_memory not in ("auto", True, False):
        raise ValueError(f"dataset.in_memory must be auto, true or false; got {in_memory!r}")
    dataset = None
    if in_memory is not False:
        plain = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), **kwargs)
        if in_memory is True or can_load_in_memory(plain, list(dts)):
            dataset = InMemoryFrames(plain, dts)
    if dataset is None:
        dataset = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), delta_timestamps=dts, **kwargs)
    if cfg.get("precompute_views") and isinstance(preprocess, ArgusPreprocess) and (preprocess.trainable or preprocess.augments):
        log.info("precompute_views skipped: the ARGUS layer trains (features / learnable camera) or its inputs are "
                 "augmented per sample (dp_argus_robust), so it renders online")
    elif cfg.get("precompute_views") and isinstance(preprocess, ArgusPreprocess):
        if not isinstance(dataset, InMemoryFrames):
            raise ValueError("precompute_views=true needs the dataset in memory (dataset.in_memory=auto|true and an image dataset)")
        precompute_views(dataset, preprocess.to(device or "cpu"), progress=bool(cfg.get("progress", True)))
    elif cfg.get("precompute_views") and isinstance(preprocess, PointCloudPreprocess):  # controls (dp3): each frame's cloud once

        if not isinstance(dataset, InMemoryFrames):
            raise ValueError("precompute_views=true needs the dataset in memory (dataset.in_memory=auto|true and an image dataset)")
        precompute_clouds(dataset, preprocess.to(device or "cpu"), progress=bool(cfg.get("progress", True)))
    state_dim = int(meta.features[STATE]["shape"][0])
    action_dim = int(meta.features[ACTION]["shape"][0])
    image_size = dataset_image_size(meta.features, preprocess.cameras)
    stats = compute_stats(plain if in_memory is not False else dataset, pcfg)
    pcfg.preprocess = OmegaConf.to_container(cfg.preprocess, resolve=True)  # the config alone rebuilds the policy
    policy = make_policy(pcfg, preprocess, state_dim, action_dim, image_size, stats)
    if device is not None:
        policy.to(device)
    return {"dataset": dataset, "meta": meta, "preprocess": preprocess, "policy_config": pcfg, "policy": policy,
            "cfg": cfg}


def make_policy(config: Any, preprocess: Preprocess, state_dim: int, action_dim: int, image_size: tuple[int, int],
                stats: Mapping[str, Mapping[str, object]] | None = None) -> nn.Module:
    """Head for ``config`` (a :class:`~policies.dp.DPConfig` or :class:`~policies.dda.DDAConfig`) from parts already
    built: its policy class (:func:`policies.base.policy_class`, ``argus_dp`` / ``argus_dda``), whose config then
    records the dims (set ``config.preprocess`` to the preprocessing's Hydra node, as :func:`build` does, for it to be
    rebuilt from the config alone: ``policy_class(config)(config)``)."""
    if not isinstance(config, ArgusPolicyConfig):
        raise ValueError(f"policy config must be a DPConfig or DDAConfig (type argus_dp / argus_dda); got {type(config).__name__}")
    return policy_class(config)(config, preprocess, state_dim, action_dim, image_size, stats)
