"""Tests of the Meta-World benchmark (argus_bench.metaworld): camera geometry, regions, expert, datasets."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import argus_bench
from argus.geometry import project_points, transform_points, unproject_depth
from argus_bench.metaworld.cameras import (
    BAND,
    FIXED_SPHERICAL,
    REGIONS,
    fit_distance,
    regions_azimuth_span,
    sample_pair,
    spherical_of,
)
from argus_bench.metaworld.env import MetaWorldEnv
from argus_bench.metaworld.tasks import TASKS, WORKING_BOXES, box_centre, box_radius, working_box, workspace_box

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def env64():
    env = MetaWorldEnv("pick-place-v3", image_size=64)
    yield env
    env.close()


# ---------------------------------------------------------------------------------------------
# camera geometry


def _bilinear(img: torch.Tensor, uv: torch.Tensor) -> torch.Tensor:
    """``img [H, W]`` at continuous pixel coordinates ``uv [N, 2]`` (pixel centres at +0.5), bilinear."""
    h, w = img.shape
    grid = torch.stack([uv[:, 0] / w * 2 - 1, uv[:, 1] / h * 2 - 1], -1)[None, None]
    return torch.nn.functional.grid_sample(img[None, None], grid, align_corners=False)[0, 0, 0]


@pytest.mark.parametrize("cameras", ["c", "diverse"])
def test_depth_of_one_camera_reprojects_into_the_other_within_1mm(cameras):
    env = MetaWorldEnv("pick-place-v3", image_size=96)
    try:
        obs, _ = env.reset(seed=2, options={"cameras": cameras})
        ex = env.expert()
        for _ in range(10):  # the arm over the table, the puck in the gripper's reach
            obs, *_ = env.step(ex.act())
        d = env.data
        cams = {}
        for i, cam in enumerate(("cam0", "cam1")):
            T = obs[f"camera.{cam}.T_world_cam"].reshape(4, 4).astype(np.float64)
            K = obs[f"camera.{cam}.K"].reshape(3, 3).astype(np.float64)
            cid = env._cam_ids[i]
            # T_world_cam is MuJoCo's camera (cam_xmat @ diag(1, -1, -1), cam_xpos); K from cam_fovy
            np.testing.assert_allclose(T[:3, 3], d.cam_xpos[cid], atol=1e-6)
            np.testing.assert_allclose(T[:3, :3], d.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0]), atol=1e-6)
            f = 48.0 / np.tan(np.deg2rad(env.model.cam_fovy[cid]) / 2)
            np.testing.assert_allclose(K, [[f, 0, 48.0], [0, f, 48.0], [0, 0, 1]], rtol=1e-6)
            cams[cam] = (torch.from_numpy(obs[f"observation.depth.{cam}"]).double(), torch.from_numpy(K), torch.from_numpy(T))
        (d0, K0, T0), (d1, K1, T1) = cams["cam0"], cams["cam1"]
        assert (d0 > 0).float().mean() > 0.6 and float(d0[d0 > 0].min()) > 0.3  # 0: the sky beyond 4 m
        pts = transform_points(T0, unproject_depth(d0, K0)[d0 > 0].reshape(-1, 3))  # world points seen by cam0
        uv, z = project_points(transform_points(torch.linalg.inv(T1), pts), K1)
        inside = (uv[:, 0] > 1) & (uv[:, 0] < 95) & (uv[:, 1] > 1) & (uv[:, 1] < 95) & (z > 0)
        # inverse depth is linear in the image over a plane: bilinear sampling of 1/z is exact on flat surfaces
        inv1 = torch.where(d1 > 0, 1.0 / d1.clamp(min=1e-6), torch.zeros_like(d1))
        z1 = 1.0 / _bilinear(inv1, uv[inside]).clamp(min=1e-6)
        err = (z[inside] - z1).abs()
        assert inside.float().mean() > 0.5
        assert float(err.median()) < 1e-3, f"median reprojection error {float(err.median()) * 1e3:.3f} mm"
        assert float((err < 5e-3).float().mean()) > 0.6  # the rest: what cam1 sees in front (occlusions), depth edges
    finally:
        env.close()


def test_depth_matches_mujoco_renderers_own_depth_rendering(env64):
    import mujoco

    obs, _ = env64.reset(seed=1, options={"cameras": "b"})
    r = mujoco.Renderer(env64.model, 64, 64)
    try:
        r.enable_depth_rendering()
        r.update_scene(env64.data, camera=env64._cam_ids[1])
        ref = r.render()
    finally:
        r.close()
    ours = obs["observation.depth.cam1"]
    both = (ours > 0) & (ref < 4.0)
    assert both.mean() > 0.6 and bool((ref[ours == 0] > 3.99).all())  # 0 = no measurement: beyond 4 m
    assert np.median(np.abs(ours[both] - ref[both])) < 2e-4


# ---------------------------------------------------------------------------------------------
# regions


def test_regions_span_135_degrees_away_from_the_robot_and_sample_deterministically():
    lo, hi = regions_azimuth_span()
    assert hi - lo == pytest.approx(135.0)
    names = list(REGIONS)
    assert names == ["a", "b", "c", "d", "e"]
    assert all(REGIONS[a].azimuth < REGIONS[b].azimuth for a, b in zip(names, names[1:]))  # (a) -> (e) in order
    centre, unit = box_centre("pick-place-v3"), fit_distance(box_radius("pick-place-v3"))
    # the robot (the world origin) is at azimuth -90 seen from the working box: no region comes within 40 degrees
    robot_az = float(np.degrees(np.arctan2(-centre[1], -centre[0])))
    assert robot_az == pytest.approx(-90.0, abs=1.0)
    for name, region in REGIONS.items():
        a, b = sample_pair(name, np.random.default_rng(7), centre, unit), sample_pair(name, np.random.default_rng(7), centre, unit)
        assert a == b and sample_pair(name, np.random.default_rng(8), centre, unit) != a
        for seed in range(30):
            pair = sample_pair(name, np.random.default_rng(seed), centre, unit)
            sph = [spherical_of(p, p.target, unit) for p in pair]
            for az, el, dist in sph:
                assert region.contains(az, el) and BAND.contains(az, el)
                assert region.distance[0] - 1e-9 <= dist <= region.distance[1] + 1e-9
                assert abs((az - robot_az + 180) % 360 - 180) > 40.0
            assert sph[0][0] < sph[1][0]  # cam0 is left of cam1
            v = [np.asarray(p.eye) - p.target for p in pair]
            cos = v[0] @ v[1] / np.linalg.norm(v[0]) / np.linalg.norm(v[1])
            assert np.degrees(np.arccos(np.clip(cos, -1, 1))) >= 10.0 - 1e-6
            assert all(np.abs(np.asarray(p.target)[:2] - centre[:2]).max() <= region.target_jitter + 1e-9 for p in pair)
    assert all(REGIONS["a"].contains(az, el) for az, el, _ in FIXED_SPHERICAL)
    fixed = sample_pair("fixed", np.random.default_rng(0), centre, unit)
    assert fixed == sample_pair("fixed", np.random.default_rng(1), centre, unit)
    with pytest.raises(ValueError, match="cameras must be one of"):
        sample_pair("f", np.random.default_rng(0), centre, unit)


@pytest.mark.parametrize("task", TASKS)
def test_every_regions_cameras_see_the_whole_working_box(task):
    # the box's corners (4 cm beyond any object, goal or hand start) stay within 2 px of a 64 px image
    lo, hi = (np.asarray(v) for v in WORKING_BOXES[task])
    corners = torch.tensor([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    centre, unit = box_centre(task), fit_distance(box_radius(task))
    for spec in ("fixed", "diverse", *REGIONS):
        for seed in range(20):
            for p in sample_pair(spec, np.random.default_rng(seed), centre, unit):
                T = torch.from_numpy(p.T_world_cam())
                uv, z = project_points(transform_points(torch.linalg.inv(T), corners.double()), torch.from_numpy(p.K(64, 64)))
                assert bool((z > 0).all()) and bool(((uv >= -2) & (uv <= 66)).all()), (spec, seed, uv)


# ---------------------------------------------------------------------------------------------
# the env, the expert and the evaluation loop


def test_layouts_and_cameras_are_deterministic_given_the_seeds(env64):
    a, _ = env64.reset(seed=5, options={"cameras": "diverse"})
    objects = env64.task.privileged()["objects"].copy()
    b, _ = env64.reset(seed=6, options={"cameras": "diverse"})
    assert not np.allclose(env64.task.privileged()["objects"], objects)
    c, _ = env64.reset(seed=5, options={"cameras": "diverse"})
    np.testing.assert_array_equal(env64.task.privileged()["objects"], objects)
    for k in a:
        np.testing.assert_array_equal(a[k], c[k], err_msg=k)
    assert not np.array_equal(a["camera.cam0.T_world_cam"], b["camera.cam0.T_world_cam"])
    # the layout and the cameras are separate streams
    d, _ = env64.reset(options={"cameras": "diverse", "object_seed": 11, "camera_seed": 1})
    objects = env64.task.privileged()["objects"].copy()
    e, _ = env64.reset(options={"cameras": "diverse", "object_seed": 11, "camera_seed": 2})
    np.testing.assert_array_equal(env64.task.privileged()["objects"], objects)
    assert not np.array_equal(d["camera.cam0.T_world_cam"], e["camera.cam0.T_world_cam"])
    assert a["observation.state"].shape == (4,) and a["observation.images.cam0"].shape == (64, 64, 3)
    assert a["observation.depth.cam1"].dtype == np.float32


def test_an_absolute_target_moves_the_hand_there(env64):
    env64.reset(seed=0, options={"cameras": "fixed"})
    start = env64.hand_pos()
    goal = start + np.array([0.05, -0.04, 0.03])
    for _ in range(8):
        obs, *_ = env64.step(np.array([*goal, -1.0], np.float32))
    assert np.linalg.norm(obs["observation.state"][:3] - goal) < 0.01
    # one action moves the mocap at most 1 cm per axis per Meta-World step (2 steps per action)
    before = env64.mocap_pos()
    env64.step(np.array([*(before + [0.5, 0.0, 0.0]), -1.0], np.float32))
    np.testing.assert_allclose(env64.mocap_pos() - before, [0.02, 0.0, 0.0], atol=1e-9)


def test_bad_inputs_raise_value_errors(env64):
    with pytest.raises(ValueError, match="task must be one of"):
        MetaWorldEnv("pick-place-v2")
    with pytest.raises(ValueError, match="options must only"):
        env64.reset(seed=0, options={"camera": "a"})
    with pytest.raises(ValueError, match="cameras must be one of"):
        env64.reset(seed=0, options={"cameras": "z"})
    env64.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 4 finite"):
        env64.step(np.zeros(5))
    with pytest.raises(ValueError, match="action must be 4 finite"):
        env64.step(np.array([0.0, 0.6, np.nan, 0.0]))


def test_gym_registration_builds_the_env():
    assert argus_bench.BENCHMARK_TASKS["metaworld"] == TASKS
    env = gym.make("gym_argus_bench/pick-place-v3", image_size=32)
    try:
        obs, info = env.reset(seed=0)
        assert obs["observation.images.cam0"].shape == (32, 32, 3) and env.action_space.shape == (4,)
        assert env.unwrapped.max_episode_steps == 60 and info["is_success"] is False
    finally:
        env.close()
    env = gym.make("gym_argus_bench/pick-place-v3", layout="lerobot", image_size=32)  # lerobot-eval's layout
    try:
        obs, _ = env.reset(seed=0)
        assert obs["agent_pos"].shape == (4,) and obs["pixels"]["cam1"].shape == (32, 32, 3)
        assert 300.0 < float(np.median(obs["depth.cam0"][obs["depth.cam0"] > 0])) < 2000.0  # millimetres
        assert env.unwrapped.task_name == "pick-place-v3"
    finally:
        env.close()


def test_lerobot_env_type_of_the_plugin_runs_metaworld_tasks():
    """--env.type=argus_bench takes a Meta-World task: its 4-D action, the hand state, 40 Hz, the study's cameras."""
    from lerobot.envs.factory import make_env
    from lerobot_policy_argus.env_argus_bench import ArgusBenchEnvConfig

    cfg = ArgusBenchEnvConfig(task="pick-place-v3", cameras="c", image_size=32, episode_length=3)
    assert cfg.fps == 40 and cfg.features["action"].shape == (4,) and cfg.features["agent_pos"].shape == (4,)
    assert ArgusBenchEnvConfig(task="pick_place").fps == 10
    with pytest.raises(ValueError, match="env.task must be one of"):
        ArgusBenchEnvConfig(task="reach-v9")
    envs = make_env(cfg, n_envs=1, use_async_envs=False)
    vec = next(iter(next(iter(envs.values())).values()))
    try:
        obs, _ = vec.reset(seed=[0])
        assert obs["pixels"]["cam0"].shape == (1, 32, 32, 3) and "camera.cam1.T_world_cam" in obs
        _, _, term, trunc, _ = vec.step(obs["agent_pos"][:, :4].astype(np.float32))
        assert not term[0] and not trunc[0]
    finally:
        vec.close()


def test_expert_through_the_batched_evaluation_loop(tmp_path):
    from argus_bench.evaluate import ExpertPolicy, evaluate_policy

    envs = [MetaWorldEnv("pick-place-v3", image_size=32) for _ in range(5)]
    res = evaluate_policy(ExpertPolicy(envs), "pick-place-v3", episodes_per_region=1, seed=0, env=envs,
                          method="expert", out_dir=tmp_path, videos_per_region=0, progress=False)
    assert res.successes == {r: 1 for r in REGIONS} and res.mean() == 100.0
    assert all(5 <= e["steps"] <= 40 for e in res.episodes)  # 27 on average at 40 Hz, the cap is 60
    # the five regions share the layout k = 0: the same object positions, different cameras
    assert len({json.dumps(e["cameras"]) for e in res.episodes}) == 5
    assert json.loads((tmp_path / "results.json").read_text())["successes"] == res.successes


# ---------------------------------------------------------------------------------------------
# datasets


def test_generate_dataset_round_trip(tmp_path):
    from argus_bench.dataset import load_dataset
    from argus_bench.generate import parse_args
    from argus_bench.metaworld.dataset import generate, record_demo

    root = tmp_path / "ds"
    cfg = parse_args(["benchmark=metaworld", "task=pick-place-v3", "regime=diverse", "episodes=2", f"root={root}",
                      "image_size=32", "seed=4", "workers=0", "progress=false"])
    summary = generate(cfg)
    assert summary["benchmark"] == "metaworld" and summary["control"]["hz"] == 40
    assert summary["visual"] == {"shadows": False, "offsamples": 0}
    assert summary["working_box"] == WORKING_BOXES["pick-place-v3"]
    assert 30 < summary["frames"] < 120 and not (tmp_path / ".ds.incomplete").exists()

    ds = load_dataset(root)
    assert ds.num_episodes == 2 and ds.fps == 40 and len(ds) == summary["frames"]
    feats = ds.meta.features
    assert feats["observation.state"]["names"] == ["hand_x", "hand_y", "hand_z", "gripper_opening"]
    assert feats["action"]["names"] == ["hand_target_x", "hand_target_y", "hand_target_z", "grab_effort"]
    for cam in ("cam0", "cam1"):
        assert feats[f"observation.images.{cam}"]["shape"] == (32, 32, 3)
        assert feats[f"observation.depth.{cam}"]["info"]["is_depth_map"] is True
    item = ds[0]
    assert item["task"] == "pick up the puck and place it at the goal"
    assert item["observation.depth.cam0"].shape == (1, 32, 32) and item["action"].shape == (4,)

    # frames are bit-exact re-simulations of the recorded seeds; depth in metres; K / T of the recorded cameras
    env = MetaWorldEnv("pick-place-v3", image_size=32)
    for ep in summary["episodes"]:
        frames, ok = record_demo(env, ep["seed"], "diverse")
        assert ok and len(frames) == ep["length"]
        start = int(ds.meta.episodes[ep["episode"]]["dataset_from_index"])
        for t in (0, len(frames) - 1):
            got = ds[start + t]
            rgb = (got["observation.images.cam1"].permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
            np.testing.assert_array_equal(rgb, frames[t]["observation.images.cam1"])
            depth = got["observation.depth.cam0"][0].numpy()
            np.testing.assert_array_equal(depth, frames[t]["observation.depth.cam0"])
            assert 0.3 < float(np.median(depth[depth > 0])) < 2.0  # metres, not millimetres
            for key in ("camera.cam0.T_world_cam", "camera.cam1.K", "observation.state", "action"):
                np.testing.assert_array_equal(got[key].numpy(), frames[t][key], err_msg=key)
        T = ds[start]["camera.cam1.T_world_cam"].numpy().reshape(4, 4)
        np.testing.assert_allclose(T[:3, 3], ep["cameras"][1]["eye"], atol=1e-6)
        np.testing.assert_allclose(ds[start]["camera.cam1.K"].numpy().reshape(3, 3)[0, 0], 16 / np.tan(np.deg2rad(22.5)), rtol=1e-6)
    env.close()
    assert generate(cfg)["frames"] == summary["frames"]  # complete: a second identical request is a no-op


# ---------------------------------------------------------------------------------------------
# the working boxes and the configs come from the benchmark


def test_working_boxes_are_the_benchmarks_and_the_configs_read_them():
    from omegaconf import OmegaConf

    assert working_box("pick-place-v3") == WORKING_BOXES["pick-place-v3"]
    assert set(WORKING_BOXES) == set(TASKS)
    cfg = OmegaConf.load(REPO / "configs" / "dataset" / "metaworld.yaml")
    assert OmegaConf.to_container(cfg.boxes) == WORKING_BOXES
    assert OmegaConf.to_container(cfg.workspaces) == {t: workspace_box(t) for t in TASKS}
    root = OmegaConf.create({"dataset": cfg, "paths": {"data_dir": "data"}})
    root.dataset.task = "peg-insert-side-v3"  # the canonical box and the workspace follow dataset.task
    assert OmegaConf.to_container(root.dataset.canonical, resolve=True)["box"] == WORKING_BOXES["peg-insert-side-v3"]
    assert OmegaConf.to_container(root.dataset, resolve=True)["workspace"] == workspace_box("peg-insert-side-v3")


# ---------------------------------------------------------------------------------------------
# train.py experiment=cpu_metaworld -> eval.py checkpoint=...


def test_cpu_metaworld_trains_and_its_checkpoint_evaluates_on_metaworld(tmp_path, one_thread):
    from conftest import compose_train

    from argus_bench.metaworld.dataset import GenerateConfig, generate
    from runner.closed_loop import evaluate_checkpoint
    from runner.train_loop import train

    root = tmp_path / "ds"  # what dataset.generate asks for, written in-process (train.py would spawn a worker)
    generate(GenerateConfig(task="pick-place-v3", regime="fixed", episodes=2, root=str(root), image_size=32,
                            workers=0, progress=False, image_writer_threads=0))
    cfg = compose_train(["experiment=cpu_metaworld", "preprocess=argus", f"dataset.root={root}",
                         "dataset.generate.episodes=2", "dataset.generate.image_size=32", "dataset.canonical.image_size=[32,32]",
                         "steps=2", "save_freq=2", "keep_freq=0", "batch_size=4", f"output_dir={tmp_path / 'run'}",
                         "progress=false"])
    assert cfg.dataset.canonical.box == WORKING_BOXES["pick-place-v3"] and cfg.env.task == "pick-place-v3"
    train(cfg)
    # eval.py's default env is the tabletop's: the checkpoint's own benchmark and task are used instead
    env = {"task": "pick_place", "regions": ["a", "e"], "episodes_per_region": 1, "seed": 0, "image_size": None,
           "max_steps": 3, "videos_per_region": 0, "num_envs": None}
    res = evaluate_checkpoint({"checkpoint": str(tmp_path / "run" / "checkpoints" / "last.pt"), "env": env, "device": "cpu",
                               "use_ema": True, "progress": False, "out_dir": str(tmp_path / "eval")})
    assert res.task == "pick-place-v3" and [e["steps"] for e in res.episodes] == [3, 3]
    assert all(len(e["final_state"]) == 4 for e in res.episodes)
    # LeRobot's own loop on the exported policy: lerobot-eval --env.type=argus_bench --env.task=<a Meta-World task>
    import json
    import subprocess
    import sys

    le = tmp_path / "lerobot_eval"
    r = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={tmp_path / 'run' / 'pretrained_model'}",
                        "--policy.device=cpu", "--env.type=argus_bench", "--env.task=pick-place-v3", "--env.cameras=c",
                        "--env.image_size=32", "--env.episode_length=3", "--eval.n_episodes=1", "--eval.batch_size=1",
                        "--eval.use_async_envs=false", "--seed=0", f"--output_dir={le}"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert json.loads((le / "eval_info.json").read_text())["overall"]["n_episodes"] == 1


def test_canonical_views_of_the_docs_figure_render_each_region():
    """docs/metaworld_canonical.png's grid: one canonical view per region, each covering most of its cell (the
    working box fills the fitted canonical camera)."""
    from argus_bench.metaworld.figures import canonical_views

    size = 32
    grid = np.asarray(canonical_views(["push-v3"], size=64, canonical_size=size))
    assert grid.shape == (size + 18, 5 * size + 150, 3)
    cells = grid[18:, 150:].reshape(size, 5, size, 3)
    covered = (cells.sum(-1) > 0).mean(axis=(0, 2))  # black = nothing splatted there
    assert (covered > 0.5).all(), covered
