"""LeRobot's own tools on the project's datasets: stock lerobot-train on the canonical-view cache."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import compose_train

from policies.cache import ensure_cache

pytestmark = pytest.mark.usefixtures("one_thread")


def test_stock_lerobot_train_on_the_canonical_view_cache(bench_dataset_root, tmp_path):
    cfg = compose_train(["experiment=smoke", "dataset=bench", f"dataset.root={bench_dataset_root}", "preprocess=argus",
                         "dataset.canonical.image_size=[64,64]", f"cache.root={tmp_path / 'cache'}", "cache.raw=false",
                         f"output_dir={tmp_path / 'run'}", "device=cpu"])
    root = ensure_cache(cfg).dataset.root
    info = (tmp_path / "cache").glob("*/dataset/meta/info.json")
    text = next(info).read_text()
    assert "observation.images.canonical" in text and "observation.images.cam0" not in text and "observation.depth" not in text
    out = tmp_path / "lerobot_out"
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_train", "--dataset.repo_id=argus/cache", f"--dataset.root={root}",
           "--policy.type=diffusion", "--policy.push_to_hub=false", "--policy.device=cpu",
           "--policy.pretrained_backbone_weights=null", "--policy.down_dims=[32,64]", "--policy.horizon=16",
           "--policy.n_action_steps=8", "--policy.crop_shape=[56,56]", "--steps=2", "--batch_size=2", "--num_workers=0",
           "--save_freq=2", "--env_eval_freq=0", "--wandb.enable=false", f"--output_dir={out}"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").exists()
