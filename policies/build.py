"""From a composed config to a dataset, a preprocessing and a policy (``train.py``, ``eval.py``, caches).

``build(cfg)`` opens (or first generates) the dataset with the ``delta_timestamps`` the head needs,
instantiates the preprocessing and the head, checks that they go together, computes the
normalisation statistics and, for ``precompute_views=true``, renders the canonical views once;
``rebuild_policy(signature)`` rebuilds the head a checkpoint describes.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf
from torch import nn

from policies.common import ACTION, STATE
from policies.factory import compute_stats, dataset_image_size, delta_timestamps, make_policy
from policies.preprocess import ArgusPreprocess, PointCloudPreprocess, Preprocess

__all__ = ["open_dataset_meta", "check_generated", "check_pairing", "build", "rebuild_policy"]

log = logging.getLogger("argus.train")


BENCH_KINDS = {"bench": "tabletop", "metaworld": "metaworld"}
"""``dataset.generate.kind`` -> the benchmark (:data:`argus_bench.generate.BENCHMARKS`) that writes it."""


def open_dataset_meta(dcfg: DictConfig):
    """Dataset metadata, generating the dataset first (a benchmark's or the synthetic one) when configured and missing."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    root = Path(str(dcfg.root))
    if not (root / "meta" / "info.json").exists():
        gen = dcfg.get("generate")
        if gen is not None and gen.get("kind") in BENCH_KINDS:
            from argus_bench.generate import BENCHMARKS

            bench = BENCHMARKS[BENCH_KINDS[gen.kind]]()
            log.info("generating %d %s %s/%s demonstrations at %d px in %s", int(gen.episodes), BENCH_KINDS[gen.kind],
                     dcfg.task, dcfg.regime, int(gen.image_size), root)
            bench.generate(bench.config(task=str(dcfg.task), regime=str(dcfg.regime), episodes=int(gen.episodes),
                                        root=str(root), repo_id=str(dcfg.repo_id), seed=int(gen.get("seed", 0)),
                                        image_size=int(gen.image_size)))
        elif gen is not None and gen.get("kind", "synthetic") == "synthetic":
            from policies.synthetic import make_synthetic_dataset

            log.info("generating synthetic dataset at %s", root)
            make_synthetic_dataset(root, episodes=int(gen.episodes), steps=int(gen.steps), image_size=tuple(gen.image_size),
                                   cameras=tuple(dcfg.cameras), regime=str(dcfg.get("regime", "fixed")), seed=int(gen.seed),
                                   repo_id=str(dcfg.repo_id))
        else:
            hint = dcfg.get("hint") or "python -m argus_bench.generate task=<task> regime=<fixed|diverse> episodes=<N> root=<dir>"
            raise ValueError(f"dataset.root must be a LeRobot dataset; got {str(root)!r} (no meta/info.json). Write one with: {hint}")
    else:
        check_generated(dcfg, root)
    return LeRobotDatasetMetadata(str(dcfg.repo_id), root=root)


def check_generated(dcfg: DictConfig, root: Path) -> None:
    """ValueError when ``root`` holds a benchmark dataset generated otherwise than ``dataset.generate`` asks
    (another task, regime, demonstration count, seed or image size): a stale root would train silently on it."""
    import json

    gen = dcfg.get("generate")
    meta = root / "meta" / "argus_bench.json"
    if gen is None or gen.get("kind") not in BENCH_KINDS or not meta.is_file():
        return
    have = json.loads(meta.read_text()).get("config", {})
    want = {"task": str(dcfg.task), "regime": str(dcfg.regime), "episodes": int(gen.episodes),
            "seed": int(gen.get("seed", 0)), "image_size": int(gen.image_size)}
    diff = {k: (have.get(k), v) for k, v in want.items() if k in have and have.get(k) != v}
    if diff:
        raise ValueError(f"dataset.root {str(root)!r} was generated with "
                         + ", ".join(f"{k}={a!r}" for k, (a, _) in diff.items()) + "; the config asks for "
                         + ", ".join(f"{k}={b!r}" for k, (_, b) in diff.items())
                         + " (point dataset.root elsewhere, or delete it to regenerate)")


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
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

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
        from policies.data import InMemoryFrames, can_load_in_memory

        plain = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), **kwargs)
        if in_memory is True or can_load_in_memory(plain, list(dts)):
            dataset = InMemoryFrames(plain, dts)
    if dataset is None:
        dataset = LeRobotDataset(str(cfg.dataset.repo_id), root=str(cfg.dataset.root), delta_timestamps=dts, **kwargs)
    if cfg.get("precompute_views") and isinstance(preprocess, ArgusPreprocess) and preprocess.trainable:
        log.info("precompute_views skipped: the ARGUS layer trains (features / learnable camera), so it renders online")
    elif cfg.get("precompute_views") and isinstance(preprocess, ArgusPreprocess):
        from policies.data import InMemoryFrames, precompute_views

        if not isinstance(dataset, InMemoryFrames):
            raise ValueError("precompute_views=true needs the dataset in memory (dataset.in_memory=auto|true and an image dataset)")
        precompute_views(dataset, preprocess.to(device or "cpu"), progress=bool(cfg.get("progress", True)))
    elif cfg.get("precompute_views") and isinstance(preprocess, PointCloudPreprocess):  # controls (dp3): each frame's cloud once
        from policies.data import InMemoryFrames, precompute_clouds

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
    policy_sig = OmegaConf.to_container(cfg.policy, resolve=True)
    for k in ("action_mode", "crop_ratio"):  # store what the preprocessing filled in: the checkpoint stays exact
        if k in policy_sig and policy_sig[k] is None:
            policy_sig[k] = getattr(pcfg, k)
    signature = {
        "policy": policy_sig,
        "preprocess": OmegaConf.to_container(cfg.preprocess, resolve=True),
        "state_dim": state_dim, "action_dim": action_dim, "image_size": list(image_size),
    }
    rec = getattr(getattr(preprocess, "layer", None), "reconstruction", None)
    if rec is not None:  # its weights are not saved when its config rebuilds them: record what they were
        signature["reconstruction"] = rec.identity()
    return {"dataset": dataset, "meta": meta, "preprocess": preprocess, "policy_config": pcfg, "policy": policy,
            "signature": signature, "cfg": cfg}


def rebuild_policy(signature: Mapping[str, Any]) -> nn.Module:
    """The policy a checkpoint's ``signature`` describes (weights still to be loaded)."""
    preprocess = instantiate(OmegaConf.create(signature["preprocess"]))
    pcfg = instantiate(OmegaConf.create(signature["policy"]))
    pcfg.preprocess = dict(signature["preprocess"])
    return make_policy(pcfg, preprocess, signature["state_dim"], signature["action_dim"], tuple(signature["image_size"]))
