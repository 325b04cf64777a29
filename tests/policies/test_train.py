"""train.py: exact resume, atomic checkpoints, config mismatch and CLI error messages."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import REPO, compose_train

from runner.checkpoint import atomic_torch_save, load_checkpoint
from runner.train_loop import TrainingInterrupted, train

pytestmark = pytest.mark.usefixtures("one_thread")


def smoke(data_dir, out_dir, *overrides: str):
    return compose_train(["experiment=smoke", f"paths.data_dir={data_dir}", f"output_dir={out_dir}", "progress=false", *overrides])


def losses(run_dir: Path) -> list[float]:
    return [json.loads(ln)["loss"] for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]


def test_resume_reproduces_the_loss_curve(synthetic_data_dir, tmp_path):
    # 10 steps; 6 batches per epoch (96 frames... / 16) so the run crosses an epoch boundary
    common = ["preprocess=argus", "steps=10", "batch_size=16", "ema.enabled=true"]
    full = train(smoke(synthetic_data_dir, tmp_path / "full", *common, "save_freq=100"))
    # killed after step 7, last checkpoint at step 4, then resumed
    with pytest.raises(TrainingInterrupted):
        train(smoke(synthetic_data_dir, tmp_path / "cut", *common, "save_freq=4", "debug.interrupt_after_step=7"))
    assert load_checkpoint(tmp_path / "cut" / "checkpoints" / "last.pt")["step"] == 4
    train(smoke(synthetic_data_dir, tmp_path / "cut", *common, "save_freq=4", "resume=true"))
    assert losses(tmp_path / "cut") == losses(tmp_path / "full") == full["losses"]
    # the curve being reproduced is a real one: finite, and falling over these 10 steps (1.15 -> 1.02 here)
    assert np.isfinite(full["losses"]).all() and np.mean(full["losses"][-3:]) < np.mean(full["losses"][:3]), full["losses"]
    a = load_checkpoint(tmp_path / "full" / "checkpoints" / "last.pt")
    b = load_checkpoint(tmp_path / "cut" / "checkpoints" / "last.pt")
    for k in a["model"]:
        torch.testing.assert_close(a["model"][k], b["model"][k], rtol=0, atol=0)
    for x, y in zip(a["ema"]["shadow_params"], b["ema"]["shadow_params"]):
        torch.testing.assert_close(x, y, rtol=0, atol=0)


def test_checkpoint_contents_and_atomic_write(synthetic_data_dir, tmp_path):
    out = train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "steps=2"))
    assert len(out["losses"]) == 2 and np.isfinite(out["losses"]).all() and min(out["losses"]) > 0, out["losses"]
    ck = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert {"model", "optimizer", "scheduler", "ema", "rng", "policy_config", "config", "epoch", "batch_in_epoch"} <= set(ck)
    assert ck["format"] == "argus-policy-checkpoint/2" and "signature" not in ck
    assert ck["step"] == 2 and ck["policy_config"]["preprocess"]["_target_"] == "policies.preprocess.NonePreprocess"
    assert ck["policy_config"]["type"] == "argus_dp" and ck["policy_config"]["input_features"]["observation.state"]["shape"] == [4]
    assert not [p for p in (tmp_path / "checkpoints").iterdir() if p.name != "last.pt"]  # no temp files left
    # a failing save leaves the previous checkpoint intact
    path = tmp_path / "checkpoints" / "last.pt"
    before = path.read_bytes()

    class Boom:
        def __reduce__(self):
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_torch_save({"x": Boom()}, path)
    assert path.read_bytes() == before


def test_resume_with_another_config_is_a_clear_error(synthetic_data_dir, tmp_path):
    train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "steps=2"))
    with pytest.raises(ValueError, match=r"trained with another config.*preprocess._target_"):
        train(smoke(synthetic_data_dir, tmp_path, "preprocess=kyc", "steps=4", "resume=true"))
    with pytest.raises(ValueError, match=r"trained with another config.*policy.down_dims"):
        train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "policy.down_dims=[16,32]", "steps=4", "resume=true"))
    with pytest.raises(ValueError, match=r"trained with another config.*policy.horizon: 16 vs 12"):
        train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "policy.horizon=12", "steps=4", "resume=true"))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"junk.pt could not be read"):
        train(smoke(synthetic_data_dir, tmp_path / "x", "preprocess=none", f"checkpoint_path={tmp_path / 'junk.pt'}"))


def _run(args: list[str], cwd: Path, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "ARGUS_LOG_DIR": str(cwd / "outputs"), "HYDRA_FULL_ERROR": "0"}
    return subprocess.run([sys.executable, *args], cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def test_a_checkpoint_of_the_older_format_is_refused_by_name(tmp_path):
    """Format /1 (the head described by a signature of Hydra nodes and dims) is refused, naming the file and the commit
    that wrote it, by resume, eval.py's load_policy and the loader alike."""
    from runner.closed_loop import load_policy

    old = tmp_path / "old.pt"
    atomic_torch_save({"format": "argus-policy-checkpoint/1", "commit": "0123abc", "model": {},
                       "signature": {"policy": {"_target_": "policies.dp.DPConfig"}, "state_dim": 4}}, old)
    want = r"old.pt was written by an older version of this code .*argus-policy-checkpoint/1.*retrain it.*0123abc"
    with pytest.raises(ValueError, match=want):
        load_checkpoint(old)
    with pytest.raises(ValueError, match=want):
        load_policy(old)
    atomic_torch_save({"format": "something/else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match=r"other.pt is not an ARGUS policy checkpoint"):
        load_checkpoint(tmp_path / "other.pt")


def test_cli_unknown_override_and_bad_dataset_messages(synthetic_data_dir, tmp_path):
    r = _run(["train.py", "experiment=smoke", "polcy=dp"], tmp_path)
    assert r.returncode != 0
    assert "Could not override 'polcy'" in r.stderr and "Traceback" not in r.stderr
    r = _run(["train.py", "experiment=smoke", "preprocess=kyc", f"paths.data_dir={synthetic_data_dir}",
              f"dataset.root={synthetic_data_dir / 'nocalib'}", "dataset.repo_id=argus/nocalib"], tmp_path)
    assert r.returncode == 2
    assert "error: preprocess=kyc needs per-frame camera calibration" in r.stderr and "Traceback" not in r.stderr
    r = _run(["train.py", "experiment=smoke", "preprocess=nonexistent"], tmp_path)
    assert r.returncode != 0 and "preprocess" in r.stderr and "Traceback" not in r.stderr


def test_cli_multirun_sweep_with_the_basic_launcher(synthetic_data_dir, tmp_path):
    r = _run(["train.py", "-m", "experiment=smoke", "preprocess=argus,none,kyc", "seed=0,1", "steps=2",
              f"paths.data_dir={synthetic_data_dir}", "progress=false"], tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    ckpts = sorted((tmp_path / "outputs" / "multirun").glob("*/*/checkpoints/last.pt"))
    assert len(ckpts) == 6
    names = sorted(p.parents[1].name for p in ckpts)
    assert any("preprocess=kyc" in n and "seed=1" in n for n in names)


def test_cli_train_then_eval_on_the_benchmark(bench_dataset_root, tmp_path):
    """The quick-start path: train.py (ARGUS, small run) -> checkpoint -> eval.py table + videos."""
    run = tmp_path / "run"
    r = _run(["train.py", "experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
              "dataset.canonical.image_size=[32,32]", "steps=3", "progress=false", f"hydra.run.dir={run}"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    ev = tmp_path / "eval"
    r = _run(["eval.py", f"checkpoint={run / 'checkpoints' / 'last.pt'}", "env.regions=[a,c]", "env.episodes_per_region=1",
              "env.max_steps=3", "device=cpu", "progress=false", f"hydra.run.dir={ev}"], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    res = json.loads((ev / "results.json").read_text())
    assert set(res["successes"]) == {"a", "c"} and res["episodes_per_region"] == 1
    assert "| dp_argus (pick_place) |" in (ev / "results.md").read_text()
    assert sorted(p.name for p in (ev / "videos").iterdir()) == ["pick_place_a_0.mp4", "pick_place_c_0.mp4"]


def test_eval_refuses_a_checkpoint_of_another_layout(synthetic_data_dir, tmp_path):
    from runner.closed_loop import evaluate_checkpoint, load_policy

    train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "steps=1"))
    ck = tmp_path / "checkpoints" / "last.pt"
    policy, _ = load_policy(ck)  # rebuilds from the stored config, EMA weights
    assert not policy.training
    cfg = {"checkpoint": str(ck), "device": "cpu", "use_ema": True, "out_dir": str(tmp_path / "ev"), "method": None,
           "env": {"task": "pick_place", "regions": ["a"], "episodes_per_region": 1, "seed": 0}}
    with pytest.raises(ValueError, match=r"has state/action dims 4/4; the benchmark of .pick_place. uses 5/5"):
        evaluate_checkpoint(cfg)
    with pytest.raises(ValueError, match=r"checkpoint must be an existing file"):
        evaluate_checkpoint({**cfg, "checkpoint": str(tmp_path / "nope.pt")})
    with pytest.raises(ValueError, match=r"sampler and inference_steps take a 3D Diffuser Actor checkpoint; .* holds a"):
        evaluate_checkpoint({**cfg, "sampler": "DDPM"})  # a DP head has no such option
    with pytest.raises(ValueError, match=r"inference_steps must be a positive integer; got 0"):
        evaluate_checkpoint({**cfg, "inference_steps": 0})


def test_wandb_logger_disabled_mode(synthetic_data_dir, tmp_path):
    out = train(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "steps=2", "logger=wandb", "logger.mode=disabled", "log_freq=1"))
    assert len(out["losses"]) == 2 and np.isfinite(out["losses"]).all() and min(out["losses"]) > 0, out["losses"]
    with pytest.raises(ValueError, match=r"logger.mode must be 'online', 'offline' or 'disabled'; got 'sometimes'"):
        train(smoke(synthetic_data_dir, tmp_path / "b", "preprocess=none", "steps=1", "logger=wandb", "logger.mode=sometimes"))


def test_batched_and_one_at_a_time_evaluation_agree(bench_dataset_root, tmp_path):
    """The same episodes, stepped one by one or four at a time through one policy call, end identically."""
    from argus_bench.evaluate import evaluate_policy
    from runner.closed_loop import load_policy

    out = train(compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
                               "dataset.canonical.image_size=[32,32]", "steps=2", "progress=false", f"output_dir={tmp_path}"]))
    policy, _ = load_policy(out["checkpoint"])
    kw = dict(regions=("a", "d"), episodes_per_region=2, seed=5, image_size=32, max_steps=10, progress=False)
    one = evaluate_policy(policy, "pick_place", num_envs=1, **kw)
    four = evaluate_policy(policy, "pick_place", num_envs=4, **kw)
    assert one.timing["num_envs"] == 1 and four.timing["num_envs"] == 4
    for a, b in zip(one.episodes, four.episodes, strict=True):
        assert (a["region"], a["k"], a["success"], a["steps"]) == (b["region"], b["k"], b["success"], b["steps"])
        np.testing.assert_allclose(a["final_state"], b["final_state"], atol=1e-5)
    # a stochastic head's episodes differ from seed to seed: the test would catch rows sharing noise
    assert len({tuple(np.round(e["final_state"], 4)) for e in one.episodes}) == len(one.episodes)


@pytest.mark.parametrize("preprocess", ["none", "kyc", "argus", "vista_depth", "none_framed"])
def test_the_env_feeds_a_head_what_training_fed_it(bench_dataset_root, tmp_path, preprocess):
    """A training layout replayed in the env: its first observation, through the evaluation path
    (to_policy_observation -> select_action), gives the head the same views and the same first action
    as the dataset frame through the training path (a mismatch would fail a baseline silently)."""
    from argus_bench.tabletop.env import TabletopEnv
    from argus_bench.evaluate import to_policy_observation
    from runner.build import build
    from policies.common import obs_to_batch

    cfg = compose_train(["experiment=cpu", f"preprocess={preprocess}", f"dataset.root={bench_dataset_root}",
                         "dataset.generate.episodes=2", "dataset.generate.image_size=32", "precompute_views=false",
                         "progress=false", f"output_dir={tmp_path}"])
    b = build(cfg)
    policy, ds = b["policy"].eval(), b["dataset"]
    seed = json.loads((bench_dataset_root / "meta" / "argus_bench.json").read_text())["episodes"][0]["seed"]
    batch = torch.utils.data.default_collate([ds[0]])
    obs = {k: v for k, v in batch.items() if k != "action" and not k.endswith("_is_pad")}
    env = TabletopEnv("pick_place", image_size=32)
    first, _ = env.reset(seed=seed, options={"cameras": "fixed"})
    env.close()
    live = obs_to_batch(to_policy_observation(first, "pick"), torch.device("cpu"))
    with torch.no_grad():
        v_train = policy.preprocess(obs)["views"][:, -1]
        v_env = policy.preprocess({k: v[:, None] for k, v in live.items()})["views"][:, 0]
    torch.testing.assert_close(v_env, v_train, rtol=0, atol=0)
    torch.testing.assert_close(live["observation.state"], obs["observation.state"][:, -1], rtol=0, atol=0)
    noise = torch.randn(1, policy.config.horizon, policy.action_dim, generator=torch.Generator().manual_seed(0))
    chunk = policy.predict_action_chunk(obs, noise=noise)
    policy.reset()
    torch.testing.assert_close(policy.select_action(live, noise=noise), chunk[:, 0], rtol=0, atol=0)


def test_offline_action_error(bench_dataset_root, tmp_path):
    """study.offline: a head's chunk error on dataset frames, beside the hold-still floor computed here."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from runner.closed_loop import load_policy
    from study.offline import main, offline_error

    out = train(compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=none",
                               "steps=2", "progress=false", f"output_dir={tmp_path}"]))
    policy, _ = load_policy(out["checkpoint"])
    res = offline_error(policy, bench_dataset_root, frames=10**6)
    ds = LeRobotDataset("x", root=bench_dataset_root)
    cols = ds.hf_dataset.with_format("numpy")[:]
    state, act, ep = np.stack(cols["observation.state"]), np.stack(cols["action"]), np.asarray(cols["episode_index"])
    c = policy.config
    hold = []
    for i in range(len(ep)):  # every frame: the executed steps that stay inside the episode
        for j in range(i, i + c.n_action_steps):  # the executed steps start at the current frame
            if j < len(ep) and ep[j] == ep[i]:
                hold.append(np.linalg.norm(act[j, :3] - state[i, :3]) * 100)
    assert res["frames"] == len(ep) and res["steps"] == len(hold)
    assert res["hold_cm"]["mean"] == pytest.approx(np.mean(hold), rel=1e-4)
    assert np.isfinite(res["pos_cm"]["mean"]) and 0.0 <= res["grip_wrong"] <= 1.0 and "yaw_deg" in res
    # the signed mean per axis: its length is at most the mean distance (|E[d]| <= E|d|)
    assert len(res["bias_cm"]) == 3 and np.linalg.norm(res["bias_cm"]) <= res["pos_cm"]["mean"] + 1e-3
    # starts=true: the first frame of each episode only (what a rollout sees at reset)
    first = np.flatnonzero(np.r_[True, np.diff(ep) != 0])
    res0 = offline_error(policy, bench_dataset_root, frames=10**6, starts=True)
    hold0 = [np.linalg.norm(act[j, :3] - state[i, :3]) * 100 for i in first for j in range(i, i + c.n_action_steps)]
    assert res0["frames"] == len(first) == 2 and res0["starts"] is True
    assert res0["hold_cm"]["mean"] == pytest.approx(np.mean(hold0), rel=1e-4)
    assert main([f"checkpoint={out['checkpoint']}", f"root={bench_dataset_root}", "starts=maybe"]) == 2
    assert main([f"checkpoint={tmp_path / 'nope.pt'}", f"root={bench_dataset_root}"]) == 2
    assert main([f"checkpoint={out['checkpoint']}", f"root={bench_dataset_root}", "sampler=DDPM"]) == 2  # a DP head
    assert main([f"checkpoint={out['checkpoint']}"]) == 2  # root is required
    assert main([f"checkpoint={out['checkpoint']}", f"root={tmp_path}"]) == 2  # not a dataset


def test_run_cost_warning_points_cpu_users_to_the_recipe():
    from runner.train_loop import warn_cost

    msg = warn_cost(torch.device("cpu"), 1_000, 19.0)  # 5.3 h: warned, goes on
    assert "5.3 h" in msg and "experiment=cpu" in msg
    with pytest.raises(ValueError, match=r"527.8 h.*more than a day.*experiment=cpu.*allow_slow=true"):
        warn_cost(torch.device("cpu"), 100_000, 19.0)  # the design card's preset on a CPU: stops at once
    assert "527.8 h" in warn_cost(torch.device("cpu"), 100_000, 19.0, allow_slow=True)  # asked for: goes on
    assert "experiment=cpu" not in warn_cost(torch.device("cpu"), 3_000, 0.5)
    assert "experiment=cpu" not in warn_cost(torch.device("cpu"), 100_000, 19.0, chose_cpu=True)  # a CPU recipe already
    assert "experiment=cpu" not in warn_cost(torch.device("cuda"), 100_000, 0.2)


def test_cpu_recipe_generates_its_dataset(tmp_path):
    """experiment=cpu writes its own default root first, then trains; a root the user names (a typo) is not generated
    unless asked for (dataset.generate_missing=true): the error names the path and the command that writes it."""
    root = tmp_path / "data" / "pp"
    args = ["experiment=cpu", "preprocess=argus", "dataset.generate.episodes=1", "dataset.generate.image_size=32",
            "dataset.canonical.image_size=[32,32]", "steps=2", "batch_size=8", "progress=false", f"output_dir={tmp_path / 'run'}"]
    with pytest.raises(ValueError, match=rf"dataset.root must be a LeRobot dataset; got '{root}'.*generate_missing=true.*"
                                         rf"python -m argus_bench.generate task=pick_place regime=fixed episodes=1 image_size=32"):
        train(compose_train(args + [f"dataset.root={root}"]))
    assert not root.exists()
    out = train(compose_train(args + [f"dataset.default_root={root}"]))  # the config's own root: generated
    assert (root / "meta" / "info.json").is_file() and len(out["losses"]) == 2
    assert np.isfinite(out["losses"]).all() and min(out["losses"]) > 0, out["losses"]
    assert json.loads((root / "meta" / "argus_bench.json").read_text())["config"]["image_size"] == 32


def test_checkpoints_leave_out_the_frozen_reconstruction(bench_dataset_root, tmp_path):
    """DP + ARGUS with reconstruction=vggt (the tiny reference weights): the checkpoint holds no VGGT weights
    (within 5% of the same run with sensor depth), records their identity, evaluates, and refuses other weights."""
    import shutil

    from runner.closed_loop import load_policy

    tiny = REPO / "tests" / "data" / "vggt" / "tiny"
    weights = tmp_path / "vggt.safetensors"
    shutil.copy(tiny / "weights.safetensors", weights)
    common = ["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "preprocess=argus",
              "dataset.canonical.image_size=[32,32]", "steps=1", "progress=false", "ema.enabled=false"]
    vggt = ["reconstruction=vggt", f"reconstruction.weights={weights}", f"reconstruction.config={tiny / 'config.json'}",
            "reconstruction.image_width=56"]
    a = train(compose_train(common + vggt + [f"output_dir={tmp_path / 'vggt'}"]))
    b = train(compose_train(common + [f"output_dir={tmp_path / 'depth'}"]))
    size_v, size_d = Path(a["checkpoint"]).stat().st_size, Path(b["checkpoint"]).stat().st_size
    assert size_v <= 1.05 * size_d, (size_v, size_d)
    ck = load_checkpoint(a["checkpoint"])
    assert not any(".reconstruction." in k for k in ck["model"])
    rec = ck["reconstruction"]
    assert rec["weights"] == str(weights) and len(rec["sha256"]) == 64
    policy, _ = load_policy(a["checkpoint"])  # rebuilt from the config, weights from the file
    torch.testing.assert_close(policy.preprocess.layer.reconstruction.model.state_dict()["camera_head.trunk.0.norm1.weight"],
                               a["policy"].preprocess.layer.reconstruction.model.state_dict()["camera_head.trunk.0.norm1.weight"])
    from argus_bench.evaluate import evaluate_policy

    res = evaluate_policy(policy, "pick_place", regions=("a",), episodes_per_region=1, image_size=32, max_steps=2, progress=False)
    assert res.timing["env_steps"] == 2
    with open(weights, "r+b") as f:  # other weights under the same name: refused, naming both hashes
        f.seek(-4, 2)
        f.write(b"\x00\x01\x02\x03")
    with pytest.raises(ValueError, match=rf"trained with the reconstruction .*{rec['sha256'][:12]}"):
        load_policy(a["checkpoint"])
