"""Canonical-view cache: shards merge into one dataset equal to the online ARGUS views; invalidation; training from it."""

from __future__ import annotations

import json

import pytest
import torch
from conftest import compose_train

from argus_bench.tabletop.dataset import load_dataset
from runner.view_cache import CANONICAL, build_shard, cache_key, cache_paths, ensure_cache, merge_shards
from runner.build import build
from runner.train_loop import train

pytestmark = pytest.mark.usefixtures("one_thread")


def cfg_for(data_dir, tmp_path, *overrides):
    return compose_train(["experiment=smoke", f"paths.data_dir={data_dir}", f"paths.cache_dir={tmp_path / 'cache'}",
                          f"dataset.root={data_dir / 'nocalib'}", f"output_dir={tmp_path / 'run'}", "progress=false", *overrides])


def test_cache_shards_merge_and_match_online_views(synthetic_data_dir, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ovr = [f"dataset.root={synthetic_data_dir / 'synthetic_fixed'}", "dataset.repo_id=argus/synthetic_fixed", "preprocess=argus"]
    cfg = cfg_for(synthetic_data_dir, tmp_path, *ovr)
    # episodes 0, 2, 4 -> shard 0; 1, 3, 5 -> shard 1
    s0, s1 = build_shard(cfg, 0, 2, device="cpu"), build_shard(cfg, 1, 2, device="cpu")
    assert json.loads((s0 / "meta" / "argus_cache.json").read_text())["frames"] == 60
    merged = merge_shards(cfg, 2)
    assert merged == cache_paths(cfg)["dataset"]
    ds = LeRobotDataset("x", root=merged)
    assert ds.num_episodes == 6 and ds.num_frames == 120
    assert f"observation.images.{CANONICAL}" in ds.meta.features and "camera.cam0.K" in ds.meta.features
    src = load_dataset(synthetic_data_dir / "synthetic_fixed")  # depth maps in metres, as training reads them
    pre = build(cfg)["preprocess"].eval()
    for m, s in ((0, 0), (25, 45), (70, 30)):  # merged frame -> source frame (merged ep 1 = source ep 2, ep 3 = source ep 1)
        item = src[s]
        torch.testing.assert_close(ds[m]["observation.state"], item["observation.state"])
        batch = {k: v[None, None] for k, v in item.items() if isinstance(v, torch.Tensor) and k.startswith(("observation.", "camera."))}
        online = pre(batch)["views"][0, 0, 0]
        assert (ds[m][f"observation.images.{CANONICAL}"] - online).abs().max() <= 1 / 255 + 1e-6


def test_cache_key_invalidation_and_training_from_cache(synthetic_data_dir, tmp_path):
    ovr = [f"dataset.root={synthetic_data_dir / 'synthetic_fixed'}", "dataset.repo_id=argus/synthetic_fixed", "preprocess=argus"]
    cfg = cfg_for(synthetic_data_dir, tmp_path, *ovr)
    assert cache_key(cfg) == cache_key(cfg_for(synthetic_data_dir, tmp_path, *ovr))
    assert cache_key(cfg) != cache_key(cfg_for(synthetic_data_dir, tmp_path, *ovr, "dataset.canonical.fov_deg=50"))
    assert cache_key(cfg) != cache_key(cfg_for(synthetic_data_dir, tmp_path, *ovr, "reconstruction.stride=2"))
    with pytest.raises(ValueError, match="needs preprocess=argus"):
        cache_key(cfg_for(synthetic_data_dir, tmp_path, *ovr[:2], "preprocess=none"))
    # cache.enabled=true builds once, then DP trains on the canonical camera with preprocess=none
    out = train(cfg_for(synthetic_data_dir, tmp_path, *ovr, "cache.enabled=true", "steps=3"))
    assert len(out["losses"]) == 3
    new = ensure_cache(cfg)
    assert list(new.dataset.cameras) == [CANONICAL] and new.preprocess._target_.endswith("NonePreprocess")
    assert out["policy"].preprocess.cameras == [CANONICAL]
