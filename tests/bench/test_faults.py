"""Fault injection (argus_bench.faults): measured sizes of every fault, seeding, level 0 = a clean run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from argus.geometry import intrinsics_from_fov
from argus_bench.faults import (
    FAULTS, DepthSensor, blob_holes, corrupt_depth, discontinuities, episode_rng, fault_from_config, make_fault,
    perturb_poses, scale_focals, stereo_shadow,
)

pytestmark = pytest.mark.usefixtures("one_thread")

LEVELS = {
    "extrinsic": [{"translation_cm": 0.5, "rotation_deg": 0.5}, {"translation_cm": 1.0, "rotation_deg": 1.0},
                  {"translation_cm": 2.0, "rotation_deg": 2.0}, {"translation_cm": 5.0, "rotation_deg": 5.0}],
    "intrinsic": [{"delta": 0.01}, {"delta": 0.03}, {"delta": 0.05}],
    "depth": [{"noise": 1, "holes": 0.01}, {"noise": 2, "holes": 0.02}, {"noise": 4, "holes": 0.05}, {"noise": 8, "holes": 0.10}],
    "dropout": [{"fraction": 0.2}, {"fraction": 1.0}],
}


def _config(name: str) -> dict:
    from omegaconf import OmegaConf

    from argus_bench.evaluate import REPO

    return OmegaConf.to_container(OmegaConf.load(REPO / "configs" / "fault" / f"{name}.yaml"))


def _obs(H: int = 48, W: int = 48, seed: int = 0) -> dict[str, np.ndarray]:
    """An env-like observation: two cameras, a floor at 0.7 m with a box at 0.6 m in front of it."""
    rng = np.random.default_rng(seed)
    K = intrinsics_from_fov(45.0, (H, W), dtype=torch.float64).numpy()
    d = np.full((H, W), 0.7, np.float32)
    d[H // 3: 2 * H // 3, W // 3: 2 * W // 3] = 0.6
    obs = {"observation.state": np.zeros(5, np.float32)}
    for i, c in enumerate(("cam0", "cam1")):
        T = np.eye(4)
        T[:3, 3] = [0.3 * i, -0.5, 0.6]
        obs[f"observation.images.{c}"] = rng.integers(1, 255, (H, W, 3), dtype=np.uint8)
        obs[f"observation.depth.{c}"] = d.copy()
        obs[f"camera.{c}.K"] = K.astype(np.float32).reshape(9)
        obs[f"camera.{c}.T_world_cam"] = T.astype(np.float32).reshape(16)
    return obs


def test_configs_list_the_levels_and_bad_severities_name_the_key():
    for name, levels in LEVELS.items():
        c = _config(name)
        assert c["name"] == name and c["severity"] == 0 and c["severities"] == levels
        f = fault_from_config({**c, "severity": len(levels)})
        assert f.record() == {"name": name, "level": len(levels), "severity": levels[-1]}
        assert fault_from_config(c) is None  # level 0: no fault
    assert set(FAULTS) == {"none", *LEVELS} and fault_from_config(_config("none")) is None
    with pytest.raises(ValueError, match=r"fault.severity must be in 0..4 for fault=depth .* got 5"):
        fault_from_config({**_config("depth"), "severity": 5})
    with pytest.raises(ValueError, match=r"fault.severity must be in 0..2"):
        make_fault("dropout", -1, LEVELS["dropout"])
    with pytest.raises(ValueError, match=r"fault.severity must be an int"):
        make_fault("dropout", "1", LEVELS["dropout"])
    with pytest.raises(ValueError, match=r"fault.name must be one of"):
        make_fault("fog", 1, [{}])
    with pytest.raises(ValueError, match=r"fault.severities entry delta must be a number"):
        make_fault("intrinsic", 1, [{"delta": -0.1}])
    with pytest.raises(ValueError, match=r"unknown keys \['sigma'\]"):
        make_fault("depth", 1, [{"noise": 1, "holes": 0.0, "sigma": 2}])
    with pytest.raises(ValueError, match=r"fault.sensor.baseline_m must be a positive"):
        make_fault("depth", 1, LEVELS["depth"], sensor={"baseline_m": 0})
    with pytest.raises(ValueError, match=r"fault.burst_steps"):
        make_fault("dropout", 1, LEVELS["dropout"], burst_steps=0)
    with pytest.raises(ValueError, match=r"fault.severities must be given"):
        fault_from_config({"name": "depth", "severity": 1})


def test_extrinsic_bump_has_exactly_the_asked_angle_and_translation():
    g = torch.Generator().manual_seed(0)
    T = perturb_poses(torch.eye(4, dtype=torch.float64).expand(2000, 4, 4).clone(), 0.0, 0.0, g)
    torch.testing.assert_close(T, torch.eye(4, dtype=torch.float64).expand(2000, 4, 4))
    from argus.geometry import look_at  # a real camera pose: the bump is about its centre, in the world frame

    f64 = dict(dtype=torch.float64)
    T0 = look_at(torch.tensor([0.4, -0.6, 0.5], **f64), torch.tensor([0.0, 0.0, 0.1], **f64), torch.tensor([0.0, 0.0, 1.0], **f64))
    T0 = T0.expand(500, 4, 4).clone()
    for d_cm, th_deg in ((0.5, 0.5), (5.0, 5.0)):
        T1 = perturb_poses(T0, math.radians(th_deg), d_cm / 100, g)
        rel = T1[:, :3, :3] @ T0[:, :3, :3].transpose(-1, -2)
        angle = torch.arccos(((rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1))
        torch.testing.assert_close(angle, torch.full_like(angle, math.radians(th_deg)), atol=1e-7, rtol=0)
        move = (T1[:, :3, 3] - T0[:, :3, 3]).norm(dim=-1)
        torch.testing.assert_close(move, torch.full_like(move, d_cm / 100), atol=1e-12, rtol=0)
        assert torch.allclose(T1[:, 3], T0[:, 3]) and torch.allclose(torch.linalg.det(T1[:, :3, :3]), torch.ones(500, dtype=torch.float64))
        # random axes and directions: uniform on the sphere (mean ~ 0, second moment ~ I/3)
        dirs = (T1[:, :3, 3] - T0[:, :3, 3]) / (d_cm / 100)
        assert dirs.mean(0).abs().max() < 0.15 and (dirs.T @ dirs / 500 - torch.eye(3, dtype=dirs.dtype) / 3).abs().max() < 0.07


def test_fault_episodes_are_seeded_by_the_episode():
    f = make_fault("extrinsic", 4, LEVELS["extrinsic"])
    obs = _obs()
    a, b, c = f.episode(1, 2).apply(obs, 0), f.episode(1, 2).apply(obs, 7), f.episode(1, 3).apply(obs, 0)
    key = "camera.cam0.T_world_cam"
    np.testing.assert_array_equal(a[key], b[key])  # same episode: the same bump, at every step
    cam1 = "camera.cam1.T_world_cam"
    assert not np.allclose(a[key], c[key]) and not np.allclose(a[key] - obs[key], a[cam1] - obs[cam1])  # cameras independent
    assert not np.allclose(a[key], obs[key]) and obs is not a and np.array_equal(obs[key], _obs()[key])  # input untouched
    T0, T1 = (obs[key].reshape(4, 4).astype(np.float64), a[key].reshape(4, 4).astype(np.float64))
    assert np.linalg.norm(T1[:3, 3] - T0[:3, 3]) == pytest.approx(0.05, abs=1e-6)
    assert np.degrees(np.arccos((np.trace(T1[:3, :3] @ T0[:3, :3].T) - 1) / 2)) == pytest.approx(5.0, abs=1e-3)
    # the fault's stream is not the policy's: SeedSequence([so, sc]) vs episode_rng(so, sc, name)
    assert episode_rng(1, 2, "extrinsic").integers(1 << 62) != np.random.default_rng(np.random.SeedSequence([1, 2])).integers(1 << 62)
    # intrinsic: focal lengths scaled by 1 +- delta, a sign per camera, principal point kept
    fi = make_fault("intrinsic", 3, LEVELS["intrinsic"])
    signs = set()
    for k in range(8):
        ep = fi.episode(k, 5)
        o = ep.apply(obs, 0)
        for cam in ("cam0", "cam1"):
            K0, K1 = obs[f"camera.{cam}.K"].reshape(3, 3), o[f"camera.{cam}.K"].reshape(3, 3)
            r = K1[0, 0] / K0[0, 0]
            assert r == pytest.approx(K1[1, 1] / K0[1, 1]) and abs(abs(r - 1) - 0.05) < 1e-6 and np.array_equal(K1[:, 2], K0[:, 2])
            assert ep.summary()["focal_scale"][cam] == pytest.approx(r, abs=1e-6)
            signs.add(np.sign(r - 1))
    assert signs == {-1.0, 1.0}
    torch.testing.assert_close(scale_focals(torch.eye(3)[None] * 100, 1.5)[0].diagonal(), torch.tensor([150.0, 150.0, 100.0]))


def test_depth_noise_follows_the_datasheet_curve_quantised_to_a_millimetre():
    S = DepthSensor()
    assert S.focal_px == pytest.approx(446.8, abs=0.05)
    assert float(S.rms(torch.tensor(0.56))) == pytest.approx(1.124e-3, rel=1e-3)
    assert float(S.rms(torch.tensor(0.80))) == pytest.approx(2.292e-3, rel=1e-3)
    z0, H = 0.7, 160
    depth = torch.full((4, H, H), z0, dtype=torch.float64)
    K = intrinsics_from_fov(45.0, (H, H), dtype=torch.float64).expand(4, 3, 3)
    for m in (1.0, 8.0):
        out = corrupt_depth(depth, K, m, 0.0, DepthSensor(invalid_band=False), torch.Generator().manual_seed(3))
        assert bool((out > 0).all())  # a plane: no edges, no shadow, no holes
        mm = out * 1000
        torch.testing.assert_close(mm, mm.round(), atol=1e-6, rtol=0)  # 1 mm quantisation
        err = out - z0
        sigma = m * float(S.rms(torch.tensor(z0)))
        # quantisation adds q^2 / 12 to the variance; sampling error of a std over n pixels ~ 1 / sqrt(2 n)
        want = math.sqrt(sigma**2 + 1e-6 / 12)
        assert float(err.std()) == pytest.approx(want, rel=4 / math.sqrt(2 * err.numel())), (m, float(err.std()), want)
        assert abs(float(err.mean())) < 4 * want / math.sqrt(err.numel())
    # the left invalid band: pixels whose match falls outside the right image, fx b / z wide
    band = corrupt_depth(depth[:1], K[:1], 1.0, 0.0, S, torch.Generator().manual_seed(0)) == 0
    width = float(K[0, 0, 0]) * S.baseline_m / z0
    assert bool(band[0, :, : math.floor(width - 0.5)].all()) and not bool(band[0, :, math.ceil(width + 0.5):].any())


def test_depth_edges_shadows_and_blob_holes():
    S = DepthSensor(invalid_band=False)
    H, W = 60, 80
    K = intrinsics_from_fov(45.0, (H, W), dtype=torch.float64)[None]
    fx = K[:, 0, 0]
    # an oblique plane (inverse depth affine in the pixel): never an edge, never a shadow
    rays = torch.stack(torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij"), -1).double()
    plane = 1.0 / (1.0 + 0.02 * rays[..., 0] + 0.01 * rays[..., 1])  # 1/z = a + b v + c u
    assert not bool(discontinuities(plane[None], S, fx).any()) and not bool(stereo_shadow(plane[None], S, fx).any())
    # a box at 0.5 m on a wall at 0.8 m: the wall's pixels next to the box are lost, the box keeps its own
    d = torch.full((1, H, W), 0.8, dtype=torch.float64)
    d[:, 20:40, 30:50] = 0.5
    e = discontinuities(d, S, fx)[0]
    ring = torch.zeros(H, W, dtype=torch.bool)
    ring[19:41, 29:51] = True
    ring[20:40, 30:50] = False
    ring[19, 29] = ring[19, 50] = ring[40, 29] = ring[40, 50] = False  # 4-neighbours: the corners see no box
    assert torch.equal(e, ring)
    # the stereo shadow: fx b (1/0.5 - 1/0.8) pixels of wall at the left of the box (right imager at +x)
    sh = stereo_shadow(d, S, fx)[0]
    width = float(fx) * S.baseline_m * (1 / 0.5 - 1 / 0.8)
    cols = sh[20:40].any(0).nonzero()[:, 0]
    assert cols.max() == 29 and len(cols) == round(width) and not bool(sh[:20].any() or sh[40:].any())
    # holes: exactly the asked fraction, as blobs (most hole pixels have hole neighbours), different every draw
    g = torch.Generator().manual_seed(1)
    holes = blob_holes((3, H, W), torch.tensor([0.01, 0.05, 0.10]), 0.06 * W, d, g)
    for i, f in enumerate((0.01, 0.05, 0.10)):
        assert int(holes[i].sum()) == round(f * H * W)
    h = holes[2].float()
    nb = sum(torch.roll(h, s, dim) for s in (1, -1) for dim in (0, 1))
    assert float((nb[h.bool()] >= 2).float().mean()) > 0.8  # salt noise at 10% would give ~5%
    assert not torch.equal(holes[1], blob_holes((1, H, W), 0.05, 0.06 * W, d, g)[0])
    # all together on a real-looking frame: finite, 0 where invalid, the ring and the holes among the zeros
    out = corrupt_depth(d, K, 2.0, 0.05, S, torch.Generator().manual_seed(2))
    assert bool(torch.isfinite(out).all()) and bool((out[0][ring] == 0).all())
    assert float((out == 0).double().mean()) >= 0.05 + float(ring.double().mean()) - 0.03


def test_depth_fault_draws_per_step_and_dropout_blanks_one_camera():
    obs = _obs()
    f = make_fault("depth", 2, LEVELS["depth"])
    ep = f.episode(4, 5)
    a, b, c = ep.apply(obs, 0), ep.apply(obs, 1), f.episode(4, 5).apply(obs, 0)
    k = "observation.depth.cam0"
    np.testing.assert_array_equal(a[k], c[k])  # the same episode and step: the same frame
    assert not np.array_equal(a[k], b[k]) and a[k].dtype == np.float32 and np.isfinite(a[k]).all()
    assert np.array_equal(a["observation.images.cam0"], obs["observation.images.cam0"])
    d = make_fault("dropout", 2, LEVELS["dropout"])
    dropped = {d.episode(k, 1).dropped for k in range(12)}
    assert dropped == {"cam0", "cam1"}
    ep = d.episode(0, 1)
    other = "cam1" if ep.dropped == "cam0" else "cam0"
    for step in (0, 50):
        o = ep.apply(obs, step)
        assert o[f"observation.images.{ep.dropped}"].dtype == np.uint8 and not o[f"observation.images.{ep.dropped}"].any()
        assert not o[f"observation.depth.{ep.dropped}"].any()
        assert np.array_equal(o[f"observation.images.{other}"], obs[f"observation.images.{other}"])
        assert np.array_equal(o[f"camera.{ep.dropped}.K"], obs[f"camera.{ep.dropped}.K"])  # calibration still known
    assert ep.summary() == {"dropped": ep.dropped}
    # 20%: bursts of burst_steps steps, each out with probability 0.2
    d = make_fault("dropout", 1, LEVELS["dropout"], burst_steps=5)
    ep = d.episode(3, 3)
    out = np.array([d.missing(ep, s) for s in range(5000)])
    assert abs(out.mean() - 0.2) < 0.04 and all(len(set(out[i:i + 5])) == 1 for i in range(0, 5000, 5))


def test_level_zero_is_a_clean_run_and_faults_reach_the_policy(tmp_path):
    """Through evaluate_policy with the scripted expert plus a probe of what it receives (64 px, a few steps)."""
    from argus_bench.evaluate import ExpertPolicy, evaluate_policy
    from argus_bench.tabletop.env import TabletopEnv

    env = TabletopEnv("pick_place", image_size=32)

    class Probe(ExpertPolicy):
        def __init__(self, env):
            super().__init__(env)
            self.seen = []

        def select_action(self, observation):
            self.seen.append({k: v.clone() for k, v in observation.items() if torch.is_tensor(v)})
            a = super().select_action(observation)
            # the action depends on what it is told (depth, intrinsics, pose): a fault must change the episode
            told = (observation["observation.depth.cam0"].mean() + observation["camera.cam0.K"][:, 0] / 1e3
                    + observation["camera.cam0.T_world_cam"][:, 3])
            return a + 0.01 * told.float()[:, None] * torch.tensor([1.0, 0, 0, 0, 0])

    def run(fault, out=None):
        p = Probe(env)
        res = evaluate_policy(p, "pick_place", regions=("a",), episodes_per_region=2, env=env, max_steps=4,
                              progress=False, fault=fault, out_dir=out, videos_per_region=0)
        return res, p.seen

    clean, seen0 = run(None)
    for name, levels in LEVELS.items():
        res, seen = run(make_fault(name, 0, levels))  # level 0 = no fault
        assert res.episodes == clean.episodes and len(seen) == len(seen0)
        for a, b in zip(seen0, seen):
            assert all(torch.equal(a[k], b[k]) for k in a)
    for name, levels in LEVELS.items():
        res, seen = run(make_fault(name, len(levels), levels), tmp_path / name)
        assert res.fault == {"name": name, "level": len(levels), "severity": levels[-1]}
        assert json.loads((tmp_path / name / "results.json").read_text())["fault"]["level"] == len(levels)
        changed = {k for k in seen0[0] if not torch.equal(seen0[0][k], seen[0][k])}  # the first step: same scene
        want = {"extrinsic": {"camera.cam0.T_world_cam", "camera.cam1.T_world_cam"},
                "intrinsic": {"camera.cam0.K", "camera.cam1.K"},
                "depth": {"observation.depth.cam0", "observation.depth.cam1"}}.get(name)
        if want is not None:
            assert want <= changed and not any(k.startswith("observation.images") for k in changed), (name, changed)
            assert [e["final_state"] for e in res.episodes] != [e["final_state"] for e in clean.episodes]
        else:  # dropout 1.0: the dropped camera black and without depth at every step (one env: episodes in turn)
            t = 0
            for e in res.episodes:
                cam = e["fault"]["dropped"]
                for o in seen[t:t + e["steps"]]:
                    assert not o[f"observation.images.{cam}"].any() and not o[f"observation.depth.{cam}"].any()
                    assert all(o[f"observation.images.{c}"].any() for c in ("cam0", "cam1") if c != cam)
                t += e["steps"]
            assert t == len(seen) > 0
    assert clean.fault == {"name": "none", "level": 0, "severity": None}
    env.close()


def test_eval_config_picks_the_entry_and_the_expert_runs_under_it(tmp_path):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from argus_bench.evaluate import REPO
    from runner.closed_loop import evaluate_checkpoint

    with initialize_config_dir(config_dir=str(REPO / "configs"), version_base="1.3"):
        assert OmegaConf.to_container(compose("eval").fault) == _config("none")
        cfg = OmegaConf.to_container(compose("eval", overrides=["fault=extrinsic", "fault.severity=3", "expert=true", "env.task=pick_place",
                                                                f"out_dir={tmp_path}", "env.image_size=32", "env.regions=[b]",
                                                                "env.episodes_per_region=1", "env.max_steps=2", "progress=false"]))
        train = compose("train", overrides=["fault@final_eval.fault=dropout", "final_eval.fault.severity=2"])
        assert fault_from_config(OmegaConf.to_container(train.final_eval.fault)).record()["severity"] == {"fraction": 1.0}
        assert compose("train").final_eval.fault.name == "none"
    assert fault_from_config(cfg["fault"]).severity == LEVELS["extrinsic"][2]
    res = evaluate_checkpoint(cfg)
    assert res.fault == {"name": "extrinsic", "level": 3, "severity": {"translation_cm": 2.0, "rotation_deg": 2.0}}
    with pytest.raises(ValueError, match=r"fault.severity must be in 0..4"):
        evaluate_checkpoint({**cfg, "fault": {**cfg["fault"], "severity": 9}})
