"""Tests of the MuJoCo viewpoint benchmark (argus.bench)."""

from __future__ import annotations

import json
from pathlib import Path
import logging

import gymnasium as gym
import numpy as np
import pytest
import torch

import argus_bench  # noqa: F401  (registers the gym ids)
from argus_bench.tabletop.cameras import (
    BAND,
    FIXED_POSES,
    REGIONS,
    CameraPose,
    CameraSampler,
    regions_azimuth_span,
    spherical_coords,
)
from argus_bench.tabletop.env import TabletopEnv
from argus_bench.tabletop.tasks import TASKS
from argus.geometry import transform_points, unproject_depth

import mujoco  # noqa: E402

logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)


def _run_expert(env: TabletopEnv, seed: int, cameras="fixed") -> bool:
    env.reset(seed=seed, options={"cameras": cameras})
    expert = env.expert()
    info = {"is_success": False}
    while not expert.done:
        _, _, _, _, info = env.step(expert.act())
    for _ in range(4):
        if info["is_success"]:
            break
        _, _, _, _, info = env.step(expert.actions[-1])
    return bool(info["is_success"])


def _surface_distance(model: mujoco.MjModel, data: mujoco.MjData, gid: int, pts: np.ndarray) -> np.ndarray | None:
    """Unsigned distance of world points to the (exactly rendered) surface of a box or plane geom."""
    loc = (pts - data.geom_xpos[gid]) @ data.geom_xmat[gid].reshape(3, 3)
    t = model.geom_type[gid]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        q = np.abs(loc) - model.geom_size[gid]
        return np.abs(np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0))
    if t == mujoco.mjtGeom.mjGEOM_PLANE:
        return np.abs(loc[:, 2])
    return None  # cylinders are tessellated by the renderer: not an exact analytic surface


# ---------------------------------------------------------------------------------------------
# cameras and depth


@pytest.mark.parametrize(
    "task,cameras,size", [("pick_place", "a", (64, 64)), ("stack", "e", (64, 64)), ("pick_place", "diverse", (48, 80))]
)
def test_depth_unprojects_onto_true_surfaces(task, cameras, size):
    env = TabletopEnv(task, image_size=size, cameras=cameras)
    obs, _ = env.reset(seed=3)
    m, d = env.model, env.data
    try:
        for i, cam in enumerate(("cam0", "cam1")):
            T = obs[f"camera.{cam}.T_world_cam"].reshape(4, 4).astype(np.float64)
            K = obs[f"camera.{cam}.K"].reshape(3, 3).astype(np.float64)
            # the reported pose is MuJoCo's camera, converted from its -z-forward/+y-up frame
            np.testing.assert_allclose(T[:3, 3], d.cam_xpos[i], atol=1e-6)
            np.testing.assert_allclose(T[:3, :3] @ np.diag([1.0, -1.0, -1.0]), d.cam_xmat[i].reshape(3, 3), atol=1e-6)
            np.testing.assert_allclose(K, [[K[0, 0], 0, size[1] / 2], [0, K[0, 0], size[0] / 2], [0, 0, 1]])
            depth = obs[f"observation.depth.{cam}"]
            assert depth.shape == size and depth.dtype == np.float32
            seg = env.renderer.segmentation(d, cam)
            pts = unproject_depth(torch.from_numpy(depth).double(), torch.from_numpy(K))
            pw = transform_points(torch.from_numpy(T), pts.reshape(-1, 3)).numpy().reshape(*size, 3)
            valid = depth > 0
            assert valid.mean() > 0.5
            checked, objects = 0, 0
            for gid in np.unique(seg[valid]):
                if gid < 0:
                    continue
                mask = valid & (seg == gid)
                dist = _surface_distance(m, d, int(gid), pw[mask])
                if dist is None:
                    continue
                assert dist.max() < 5e-4, f"{m.geom(int(gid)).name}: {dist.max() * 1e3:.3f} mm off its surface"
                checked += int(mask.sum())
                objects += m.geom(int(gid)).name.startswith(("cube", "bowl"))
            assert checked > 0.5 * valid.sum() and objects >= 1
    finally:
        env.close()


def test_regions_span_and_sampling():
    assert set(REGIONS) == {"a", "b", "c", "d", "e"}
    assert REGIONS["a"].azimuth == 0.0  # head of the table: +x end, facing the robot base
    assert regions_azimuth_span() >= 135.0
    covered = sum(2 * r.half_azimuth for r in REGIONS.values())  # disjoint ellipses
    assert covered >= 135.0
    rng = np.random.default_rng(0)
    for reg in REGIONS.values():
        for _ in range(50):
            az, el, dist = reg.sample(rng)
            assert reg.contains(az, el) and BAND.contains(az, el)
            assert reg.distance[0] <= dist <= reg.distance[1]
        for _ in range(20):
            pair = reg.sample_pair(rng)
            assert len(pair) == 2
            for p in pair:
                az, el, dist = spherical_coords(np.asarray(p.eye) - np.asarray(p.target))
                assert reg.contains(az, el)
                T = p.T_world_cam()
                fwd = T[:3, 2]
                to_tgt = np.asarray(p.target) - T[:3, 3]
                np.testing.assert_allclose(fwd, to_tgt / np.linalg.norm(to_tgt), atol=1e-9)
                assert np.linalg.norm(np.asarray(p.target)[:2] - np.array([0.5, 0.0])) < 0.05
                assert fwd[2] < 0  # looking down at the table
    for p in FIXED_POSES:
        az, el, _ = p.spherical()
        assert REGIONS["a"].contains(az, el)
    a = CameraSampler("fixed").sample(rng)
    assert [q.eye for q in a] == [q.eye for q in FIXED_POSES]
    div = [CameraSampler("diverse").sample(rng) for _ in range(30)]
    azs = [p.spherical()[0] for pair in div for p in pair]
    assert max(azs) - min(azs) > 135.0  # the diverse band covers all regions
    with pytest.raises(ValueError, match="cameras must be one of"):
        CameraSampler("z")
    with pytest.raises(ValueError, match="eye"):
        CameraPose(eye=(0.5, 0.0, 1.0), target=(0.5, 0.0, 0.0))


def test_camera_poses_can_be_set_exactly():
    env = TabletopEnv("stack", image_size=32, obs_mode="rgb")
    poses = [CameraPose((1.1, 0.3, 0.5)), CameraPose.from_spherical(100.0, 30.0, 0.7)]
    obs, _ = env.reset(seed=0, options={"cameras": poses})
    for n, p in zip(("cam0", "cam1"), poses):
        np.testing.assert_allclose(obs[f"camera.{n}.T_world_cam"].reshape(4, 4), p.T_world_cam(), atol=1e-6)
    assert "observation.depth.cam0" not in obs and obs["observation.images.cam0"].shape == (32, 32, 3)
    env.close()


def test_world_to_pixels_puts_the_look_at_point_at_the_principal_point():
    from argus_bench.cameras import intrinsics, world_to_pixels

    pose, K = CameraPose((1.1, 0.3, 0.5), target=(0.5, 0.0, 0.0)), intrinsics(45.0, 48, 64)
    T = pose.T_world_cam()
    right = T[:3, 3] + 2.0 * T[:3, 2] + 0.1 * T[:3, 0]  # 2 m ahead, 0.1 m right: u = cx + fx * 0.05
    uv = world_to_pixels(np.stack([np.asarray(pose.target), right]), T, K)
    np.testing.assert_allclose(uv[0], K[:2, 2], atol=1e-9)
    np.testing.assert_allclose(uv[1], [K[0, 2] + K[0, 0] * 0.05, K[1, 2]], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# experts and the environment


@pytest.mark.parametrize("task", TASKS)
def test_expert_success_small_sample(task):
    # Deterministic given the seeds (no flakiness). 100/100 per task were measured on 100 seeds
    # (see the slow test); 9/10 is the bound a 95%-successful expert passes with >= 91% chance.
    env = TabletopEnv(task, obs_mode="state")
    ok = sum(_run_expert(env, seed) for seed in range(10))
    assert ok >= 9


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_expert_success_100_episodes(task):
    env = TabletopEnv(task, obs_mode="state")
    ok = sum(_run_expert(env, 1000 + seed) for seed in range(100))
    assert ok >= 95


def test_success_needs_the_task_done():
    env = TabletopEnv("pick_place", obs_mode="state")
    _, info = env.reset(seed=0)
    assert not info["is_success"]
    for _ in range(5):  # hovering does not succeed
        _, r, term, trunc, info = env.step(np.array([0.5, 0.0, 0.2, 0.0, 0.0], np.float32))
    assert not info["is_success"] and r == 0.0 and not term


def test_env_is_deterministic_given_the_seed():
    env = TabletopEnv("stack", image_size=32, cameras="c")
    runs = []
    for _ in range(2):
        obs, info = env.reset(seed=11)
        expert = env.expert()
        traj = [obs]
        for _ in range(12):
            obs, *_ = env.step(expert.act())
            traj.append(obs)
        runs.append(traj)
    for a, b in zip(*runs):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    other, _ = env.reset(seed=12)
    assert not np.array_equal(other["observation.state"], runs[0][0]["observation.state"])
    assert not np.array_equal(other["camera.cam0.T_world_cam"], runs[0][0]["camera.cam0.T_world_cam"])
    # object and camera streams can be fixed separately
    o1, i1 = env.reset(options={"cameras": "b", "object_seed": 5, "camera_seed": 1})
    o2, i2 = env.reset(options={"cameras": "d", "object_seed": 5, "camera_seed": 2})
    np.testing.assert_array_equal(i1["objects"]["cube_top"], i2["objects"]["cube_top"])
    assert not np.array_equal(o1["camera.cam0.T_world_cam"], o2["camera.cam0.T_world_cam"])
    env.close()


def test_gym_registration_and_spaces():
    from argus_bench import BENCHMARK_TASKS, env_id

    for task in BENCHMARK_TASKS["tabletop"]:
        env = gym.make(env_id(task), image_size=24, cameras="a")
        obs, info = env.reset(seed=0)
        assert env.observation_space.contains(obs), task
        assert "is_success" in info
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and "is_success" in info
        env.close()


def test_bad_inputs_raise_value_errors():
    with pytest.raises(ValueError, match="task must be one of"):
        TabletopEnv("towel")
    for size in ((1, 2, 3), 0, -5, True, (32, 4), (32.0, 32)):
        with pytest.raises(ValueError, match="image_size must be an int >= 8"):
            TabletopEnv("stack", image_size=size, obs_mode="state")
    with pytest.raises(ValueError, match="fovy must be"):
        TabletopEnv("stack", fovy=0, obs_mode="state")
    for steps in (0, -3, 2.5):
        with pytest.raises(ValueError, match="max_episode_steps must be an int >= 1 or None"):
            TabletopEnv("stack", max_episode_steps=steps, obs_mode="state")
    assert TabletopEnv("stack", max_episode_steps=7, obs_mode="state").max_episode_steps == 7
    env = TabletopEnv("stack", obs_mode="state")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 5"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"camera": "a"})
    with pytest.raises(ValueError, match="cameras must be one of"):
        env.reset(options={"cameras": "north"})


# ---------------------------------------------------------------------------------------------
# datasets


def test_generate_dataset_round_trip(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from argus_bench.tabletop.dataset import generate, record_demo
    from argus_bench.generate import parse_args

    root = tmp_path / "ds"
    cfg = parse_args(
        [
            "task=pick_place",
            "regime=diverse",
            "episodes=2",
            f"root={root}",
            "image_size=32",
            "seed=4",
            "workers=0",
            "progress=false",
        ]
    )
    summary = generate(cfg)
    assert summary["frames"] > 40 and (root / "meta" / "argus_bench.json").is_file()
    assert not (tmp_path / ".ds.incomplete").exists()

    ds = LeRobotDataset(
        cfg.resolved_repo_id,
        root=root,
        depth_output_unit="m",
        delta_timestamps={
            "observation.images.cam0": [-0.1, 0.0],
            "observation.state": [-0.2, -0.1, 0.0],
            "action": [0.0, 0.1, 0.2, 0.3],
        },
    )
    assert ds.num_episodes == 2 and ds.fps == 10 and len(ds) == summary["frames"]
    feats = ds.meta.features
    for cam in ("cam0", "cam1"):
        assert feats[f"observation.images.{cam}"]["shape"] == (32, 32, 3)
        assert feats[f"observation.depth.{cam}"]["info"]["is_depth_map"] is True
        for key, shape in ((f"camera.{cam}.T_world_cam", (16,)), (f"camera.{cam}.K", (9,))):
            assert feats[key]["dtype"] == "float32" and tuple(feats[key]["shape"]) == shape
            assert "OpenCV" in feats[key]["info"]["convention"] or "intrinsics" in feats[key]["info"]["convention"]
    assert feats["observation.state"]["names"][:3] == ["ee_x", "ee_y", "ee_z"]
    item = ds[3]
    assert item["observation.images.cam0"].shape == (2, 3, 32, 32)
    assert item["observation.state"].shape == (3, 5) and item["action"].shape == (4, 5)
    assert item["task"] == "pick up the red cube and place it in the bowl"

    # frames are bit-exact re-simulations of the recorded seeds (lossless PNG/TIFF, float32)
    meta = json.loads((root / "meta" / "argus_bench.json").read_text())
    env = TabletopEnv("pick_place", image_size=32)
    plain = LeRobotDataset(cfg.resolved_repo_id, root=root, depth_output_unit="m")
    for ep in meta["episodes"]:
        frames, ok = record_demo(env, ep["seed"], "diverse")
        assert ok and len(frames) == ep["length"]
        start = int(ds.meta.episodes[ep["episode"]]["dataset_from_index"])
        for t in (0, len(frames) - 1):
            got = plain[start + t]
            rgb = (got["observation.images.cam1"].permute(1, 2, 0) * 255).round().to(torch.uint8).numpy()
            np.testing.assert_array_equal(rgb, frames[t]["observation.images.cam1"])
            np.testing.assert_array_equal(got["observation.depth.cam0"][0].numpy(), frames[t]["observation.depth.cam0"])
            for key in ("camera.cam0.T_world_cam", "camera.cam1.K", "observation.state", "action"):
                np.testing.assert_array_equal(got[key].numpy(), frames[t][key], err_msg=key)
        T = plain[start]["camera.cam1.T_world_cam"].numpy().reshape(4, 4)
        np.testing.assert_allclose(T[:3, 3], ep["cameras"][1]["eye"], atol=1e-6)
    env.close()

    # a second identical request is a no-op; a different one into the same root is refused
    assert generate(cfg)["frames"] == summary["frames"]
    with pytest.raises(ValueError, match="overwrite"):
        generate(
            parse_args(["task=stack", "episodes=1", f"root={root}", "image_size=32", "workers=0", "progress=false"])
        )


def test_repose_every_draws_a_new_pair_every_k_frames():
    """3D-model training data: the calibration changes every k frames, the images follow it, and the
    demonstration (states, actions) is the one recorded without reposing."""
    from argus_bench.tabletop.dataset import GenerateConfig, record_demo

    env = TabletopEnv("pick_place", image_size=32)
    plain, ok0 = record_demo(env, 3, "diverse")
    frames, ok = record_demo(env, 3, "diverse", repose_every=4)
    assert ok and ok0 and len(frames) == len(plain)
    np.testing.assert_array_equal(np.stack([f["action"] for f in frames]), np.stack([f["action"] for f in plain]))
    T = np.stack([f["camera.cam0.T_world_cam"] for f in frames])
    change = np.flatnonzero(np.abs(np.diff(T, axis=0)).max(1) > 1e-6) + 1
    np.testing.assert_array_equal(change, np.arange(4, len(frames), 4))
    # every frame's depth, unprojected with that frame's own calibration, puts the table top at z = 0
    # (stale calibration after a repose would scatter it)
    for f in frames:
        for cam in ("cam0", "cam1"):
            depth = torch.from_numpy(f[f"observation.depth.{cam}"]).double()
            K = torch.from_numpy(f[f"camera.{cam}.K"].reshape(3, 3)).double()
            Tw = torch.from_numpy(f[f"camera.{cam}.T_world_cam"].reshape(4, 4)).double()
            pw = transform_points(Tw, unproject_depth(depth, K).reshape(-1, 3))[depth.reshape(-1) > 0]
            assert (pw[:, 2].abs() < 2e-3).double().mean() > 0.4
    assert not np.array_equal(frames[9]["observation.images.cam0"], plain[9]["observation.images.cam0"])
    with pytest.raises(ValueError, match="repose_every"):
        GenerateConfig(regime="fixed", repose_every=4).validate()
    with pytest.raises(ValueError, match="repose_every"):
        GenerateConfig(regime="diverse", repose_every=-1).validate()
    env.close()


def test_local_pairs_have_the_regions_baselines_anywhere_on_the_band():
    """repose_pairs=local: every pair (the first included) is region-sized, at any place of the diverse band."""
    from argus_bench.tabletop.cameras import BAND, CameraSampler, local_pair
    from argus_bench.tabletop.dataset import GenerateConfig, record_demo

    rng = np.random.default_rng(0)
    base = lambda pair: float(np.linalg.norm(np.asarray(pair[0].eye) - np.asarray(pair[1].eye)))  # noqa: E731
    local = [local_pair(rng) for _ in range(200)]
    region = [CameraSampler("c").sample(rng) for _ in range(200)]
    band = [CameraSampler("diverse").sample(rng) for _ in range(200)]
    assert abs(np.median([base(p) for p in local]) - np.median([base(p) for p in region])) < 0.03
    assert np.median([base(p) for p in band]) > 2.5 * np.median([base(p) for p in local])
    az = np.array([p[0].spherical()[0] for p in local])
    assert az.min() < BAND.azimuth[0] + 40 and az.max() > BAND.azimuth[1] - 40  # the whole band, not one region
    env = TabletopEnv("pick_place", image_size=32)
    frames, ok = record_demo(env, 3, "diverse", repose_every=4, repose_pairs="local")
    env.close()
    assert ok
    eye = lambda f, c: np.asarray(f[f"camera.{c}.T_world_cam"]).reshape(4, 4)[:3, 3]  # noqa: E731
    b = np.array([np.linalg.norm(eye(f, "cam0") - eye(f, "cam1")) for f in frames])
    assert b.max() < 0.4 and len({round(x, 6) for x in b}) >= len(frames) // 4
    with pytest.raises(ValueError, match="repose_pairs"):
        GenerateConfig(regime="diverse", repose_every=4, repose_pairs="wide").validate()
    with pytest.raises(ValueError, match="repose_pairs=local needs repose_every"):
        GenerateConfig(regime="diverse", repose_pairs="local").validate()


def test_interrupted_generation_resumes_to_the_uninterrupted_dataset(tmp_path, capsys):
    import shutil

    from lerobot.datasets import LeRobotDataset

    from argus_bench.tabletop.dataset import generate
    from argus_bench.generate import parse_args

    root, tmp = tmp_path / "ds", tmp_path / ".ds.incomplete"
    args = ["task=stack", "regime=fixed", "episodes=3", f"root={root}", "image_size=24", "workers=0", "progress=false"]
    simulated: list[int] = []

    def boom(i):
        simulated.append(i)
        if i == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        generate(parse_args(args), on_episode=boom)
    assert not root.exists() and tmp.exists()  # nothing at root; what was written waits in the hidden sibling

    # the next run simulates only episode 2 and ends with the dataset an uninterrupted run writes
    simulated.clear()
    capsys.readouterr()
    summary = generate(parse_args(args), on_episode=simulated.append)
    assert simulated == [2] and "after 2 of 3 demonstrations" in capsys.readouterr().out
    assert not tmp.exists()
    ref = generate(parse_args([*args[:3], f"root={tmp_path / 'ref'}", *args[4:]]))
    assert summary["episodes"] == ref["episodes"] and summary["frames"] == ref["frames"]
    a = LeRobotDataset("argus/bench_stack_fixed", root=root).hf_dataset.with_format("numpy")
    b = LeRobotDataset("argus/bench_stack_fixed", root=tmp_path / "ref").hf_dataset.with_format("numpy")
    for key in ("action", "observation.state", "episode_index", "frame_index"):
        np.testing.assert_array_equal(np.stack(a[key]), np.stack(b[key]), err_msg=key)
    with pytest.raises(ValueError, match="different or incomplete dataset"):  # PNG frames asked for as video
        generate(parse_args([*args[:3], f"root={tmp_path / 'ref'}", *args[4:], "video=true"]))

    # a leftover of another config, or one a hard kill tore, is deleted and the run restarts cleanly
    shutil.rmtree(root)
    (tmp / "data").mkdir(parents=True)
    (tmp / "data" / "half-written.parquet").write_bytes(b"PAR1 garbage")
    summary = generate(parse_args(args))
    assert not tmp.exists() and "removing the leftover" in capsys.readouterr().out
    assert LeRobotDataset("argus/bench_stack_fixed", root=root).num_episodes == 3 == len(summary["episodes"])

    # overwrite swaps the complete new copy in
    summary2 = generate(parse_args([*args[:2], "episodes=1", *args[3:], "overwrite=true"]))
    assert LeRobotDataset("argus/bench_stack_fixed", root=root).num_episodes == 1 == len(summary2["episodes"])

    # killed between the overwrite's two renames (root moved aside, the new copy complete): the next run
    # finishes the swap instead of regenerating
    os_replace = __import__("os").replace
    os_replace(root, tmp_path / ".ds.old")
    shutil.copytree(tmp_path / "ref", tmp)
    simulated.clear()
    assert len(generate(parse_args(args), on_episode=simulated.append)["episodes"]) == 3 and simulated == []
    assert not tmp.exists() and not (tmp_path / ".ds.old").exists() and (root / "meta" / "argus_bench.json").is_file()


def test_cli_help_lists_tasks(capsys):
    from argus_bench.generate import main, parse_args

    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for t in TASKS:
        assert t in out
    assert "regime" in out and "image_size" in out
    with pytest.raises(ValueError, match="unknown option"):
        parse_args(["tasks=stack"])
    with pytest.raises(ValueError, match="regime must be one of"):
        parse_args(["regime=random"])
    with pytest.raises(ValueError, match="episodes must be an integer"):
        parse_args(["episodes=ten"])
    for bad, name in (("seed=-1", "seed must be >= 0"), ("workers=-7", "workers must be -1"),
                      ("image_writer_threads=-2", "image_writer_threads must be >= 0")):
        with pytest.raises(ValueError, match=name):
            parse_args([bad, "root=x"])
    assert main(["task=nope"]) == 2


# ---------------------------------------------------------------------------------------------
# evaluation


def test_evaluation_helper(tmp_path):
    from argus_bench.evaluate import EvalResult, ExpertPolicy, evaluate_policy, markdown_table

    env = TabletopEnv("pick_place", image_size=32)
    seen = {}

    class Spy(ExpertPolicy):
        def select_action(self, observation):
            seen.update({k: (tuple(v.shape), v.dtype) for k, v in observation.items() if torch.is_tensor(v)})
            seen["task"] = observation["task"]
            return super().select_action(observation)

    res = evaluate_policy(
        Spy(env),
        "pick_place",
        regions=("a", "e"),
        episodes_per_region=2,
        env=env,
        out_dir=tmp_path,
        method="expert",
        canonical_view=lambda o: o["observation.images.cam0"],
        progress=False,
    )
    assert res.successes == {"a": 2, "e": 2} and res.mean() == 100.0 and res.stderr() == 0.0
    assert seen["observation.images.cam0"] == ((1, 3, 32, 32), torch.float32)
    assert seen["observation.depth.cam1"] == ((1, 1, 32, 32), torch.float32)
    assert seen["observation.state"] == ((1, 5), torch.float32)
    assert seen["camera.cam0.T_world_cam"] == ((1, 16), torch.float32) and seen["camera.cam1.K"] == (
        (1, 9),
        torch.float32,
    )
    assert seen["task"] == ["pick up the red cube and place it in the bowl"]
    assert json.loads((tmp_path / "results.json").read_text())["successes"] == {"a": 2, "e": 2}
    assert "| (a) | (e) |" in (tmp_path / "results.md").read_text()
    assert sorted(p.name for p in (tmp_path / "videos").iterdir()) == ["pick_place_a_0.mp4", "pick_place_e_0.mp4"]
    assert sorted(Path(v).name for v in res.videos) == ["pick_place_a_0.mp4", "pick_place_e_0.mp4"]
    assert all((tmp_path.parent / v).stat().st_size > 1000 for v in res.videos)  # relative to the run folder out_dir/..
    # same object configuration k in every region, different cameras
    ep = {(e["region"], e["k"]): e for e in res.episodes}
    assert (
        ep["a", 0]["object_seed"] == ep["e", 0]["object_seed"]
        and ep["a", 0]["camera_seed"] != ep["e", 0]["camera_seed"]
    )

    r = EvalResult("stack", "m", 10, {"a": 10, "b": 8, "c": 6, "d": 4, "e": 2})
    assert r.mean() == pytest.approx(60.0)
    assert r.stderr() == pytest.approx(np.std([100, 80, 60, 40, 20], ddof=1) / np.sqrt(5))
    table = markdown_table([r, res])
    assert table.splitlines()[2] == "| m (stack) | 10/10 | 8/10 | 6/10 | 4/10 | 2/10 | 60.0 ± 14.1 |"

    class Idle:
        def reset(self):
            pass

        def select_action(self, obs):
            return torch.tensor([[0.5, 0.0, 0.2, 0.0, 0.0]])

    idle = evaluate_policy(
        Idle(), "pick_place", regions=("b",), episodes_per_region=1, env=env, max_steps=3, progress=False
    )
    assert idle.successes == {"b": 0}
    with pytest.raises(ValueError, match="regions"):
        evaluate_policy(Idle(), "pick_place", regions=("z",), env=env)
    with pytest.raises(ValueError, match="seed must be >= 0"):
        evaluate_policy(Idle(), "pick_place", regions=("b",), seed=-1)  # before any environment is built
    with pytest.raises(ValueError, match="max_steps must be >= 1 or None"):
        evaluate_policy(Idle(), "pick_place", regions=("b",), env=env, max_steps=0)
    env.close()


@pytest.mark.slow
def test_sigkill_mid_generation_then_restart(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from lerobot.datasets import LeRobotDataset

    root = tmp_path / "ds"
    args = [
        sys.executable,
        "-m",
        "argus_bench.generate",
        "task=pick_place",
        "regime=fixed",
        f"root={root}",
        "image_size=32",
        "workers=0",
        "progress=false",
    ]
    proc = subprocess.Popen([*args, "episodes=200"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tmp = tmp_path / ".ds.incomplete"
    deadline = time.time() + 240
    while time.time() < deadline and not list(tmp.glob("data/*/*.parquet")):
        time.sleep(0.5)
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert tmp.exists() and not root.exists()  # killed mid-run: nothing at root
    assert subprocess.run([*args, "episodes=3"], capture_output=True).returncode == 0
    assert not tmp.exists()
    assert LeRobotDataset("argus/bench_pick_place_fixed", root=root).num_episodes == 3


@pytest.mark.slow
def test_100_demos_under_3_minutes(tmp_path):
    import time

    from argus_bench.tabletop.dataset import GenerateConfig, generate

    t = time.perf_counter()
    s = generate(
        GenerateConfig(task="pick_place", regime="diverse", episodes=100, root=str(tmp_path / "ds"), progress=False)
    )
    assert s["frames"] > 3000
    assert time.perf_counter() - t < 180.0  # 2 idle cores; a machine shared with other jobs is slower


def test_expert_through_the_batched_evaluation_loop(tmp_path):
    """eval.py expert=true: the scripted expert, 4 environments stepping together, succeeds everywhere."""
    from runner.closed_loop import evaluate_checkpoint

    cfg = {"expert": True, "method": None, "progress": False, "out_dir": str(tmp_path),
           "env": {"task": "pick_place", "regions": ["a", "b", "c", "d", "e"], "episodes_per_region": 2, "seed": 3,
                   "image_size": 32, "num_envs": 4, "videos_per_region": 0}}
    res = evaluate_checkpoint(cfg)
    assert len(res.episodes) == 10 and sum(e["success"] for e in res.episodes) >= 0.98 * 10
    assert res.timing["num_envs"] == 4 and res.timing["env_steps"] == sum(e["steps"] for e in res.episodes)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert {"region", "k", "success", "steps"} <= set(saved["episodes"][0]) and saved["timing"]["env_steps_per_s"] > 0


def _write_cell(root, regime: str, result, seed: int) -> None:
    """Write ``result`` where the study runner would: ``cell_path(root, task, regime, method, seed)``."""
    from study.report import cell_path

    f = cell_path(root, result.task, regime, result.method, seed)
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(result.to_json())


def test_report_tables_come_from_results_files(tmp_path):
    from argus_bench.evaluate import EvalResult
    from study.report import main, report

    r = EvalResult("pick_place", "dp_argus", 10, {"a": 9, "c": 7}, timing={"step": 3500, "train_seconds": 1800.0})
    p = tmp_path / "r.json"
    p.write_text(r.to_json())
    back = EvalResult.load(p)
    assert back.successes == r.successes and back.mean() == r.mean() == 80.0
    out = report([str(p)])
    assert "| r (pick_place) | 9/10 | 7/10 | 80.0 ± 10.0 |" in out and "step 3500, trained 30.0 min" in out
    assert main([str(tmp_path / "missing.json")]) == 2


def test_study_report_averages_seeds_and_regions(tmp_path):
    from argus_bench.evaluate import EvalResult
    from study.report import cell_path, load_cells, load_curves, main, passes_to, speedup, study_markdown, success_at

    full = {"fixed": 10, "a": 8, "b": 6, "c": 4, "d": 2, "e": 0}
    for seed, shift in ((0, 0), (1, 2)):  # seed 1 succeeds in 2 more layouts per region (capped at 10)
        succ = {r: min(10, v + shift) for r, v in full.items()}
        r = EvalResult("pick_place", "dp_argus", 10, succ, timing={"step": 3500, "train_seconds": 1200.0, "commit": "abc123"})
        _write_cell(tmp_path, "fixed", r, seed)
    _write_cell(tmp_path, "fixed", EvalResult("pick_place", "dp_none", 10, {"a": 5, "b": 0, "c": 0, "d": 0, "e": 0}), 0)
    (tmp_path / "pick_place" / "fixed" / "dp_none" / "notes.json").write_text("{}")  # not a cell file: ignored
    cells = load_cells(tmp_path)
    assert sorted((c.method, c.seed) for c in cells) == [("dp_argus", 0), ("dp_argus", 1), ("dp_none", 0)]
    md = study_markdown(cells)
    # region (a): (8 + 10) / 2 = 9.0; mean over (a)-(e) of seed-averaged rates: (90+70+50+30+10)/5 = 50
    # the 95% interval: Wilson at the effective episodes (bootstrap over seeds, then layouts); one seed: its pooled count
    # seeds column: each seed's own mean over (a)-(e), (8+6+4+2+0)/5 = 40% and (10+8+6+4+2)/5 = 60%
    assert "| DP + ARGUS (canonical view) | 0,1 (40, 60) | 10/10 | 9/10 | 7/10 | 5/10 | 3/10 | 1/10 | 50 ± 14 | 35–65 | 3500 steps, 20 min |" in md
    assert "| DP (raw cameras) | 0 | – | 5/10 | 0/10 | 0/10 | 0/10 | 0/10 | 10 ± 10 | 4–21 | – |" in md
    assert "counts seeds and layouts" in md
    assert md.index("DP + ARGUS") < md.index("DP (raw cameras)") and "commit abc123" in md
    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- study:start (python -m study.report study) -->\nold\n<!-- study:end -->\ntail\n")
    assert main(["study", f"results_dir={tmp_path}", f"out={tmp_path / 'docs' / 'results.md'}", f"readme={readme}"]) == 0
    text = readme.read_text()
    assert "old" not in text and text.endswith("<!-- study:end -->\ntail\n")
    assert "| DP + ARGUS (canonical view) | 50 % [35–65] (2 seeds) |" in text and "| DP (raw cameras) | 10 % [4–21] (1 seed) |" in text
    png = tmp_path / "docs" / "results.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "![success per region](results.png)" in (png.with_suffix(".md")).read_text()
    for step, passes, a in ((500, 2.0, 4), (1000, 4.0, 9), (1500, 6.0, 10)):  # a learning curve of dp_argus
        r = EvalResult("pick_place", "dp_argus", 10, {g: a for g in "abcde"}, timing={"step": step, "passes": passes})
        f = tmp_path / "pick_place" / "fixed" / "dp_argus" / "curve" / f"seed0_step{step:07d}.json"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(r.to_json())
    curves = load_curves(tmp_path)
    assert curves == {("pick_place", "fixed", "dp_argus"): [(2.0, 40.0, 500), (4.0, 90.0, 1000), (6.0, 100.0, 1500)]}
    assert passes_to(curves[("pick_place", "fixed", "dp_argus")], 80) == pytest.approx(2.0 + 40 / 50 * 2.0)
    assert passes_to(curves[("pick_place", "fixed", "dp_argus")], 90) == pytest.approx(4.0)
    assert passes_to([(1.0, 10.0, 1)], 80) is None
    for m, pts in (("dp_none", ((500, 2.0, 0), (1000, 4.0, 5), (1500, 6.0, 9))), ("dp_kyc", ((500, 2.0, 0), (1500, 6.0, 1)))):
        for step, passes, a in pts:  # slower baselines: dp_none reaches 80% at 4 + (80-50)/(90-50) * 2 = 5.5 passes
            f = tmp_path / "pick_place" / "fixed" / m / "curve" / f"seed0_step{step:07d}.json"
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(EvalResult("pick_place", m, 10, {g: a for g in "abcde"}, timing={"step": step, "passes": passes}).to_json())
    curves = load_curves(tmp_path)
    assert speedup(curves, ("pick_place", "fixed", "dp_none"), 80) == (pytest.approx(5.5 / 3.6), True)
    assert speedup(curves, ("pick_place", "fixed", "dp_kyc"), 80) == (pytest.approx(6.0 / 3.6), False)  # a lower bound
    assert speedup(curves, ("pick_place", "fixed", "dp_argus"), 80) is None
    assert len(load_cells(tmp_path)) == 3  # curve points are not cells
    assert main(["study", f"results_dir={tmp_path}", f"out={tmp_path / 'docs' / 'results.md'}", "readme="]) == 0
    md = (tmp_path / "docs" / "results.md").read_text()
    assert "![success vs dataset passes](results_curves.png)" in md and "| 3.6 | 4.0 | – |" in md
    assert "| 5.5 | 6.0 | 1.5x |" in md and "| not reached | not reached | > 1.7x (not reached) |" in md
    assert (tmp_path / "docs" / "results_curves.png").stat().st_size > 1000
    # the fixed regime's own cameras: no point holds them yet, then ARGUS at 6/10 -> 9/10, DP at 2/10 -> 5/10 -> 9/10
    assert load_curves(tmp_path, cameras="training") == {}
    for m, pts in (("dp_argus", ((500, 2.0, 6), (1000, 4.0, 9))), ("dp_none", ((500, 2.0, 2), (1000, 4.0, 5), (1500, 6.0, 9)))):
        for step, passes, fx in pts:
            f = tmp_path / "pick_place" / "fixed" / m / "curve" / f"seed0_step{step:07d}.json"
            r = EvalResult.load(f)
            f.write_text(EvalResult("pick_place", m, 10, {"fixed": fx, **r.successes}, timing=r.timing).to_json())
    train_c = load_curves(tmp_path, cameras="training")
    assert train_c[("pick_place", "fixed", "dp_argus")] == [(2.0, 60.0, 500), (4.0, 90.0, 1000)]
    assert load_curves(tmp_path)[("pick_place", "fixed", "dp_argus")][0] == (2.0, 40.0, 500)  # the regions: unchanged
    f = tmp_path / "pick_place" / "fixed" / "dp_argus" / "curve" / "seed0_step0002000.json"  # scored at its cameras only
    f.write_text(EvalResult("pick_place", "dp_argus", 10, {"fixed": 10}, timing={"step": 2000, "passes": 8.0}).to_json())
    assert load_curves(tmp_path, cameras="training")[("pick_place", "fixed", "dp_argus")][-1] == (8.0, 100.0, 2000)
    assert len(load_curves(tmp_path)[("pick_place", "fixed", "dp_argus")]) == 3  # no (a)-(e) point
    f.unlink()
    # ARGUS reaches 80% there at 2 + 20/30 * 2 = 3.33 passes, DP at 4 + 30/40 * 2 = 5.5: 1.65x; DP's (a)-(e) at 3.33
    # passes: between (2.0, 0) and (4.0, 50) -> 33%
    assert speedup(train_c, ("pick_place", "fixed", "dp_none"), 80) == (pytest.approx(5.5 / (2 + 40 / 30)), True)
    assert success_at(load_curves(tmp_path)[("pick_place", "fixed", "dp_none")], 2 + 40 / 30) == pytest.approx(100 / 3)
    assert success_at([(1.0, 10.0, 1)], 2.0) is None and success_at([(2.0, 50.0, 1)], 1.0) == pytest.approx(25.0)
    with pytest.raises(ValueError, match="cameras must be 'regions' or 'training'; got 'a'"):
        load_curves(tmp_path, cameras="a")
    assert main(["study", f"results_dir={tmp_path}", f"out={tmp_path / 'docs' / 'results.md'}", "readme="]) == 0
    md = (tmp_path / "docs" / "results.md").read_text()
    assert "### At the training cameras (fixed regime)" in md
    assert "| pick_place, fixed | DP (raw cameras) | 2.0: 20, 4.0: 50, 6.0: 90 | 5.5 | 1.7x | 33% at 3.3 |" in md
    assert main(["study", f"results_dir={tmp_path / 'nothing'}"]) == 2
    with pytest.raises(ValueError, match="method must be a plain name"):
        cell_path(tmp_path, "pick_place", "fixed", "../x", 0)


def test_study_report_reads_every_benchmark(tmp_path):
    """Meta-World cells live one level deeper (results/metaworld/<task>/...): read, tabled in their own section,
    charted, and the README gets one headline table per benchmark."""
    from argus_bench.evaluate import EvalResult
    from study.report import cell_path, headline_markdown, load_cells, load_curves, study_markdown

    for task, method, k in (("pick_place", "dp_argus", 8), ("pick-place-v3", "dp_argus", 9), ("pick-place-v3", "dp_none", 2)):
        _write_cell(tmp_path, "diverse", EvalResult(task, method, 10, {g: k for g in "abcde"}), 0)
    assert cell_path(tmp_path, "pick-place-v3", "diverse", "dp_none", 0) == tmp_path / "metaworld/pick-place-v3/diverse/dp_none/seed0.json"
    curve = tmp_path / "metaworld/pick-place-v3/diverse/dp_argus/curve/seed0_step0000500.json"
    curve.parent.mkdir()
    curve.write_text(EvalResult("pick-place-v3", "dp_argus", 10, {g: 5 for g in "abcde"}, timing={"passes": 2.0}).to_json())
    cells = load_cells(tmp_path)
    assert sorted((c.benchmark, c.task, c.method) for c in cells) == [
        ("metaworld", "pick-place-v3", "dp_argus"), ("metaworld", "pick-place-v3", "dp_none"), ("tabletop", "pick_place", "dp_argus")]
    assert load_curves(tmp_path) == {("pick-place-v3", "diverse", "dp_argus"): [(2.0, 50.0, 500)]}
    md = study_markdown(cells)
    assert md.index("## Tabletop") < md.index("### pick_place, diverse regime") < md.index("## Meta-World v3") \
        < md.index("### pick-place-v3, diverse regime")
    assert "Regions (b)-(e): DP + ARGUS (canonical view) 90%, DP (raw cameras) 20% (4.5x)." in md
    head = headline_markdown(cells)
    assert head.count("| method |") == 2 and "| DP (raw cameras) | 20 % [11–33] (1 seed) |" in head
    with pytest.raises(ValueError, match="task must be one of the benchmarks' tasks"):
        cell_path(tmp_path, "reach-v9", "diverse", "dp_none", 0)


def test_goal_table_from_cells(tmp_path):
    """Meta-World's goal checked from the files: DP + ARGUS's mean per regime (70% diverse, 60% fixed) and >= 3x
    plain DP over (b)-(e) wherever DP is above 10% there; a DP scored in only some of (b)-(e) leaves the ratio
    unknown (not zero); a cell DP + ARGUS has not run yet is listed as not run; the tabletop has no such table."""
    from argus_bench.evaluate import EvalResult
    from study.report import load_cells, study_markdown

    for task, regime, method, k in (("pick-place-v3", "diverse", "dp_argus", 9), ("pick-place-v3", "diverse", "dp_none", 2),
                                    ("push-v3", "diverse", "dp_argus", 5), ("push-v3", "diverse", "dp_none", 2),
                                    ("push-v3", "fixed", "dp_argus", 7), ("pick_place", "fixed", "dp_argus", 1)):
        _write_cell(tmp_path, regime, EvalResult(task, method, 10, {g: k for g in "abcde"}), 0)
    _write_cell(tmp_path, "diverse", EvalResult("shelf-place-v3", "dp_argus", 10, {g: 8 for g in "abcde"}), 0)
    _write_cell(tmp_path, "diverse", EvalResult("shelf-place-v3", "dp_none", 10, {g: 0 for g in "ab"}), 0)
    _write_cell(tmp_path, "fixed", EvalResult("shelf-place-v3", "dp_none", 10, {g: 1 for g in "abcde"}), 0)
    md = study_markdown(load_cells(tmp_path))
    goal = md[md.index("### Against the goal"):md.index("## Files")]
    assert "| 70% | 80% / – | – | not scored in all of (b)-(e): ratio unknown |" in goal
    assert md.index("### push-v3, fixed regime") < md.index("### Against the goal")
    assert "| pick-place-v3 | diverse | 90% (" in goal and "| 70% | 90% / 20% | 4.5x | met |" in goal
    assert "| 70% | 50% / 20% | 2.5x | mean under 70%; ratio under 3x |" in goal
    assert "| push-v3 | fixed | 70% (" in goal and "| 60% | 70% / – | – | DP not run: ratio unknown |" in goal
    assert "| shelf-place-v3 | fixed | not run | 60% | – | – | DP + ARGUS (canonical view) not run |" in goal  # open, not met
    assert "pick_place" not in goal and md.count("Against the goal") == 1


def test_success_vs_demonstrations_from_cells(tmp_path):
    from argus_bench.evaluate import EvalResult
    from study.report import demos_points, headline_markdown, load_cells, main

    for regime, per_region, demos in (("diverse-25demos", 2, None), ("diverse-100demos", 6, None), ("diverse", 8, 400)):
        _write_cell(tmp_path, regime, EvalResult("pick_place", "dp_argus", 10, {g: per_region for g in "abcde"},
                                                 timing={} if demos is None else {"train_demos": demos}), 0)
    cells = load_cells(tmp_path)
    pts = demos_points(cells)
    assert pts == {("pick_place", "diverse", "dp_argus"): [(25, 20.0, 0.0), (100, 60.0, 0.0), (400, 80.0, 0.0)]}
    assert "25demos" not in headline_markdown(cells)  # the README table keeps the regimes only
    assert main(["study", f"results_dir={tmp_path}", f"out={tmp_path / 'results.md'}", "readme="]) == 0
    assert "| pick_place, diverse | DP + ARGUS (canonical view) | 25: 20 ± 0, 100: 60 ± 0, 400: 80 ± 0 |" in (tmp_path / "results.md").read_text()
    assert (tmp_path / "results_demos.png").exists()
    # a cell file from before train_demos was recorded counts as the study recipe's (experiment=cpu) dataset
    old = tmp_path / "old"
    for regime, timing in (("diverse-100demos", {}), ("diverse", {})):
        _write_cell(old, regime, EvalResult("pick_place", "dp_argus", 10, {g: 5 for g in "abcde"}, timing=timing), 0)
    assert [p[0] for p in demos_points(load_cells(old))[("pick_place", "diverse", "dp_argus")]] == [100, 400]


def test_mean_interval_counts_seeds_and_layouts():
    from study.report.cells import mean_interval

    one = mean_interval(np.array([[5, 5, 5, 5, 5]]), 10)
    assert one == pytest.approx((36.6, 63.4), abs=0.1)  # one seed: the Wilson interval of its pooled 25/50
    low = mean_interval(np.array([[5, 0, 0, 0, 0]]), 10)
    assert low == pytest.approx((4.35, 21.36), abs=0.05)  # 5/50's Wilson interval, though four regions cannot vary
    edge = mean_interval(np.array([[10, 1, 0, 0, 0]]), 10)  # four regions at 0 or 10 of 10: 11/50's width, not 6
    assert edge[1] - edge[0] > 20
    spread = mean_interval(np.array([[0, 0, 0, 0, 0], [10, 10, 10, 10, 10]]), 10)
    assert spread[1] - spread[0] > 2 * (one[1] - one[0])  # seeds that disagree widen it beyond the layouts' noise
    agree = mean_interval(np.array([[5, 5, 5, 5, 5], [5, 5, 5, 5, 5]]), 10)
    assert agree[1] - agree[0] < one[1] - one[0]  # seeds that agree narrow it: twice the episodes
    assert mean_interval(np.zeros((1, 5)), 10)[0] == 0.0 and mean_interval(np.full((2, 5), 10), 10)[1] == 100.0
    assert mean_interval(np.zeros((1, 5)), 10)[1] == pytest.approx(7.1, abs=0.05)  # 0/50 is not a certainty
    assert mean_interval(np.array([[3, 7]]), 10) == mean_interval(np.array([[3, 7]]), 10)  # reproducible
    near = mean_interval(np.array([[10, 10, 10, 9, 10], [10, 10, 10, 10, 10]]), 10)
    assert near[0] < 99 <= near[1]  # the interval contains the 99% it measured
    with pytest.raises(ValueError, match="successes must lie in"):
        mean_interval(np.array([[11]]), 10)
    with pytest.raises(ValueError, match="non-empty"):
        mean_interval(np.array([1, 2]), 10)
    with pytest.raises(ValueError, match="level must lie"):
        mean_interval(np.array([[1, 2]]), 10, level=95)


def test_camera_offset_from_the_fixed_pair():
    from argus_bench.tabletop.cameras import FIXED_POSES, CameraPose
    from study.report import camera_offset_deg

    same = [{"eye": p.eye, "target": p.target} for p in FIXED_POSES]
    assert camera_offset_deg(same) == pytest.approx(0.0, abs=1e-6)
    az, el, d = FIXED_POSES[1].spherical()
    moved = CameraPose.from_spherical(az + 10.0, el, d)  # 10 degrees of azimuth about the same target, at 37 deg elevation
    off = camera_offset_deg([same[0], {"eye": moved.eye, "target": moved.target}])
    assert off == pytest.approx(10.0 * np.cos(np.deg2rad(37.0)), abs=0.1)


def test_evaluation_seed_families_are_disjoint():
    """env.seed picks a family of layouts: validation (1) and report (0) never share a layout, nor with training."""
    from argus_bench.tabletop.dataset import episode_seed
    from argus_bench.evaluate import EVAL_CAMERAS, eval_seeds

    fam = {s: {eval_seeds(s, r, k)[0] for r in EVAL_CAMERAS for k in range(50)} for s in (0, 1)}
    cams = {s: {eval_seeds(s, r, k)[1] for r in EVAL_CAMERAS for k in range(50)} for s in (0, 1)}
    from gymnasium.utils.seeding import np_random

    # the object seed env.reset(seed=episode_seed(...)) derives for a training demonstration
    train = {int(np_random(episode_seed(0, e, a))[0].integers(0, 2**31 - 1, size=2)[0]) for e in range(300) for a in range(2)}
    assert len(fam[0]) == len(fam[1]) == 50 and not fam[0] & fam[1] and not (fam[0] | fam[1]) & train
    assert len(cams[0]) == 50 * len(EVAL_CAMERAS) and not cams[0] & cams[1]
