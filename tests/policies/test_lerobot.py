"""The heads as LeRobot policies (argus_dp / argus_dda): train.py's pretrained_model/, LeRobot's CLIs, processors."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import compose_train

from runner.view_cache import ensure_cache

pytestmark = pytest.mark.usefixtures("one_thread")
REPO = Path(__file__).resolve().parents[2]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=cwd)


def _obs(batch: dict, n_obs: int) -> dict:
    return {k: v[:, :n_obs] if k.startswith(("observation.", "camera.")) else v for k, v in batch.items()
            if k.startswith(("observation.", "camera."))}


def _batch(dataset, n: int = 3) -> dict:
    return torch.utils.data.default_collate([dataset[i] for i in range(0, 3 * n, 3)])


@pytest.fixture(scope="module")
def bench_run(bench_dataset_root, tmp_path_factory):
    """train.py (DP + ARGUS, tiny) on the benchmark dataset: 2 steps, so checkpoints/last.pt and pretrained_model/."""
    from runner.train_loop import train

    out = tmp_path_factory.mktemp("bench_run")
    torch.set_num_threads(1)
    cfg = compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
                         "dataset.canonical.image_size=[32,32]", "steps=2", "save_freq=2", "batch_size=4",
                         f"output_dir={out}", "progress=false"])
    train(cfg)
    return out


@pytest.mark.parametrize("head", ["dp", "dda"])
def test_train_py_writes_a_pretrained_model_that_acts_as_its_checkpoint(synthetic_data_dir, tmp_path, head):
    from runner.build import build
    from policies.dda import DiffuserActorHead
    from policies.dp import DiffusionPolicyHead
    from policies.base import config_dict
    from runner.checkpoint import load_checkpoint
    from runner.closed_loop import load_policy
    from runner.train_loop import train

    exp = {"dp": ["experiment=smoke", "preprocess=argus"], "dda": ["experiment=smoke_dda", "preprocess=none"]}[head]
    cfg = compose_train(exp + [f"paths.data_dir={synthetic_data_dir}", f"output_dir={tmp_path}", "progress=false",
                               "steps=3", "save_freq=2", "batch_size=4"])
    train(cfg)
    saved = tmp_path / "pretrained_model"
    names = sorted(p.name for p in saved.iterdir())
    assert {"config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"} <= set(names)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".pretrained_model")]  # no temporary left behind
    conf = json.loads((saved / "config.json").read_text())
    assert conf["type"] == f"argus_{head}" and conf["preprocess"]["_target_"].startswith("policies.preprocess.")
    # one description of the head: the checkpoint stores the config.json that export writes, and load_policy rebuilds
    # the head from it through its policy class (the config it then holds is that one again)
    stored = load_checkpoint(tmp_path / "checkpoints" / "last.pt")["policy_config"]
    assert conf == stored

    cls = {"dp": DiffusionPolicyHead, "dda": DiffuserActorHead}[head]
    native = cls.from_pretrained(saved)
    ckpt, _ = load_policy(tmp_path / "checkpoints" / "last.pt")  # the train.py way: EMA weights
    raw, _ = load_policy(tmp_path / "checkpoints" / "last.pt", use_ema=False)
    obs = _obs(_batch(build(cfg)["dataset"]), native.config.n_obs_steps)
    noise = torch.randn(3, *native.noise_shape, generator=torch.Generator().manual_seed(0))

    def act(p):
        torch.manual_seed(1)  # DDA's DDPM steps draw their own noise
        return p.predict_action_chunk(obs, noise=noise)

    torch.testing.assert_close(act(native), act(ckpt), rtol=0, atol=0)
    assert not torch.equal(act(native), act(raw))  # it is the EMA, not the raw weights
    assert native.state_dict().keys() == ckpt.state_dict().keys()
    assert config_dict(ckpt.config) == config_dict(native.config) == stored


def test_reloaded_pipeline_delivers_the_calibration(bench_run, bench_dataset_root):
    """LeRobot's own make_pre_post_processors(pretrained_path=...) on a LeRobot dataset batch (camera.* at top level,
    no time axis, depth in mm) and on a rollout observation (observation.camera.*): the policy gets camera.*."""
    import lerobot_policy_argus  # noqa: F401 - what LeRobot's CLIs import: registers argus_dp, the converter
    from lerobot.configs import PreTrainedConfig
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors

    from policies.dp import DiffusionPolicyHead
    from policies.features import delta_timestamps

    saved = bench_run / "pretrained_model"
    cfg = PreTrainedConfig.from_pretrained(saved)
    policy = DiffusionPolicyHead.from_pretrained(saved)
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(saved))
    meta = LeRobotDataset("argus/bench", root=bench_dataset_root).meta
    lerobot_dts = {k: [i / meta.fps for i in cfg.observation_delta_indices] for k in cfg.input_features}  # as lerobot-train
    lerobot_dts["action"] = [i / meta.fps for i in cfg.action_delta_indices]
    mm = _batch(LeRobotDataset("argus/bench", root=bench_dataset_root, delta_timestamps=lerobot_dts))
    assert mm["camera.cam0.K"].shape == (3, 9)  # LeRobot gives calibration no time axis
    got = pre(dict(mm))
    assert got["camera.cam0.K"].shape == (3, 2, 9) and got["camera.cam1.T_world_cam"].shape == (3, 2, 16)
    torch.testing.assert_close(got["camera.cam0.K"][:, 1], mm["camera.cam0.K"])
    # what train.py feeds the head: metres, calibration per observation step
    dts = delta_timestamps(policy.config, policy.preprocess, meta.fps, meta.features)
    metres = _batch(LeRobotDataset("argus/bench", root=bench_dataset_root, depth_output_unit="m", delta_timestamps=dts))
    torch.testing.assert_close(got["observation.depth.cam0"], metres["observation.depth.cam0"])
    noise = torch.randn(3, *policy.noise_shape, generator=torch.Generator().manual_seed(0))
    a = policy.predict_action_chunk(_obs(got, 2), noise=noise)
    torch.testing.assert_close(a, policy.predict_action_chunk(_obs(metres, 2), noise=noise), rtol=1e-4, atol=1e-5)
    policy.train()
    loss, _ = policy(got)
    assert torch.isfinite(loss)
    # a rollout observation (lerobot-eval): calibration arrives as observation.camera.*
    policy.eval()
    step = {k: v[:, -1] for k, v in got.items() if k.startswith(("observation.images.", "observation.depth.", "observation.state"))}
    step["observation.depth.cam0"] = step["observation.depth.cam0"][:, 0] * 1000.0  # the env's [B, H, W] in mm
    step["observation.depth.cam1"] = step["observation.depth.cam1"][:, 0] * 1000.0
    step.update({f"observation.{k}": v for k, v in mm.items() if k.startswith("camera.")})
    out = pre(step)
    assert not any(k.startswith("observation.camera.") for k in out) and out["camera.cam1.K"].shape == (3, 9)
    policy.reset()
    assert post(policy.select_action(out)).shape == (3, 5)


def test_eval_py_and_lerobot_eval_load_the_pretrained_model(bench_run, tmp_path):
    """eval.py policy_path= runs the benchmark loop with the native class, episode for episode as the checkpoint;
    lerobot-eval --policy.path= with --env.type=argus_bench runs it too."""
    from runner.closed_loop import evaluate_checkpoint

    saved = bench_run / "pretrained_model"
    env = {"task": "pick_place", "regions": ["a", "c"], "episodes_per_region": 1, "seed": 0, "image_size": None,
           "max_steps": 3, "videos_per_region": 0, "num_envs": None}
    common = {"env": env, "device": "cpu", "use_ema": True, "progress": False}
    ck = evaluate_checkpoint({**common, "checkpoint": str(bench_run / "checkpoints" / "last.pt"), "out_dir": str(tmp_path / "a")})
    pp = evaluate_checkpoint({**common, "policy_path": str(saved), "out_dir": str(tmp_path / "b")})
    assert pp.method == "argus_dp" and [e["final_state"] for e in pp.episodes] == [e["final_state"] for e in ck.episodes]
    assert [e["steps"] for e in pp.episodes] == [3, 3]

    r = _run([sys.executable, "eval.py", f"policy_path={saved}", "env.regions=[b]", "env.episodes_per_region=1",
              "env.max_steps=2", "device=cpu", "progress=false", "env.videos_per_region=0", f"hydra.run.dir={tmp_path / 'ev'}"], REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((tmp_path / "ev" / "results.json").read_text())["method"] == "argus_dp"

    le = tmp_path / "lerobot_eval"
    r = _run([sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={saved}", "--policy.device=cpu",
              "--env.type=argus_bench", "--env.task=pick_place", "--env.cameras=c", "--env.image_size=32",
              "--env.episode_length=3", "--eval.n_episodes=2", "--eval.batch_size=2", "--eval.use_async_envs=false",
              "--seed=0", f"--output_dir={le}"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((le / "eval_info.json").read_text())["overall"]["n_episodes"] == 2


def test_lerobot_train_trains_argus_dp(bench_dataset_root, tmp_path):
    """lerobot-train --policy.type=argus_dp on a benchmark dataset: finite losses, a folder the native class loads."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from policies.dp import DiffusionPolicyHead

    out = tmp_path / "lerobot_out"
    cmd = [sys.executable, "-m", "lerobot.scripts.lerobot_train", "--dataset.repo_id=argus/bench", f"--dataset.root={bench_dataset_root}",
           "--policy.type=argus_dp", "--policy.device=cpu", "--policy.down_dims=[32,64]", "--policy.backbone_stages=1",
           "--policy.n_groups=4", "--policy.diffusion_step_embed_dim=32", "--policy.spatial_softmax_num_keypoints=16",
           "--policy.preprocess=argus dataset.canonical.image_size=[32,32]", "--steps=2", "--batch_size=2", "--num_workers=0",
           "--save_freq=2", "--log_freq=1", "--env_eval_freq=0", "--wandb.enable=false", f"--output_dir={out}"]
    r = _run(cmd, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    losses = [float(x) for x in re.findall(r"\bloss:([-\d.e+naif]+)", r.stdout + r.stderr)]
    assert len(losses) == 2 and all(math.isfinite(x) for x in losses), losses
    saved = out / "checkpoints" / "000002" / "pretrained_model"
    policy = DiffusionPolicyHead.from_pretrained(saved)
    assert policy.config.preprocess["layer"]["canonical"]["image_size"] == [32, 32]  # the preset, composed once
    item = LeRobotDataset("argus/bench", root=bench_dataset_root, depth_output_unit="m")[5]
    obs = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor) and k.startswith(("observation.", "camera."))}
    policy.reset()
    assert policy.select_action(obs).shape == (1, 5)


def test_configs_are_lerobot_configs_and_hydra_nodes(tmp_path):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class

    from policies.base import hydra_node
    from policies.dda import DDAConfig, DiffuserActorHead
    from policies.dp import DiffusionPolicyHead, DPConfig

    assert PreTrainedConfig.get_choice_class("argus_dp") is DPConfig and PreTrainedConfig.get_choice_class("argus_dda") is DDAConfig
    assert get_policy_class("argus_dp") is DiffusionPolicyHead and get_policy_class("argus_dda") is DiffuserActorHead
    c = DPConfig(horizon=8, n_action_steps=4, down_dims=[16, 32], crop_shape=[20, 20], preprocess="kyc")
    assert c.crop_shape == (20, 20) and c.normalization_mapping["STATE"].value == "IDENTITY"
    c._save_pretrained(tmp_path)
    back = PreTrainedConfig.from_pretrained(tmp_path)
    assert type(back) is DPConfig and back.down_dims == (16, 32) and back.horizon == 8 and back.preprocess == "kyc"
    with pytest.raises(ValueError, match="horizon must be a multiple"):
        DPConfig(horizon=10)
    with pytest.raises(ValueError, match="depth_unit"):
        DDAConfig(depth_unit="cm")
    # the Hydra node is the dataclass: every hyper-parameter at its default, no LeRobot plumbing
    node = hydra_node(DPConfig)
    assert node["_target_"] == "policies.dp.DPConfig" and node["horizon"] == 16 and node["down_dims"] == [256, 512, 1024]
    assert not {"device", "input_features", "preprocess", "push_to_hub"} & set(node)
    cfg = compose_train(["experiment=smoke", "policy.horizon=8"])
    assert cfg.policy.horizon == 8 and cfg.policy.beta_start == DPConfig.beta_start
    from hydra.errors import ConfigCompositionException

    with pytest.raises(ConfigCompositionException):
        compose_train(["experiment=smoke", "policy.horizn=8"])


def test_argus_processor_step_renders_what_the_policy_renders(bench_dataset_root, tmp_path):
    """argus_canonical_view (the ARGUS view for LeRobot's other policies) is policies.preprocess.ArgusPreprocess."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.processor import DataProcessorPipeline
    from lerobot.processor.converters import transition_to_batch

    from policies.base import build_preprocess, preprocess_node
    from policies.lerobot_pipeline import (ArgusCanonicalViewStep, CalibrationStep, DepthToMetresStep,
                                    batch_to_transition_with_calibration)

    item = LeRobotDataset("argus/bench", root=bench_dataset_root)[3]  # depth in mm
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor) and k.startswith(("observation.", "camera."))}
    preset = "argus dataset.canonical.image_size=[48,48]"
    steps = [CalibrationStep(), DepthToMetresStep("mm"), ArgusCanonicalViewStep(preset)]
    pipe = DataProcessorPipeline(steps=steps, to_transition=batch_to_transition_with_calibration, to_output=transition_to_batch)
    out = pipe(dict(batch))["observation.images.canonical"]
    pre = build_preprocess(preprocess_node(preset))
    metres = {k: (v * 1e-3 if k.startswith("observation.depth.") else v)[:, None] for k, v in batch.items()}  # mm -> m
    want = pre(metres)["views"][:, 0, 0]
    assert out.shape == (1, 3, 48, 48) and float(out.amax()) > 0.1
    torch.testing.assert_close(out, want)
    pipe.save_pretrained(tmp_path, config_filename="p.json")
    again = DataProcessorPipeline.from_pretrained(tmp_path, config_filename="p.json",
                                                  to_transition=batch_to_transition_with_calibration, to_output=transition_to_batch)
    torch.testing.assert_close(again(dict(batch))["observation.images.canonical"], want)


def test_stock_lerobot_train_on_the_canonical_view_cache(bench_dataset_root, tmp_path):
    cfg = compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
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
    r = _run(cmd, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (out / "checkpoints" / "000002" / "pretrained_model" / "model.safetensors").exists()


def test_pretrained_model_leaves_out_the_frozen_reconstruction(bench_dataset_root, tmp_path):
    """With reconstruction=vggt (tiny reference weights) the folder holds no VGGT weights; the config rebuilds them."""
    import shutil

    from safetensors.torch import load_file

    from runner.build import build
    from policies.dp import DiffusionPolicyHead
    from runner.export import export_pretrained

    tiny = REPO / "tests" / "data" / "vggt" / "tiny"
    weights = tmp_path / "vggt.safetensors"
    shutil.copy(tiny / "weights.safetensors", weights)
    cfg = compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
                         "dataset.canonical.image_size=[32,32]", "reconstruction=vggt", f"reconstruction.weights={weights}",
                         f"reconstruction.config={tiny / 'config.json'}", "reconstruction.image_width=56",
                         f"output_dir={tmp_path / 'run'}", "device=cpu"])
    b = build(cfg)
    policy = b["policy"].eval()
    saved = export_pretrained(policy, tmp_path / "pretrained_model")
    keys = load_file(str(saved / "model.safetensors")).keys()
    assert keys and not any(".reconstruction." in k for k in keys)
    again = DiffusionPolicyHead.from_pretrained(saved)
    obs = _obs(_batch(b["dataset"], 2), 2)
    noise = torch.randn(2, *policy.noise_shape, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(again.predict_action_chunk(obs, noise=noise), policy.predict_action_chunk(obs, noise=noise))
