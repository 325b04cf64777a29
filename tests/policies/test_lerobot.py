"""LeRobot's own tools on the project's datasets: stock lerobot-train on the canonical-view cache."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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


def test_argus_diffusion_plugin_trains_with_lerobot_train_and_acts(bench_dataset_root, tmp_path):
    """The installed plugin: lerobot-train --policy.type=argus_diffusion on a benchmark dataset, then the
    saved policy (without the frozen layer) reloads and acts from raw cameras + calibration."""
    import torch
    import yaml

    out = tmp_path / "lerobot_out"
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_train", "--dataset.repo_id=argus/bench", f"--dataset.root={bench_dataset_root}",
           "--policy.type=argus_diffusion", "--policy.push_to_hub=false", "--policy.device=cpu", "--policy.down_dims=[32,64]",
           "--policy.horizon=16", "--policy.n_action_steps=8", "--policy.n_obs_steps=1", "--policy.canonical_image_size=[64,64]",
           "--steps=2", "--batch_size=2", "--num_workers=0", "--save_freq=2", "--env_eval_freq=0", "--wandb.enable=false",
           f"--output_dir={out}"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    saved = out / "checkpoints" / "000002" / "pretrained_model"
    from safetensors.torch import load_file

    assert not any(k.startswith("renderer.") for k in load_file(str(saved / "model.safetensors")))

    import lerobot_policy_argus  # noqa: F401 - registers argus_diffusion
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot_policy_argus.modeling_argus_diffusion import ArgusDiffusionPolicy

    policy = ArgusDiffusionPolicy.from_pretrained(saved).eval()
    item = LeRobotDataset("argus/bench", root=bench_dataset_root)[5]
    obs = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor) and k.startswith(("observation.", "camera."))}
    policy.reset()
    assert policy.select_action(dict(obs)).shape == (1, 5)
    # fixed cameras: the calibration from a file when the observation carries none
    bare = {k: v for k, v in obs.items() if not k.startswith("camera.")}
    with pytest.raises(ValueError, match="calibration_file"):
        policy.reset()
        policy.select_action(dict(bare))
    cal = {c: {"K": obs[f"camera.{c}.K"].reshape(3, 3).tolist(), "T_world_cam": obs[f"camera.{c}.T_world_cam"].reshape(4, 4).tolist(),
               "image_size": [32, 32]} for c in ("cam0", "cam1")}
    (tmp_path / "cams.yaml").write_text(yaml.safe_dump({"frame": "robot_base", "cameras": cal}))
    policy.config.calibration_file = str(tmp_path / "cams.yaml")
    fixed = ArgusDiffusionPolicy(policy.config)
    fixed.load_state_dict(policy.state_dict())
    fixed.eval().reset()
    torch.manual_seed(0)
    a = fixed.select_action(dict(bare))
    fixed.reset()
    torch.manual_seed(0)
    torch.testing.assert_close(a, fixed.select_action(dict(obs)))  # the file gives the same view as the dataset's calibration
    # the benchmark evaluates the LeRobot policy through the same batched loop (eval.py policy_path=...)
    ev = tmp_path / "eval"
    r = subprocess.run([sys.executable, "eval.py", f"policy_path={saved}", "env.regions=[a]", "env.episodes_per_region=2",
                        "env.max_steps=3", "device=cpu", "progress=false", "env.videos_per_region=0", f"hydra.run.dir={ev}"],
                       capture_output=True, text=True, timeout=600, cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0, r.stderr[-3000:]
    import json

    res = json.loads((ev / "results.json").read_text())
    assert res["method"] == "argus_diffusion" and len(res["episodes"]) == 2 and all(e["steps"] == 3 for e in res["episodes"])
    # and LeRobot's own evaluation loop in the benchmark: --env.type=argus_bench (registered by the plugin)
    le = tmp_path / "lerobot_eval"
    r = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={saved}", "--policy.device=cpu",
                        "--env.type=argus_bench", "--env.task=pick_place", "--env.cameras=c", "--env.image_size=32",
                        "--env.episode_length=3", "--eval.n_episodes=2", "--eval.batch_size=2", "--eval.use_async_envs=false",
                        "--seed=0", f"--output_dir={le}"], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    info = json.loads((le / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 2


def test_argus_processor_step_renders_what_the_policy_renders(bench_dataset_root):
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.processor import DataProcessorPipeline
    from lerobot.processor.converters import transition_to_batch

    from lerobot_policy_argus import CANONICAL_KEY, ArgusCanonicalViewStep
    from lerobot_policy_argus.canonical import ArgusViewSettings, CanonicalRenderer
    from lerobot_policy_argus.processor_argus_diffusion import batch_to_transition_with_calibration

    item = LeRobotDataset("argus/bench", root=bench_dataset_root)[3]
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor) and k.startswith(("observation.", "camera."))}
    step = ArgusCanonicalViewStep(canonical_image_size=[48, 48])
    pipe = DataProcessorPipeline(steps=[step], to_transition=batch_to_transition_with_calibration, to_output=transition_to_batch)
    out = pipe(dict(batch))
    want = CanonicalRenderer(ArgusViewSettings(canonical_image_size=[48, 48]))(batch)[CANONICAL_KEY]
    assert out[CANONICAL_KEY].shape == (1, 3, 48, 48) and float(out[CANONICAL_KEY].amax()) > 0.1
    torch.testing.assert_close(out[CANONICAL_KEY], want)
    assert step.get_config()["canonical_image_size"] == [48, 48]
