"""Policy heads: the loss falls on a tiny dataset, select_action shapes and frame, bad-input messages."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import compose_train, env_obs

from runner.build import build
from runner.train_loop import train

pytestmark = pytest.mark.usefixtures("one_thread")


def smoke(data_dir, out_dir, *overrides: str):
    return compose_train(["experiment=smoke", f"paths.data_dir={data_dir}", f"output_dir={out_dir}", "progress=false", *overrides])


@pytest.mark.parametrize("preprocess", ["none", "argus", "kyc"])
def test_dp_loss_falls(synthetic_data_dir, tmp_path, preprocess):
    out = train(smoke(synthetic_data_dir, tmp_path, f"preprocess={preprocess}", "steps=100", "save_freq=1000"))
    first, last = np.mean(out["losses"][:10]), np.mean(out["losses"][-10:])
    assert last < 0.65 * first, (preprocess, first, last)


@pytest.mark.parametrize("preprocess", ["none", "argus", "kyc", "vista_depth"])
def test_dp_select_action_shapes(synthetic_data_dir, tmp_path, preprocess):
    b = build(smoke(synthetic_data_dir, tmp_path, f"preprocess={preprocess}"))
    policy, ds = b["policy"].eval(), b["dataset"]
    cfg = b["policy_config"]
    item = ds[5]
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor)}
    chunk = policy.predict_action_chunk(batch)
    assert chunk.shape == (1, cfg.n_action_steps, 4)
    policy.reset()
    acts = [policy.select_action(env_obs(item)) for _ in range(cfg.n_action_steps + 1)]  # crosses a chunk boundary
    assert all(a.shape == (1, 4) and torch.isfinite(a).all() for a in acts)
    # training-mode forward on a real batch gives a finite scalar loss
    policy.train()
    loss, info = policy(batch)
    assert loss.ndim == 0 and torch.isfinite(loss) and info["loss"] == pytest.approx(float(loss.detach()))


def test_kyc_views_are_image_plus_plucker_rays(synthetic_data_dir, tmp_path):
    from argus.geometry import plucker_rays

    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=kyc"))
    batch = {k: v[None] for k, v in b["dataset"][3].items() if isinstance(v, torch.Tensor)}
    views = b["preprocess"](batch)["views"]
    assert views.shape == (1, 2, 2, 9, 32, 32)  # [B, T, V, 3 + 6, H, W]
    K = batch["camera.cam1.K"].reshape(1, 2, 3, 3)
    T = batch["camera.cam1.T_world_cam"].reshape(1, 2, 4, 4)
    torch.testing.assert_close(views[:, :, 1, 3:], plucker_rays(K, T, (32, 32)))
    torch.testing.assert_close(views[:, :, 0, :3], batch["observation.images.cam0"])
    # the encoders' first convolution takes the 9 channels; one encoder per camera
    encs = b["policy"].model.rgb_encoder
    assert len(encs) == 2 and all(e.backbone[0].in_channels == 9 for e in encs)
    shared = build(smoke(synthetic_data_dir, tmp_path / "shared", "preprocess=kyc", "preprocess.shared_encoder=true"))["policy"]
    assert not isinstance(shared.model.rgb_encoder, torch.nn.ModuleList) and shared.model.rgb_encoder.backbone[0].in_channels == 9
    # ray_scale multiplies the ray channels only; a non-positive one is refused at the boundary
    scaled = build(smoke(synthetic_data_dir, tmp_path / "scaled", "preprocess=kyc", "preprocess.ray_scale=0.1"))["preprocess"](batch)["views"]
    torch.testing.assert_close(scaled[:, :, :, 3:], 0.1 * views[:, :, :, 3:])
    torch.testing.assert_close(scaled[:, :, :, :3], views[:, :, :, :3])
    with pytest.raises(ValueError, match=r"ray_scale must be a positive finite number .* got 0"):
        build(smoke(synthetic_data_dir, tmp_path / "zero", "preprocess=kyc", "preprocess.ray_scale=0"))


def test_kyc_zero_stem_starts_as_plain_dp_and_learns_the_rays(synthetic_data_dir, tmp_path):
    """stem_init=zero_extra: with the same seed, the 9-channel stem equals plain DP's 3-channel stem on its RGB
    slice and is zero on the rays (the encoders' features are plain DP's at init); the ray weights get gradients."""
    torch.manual_seed(0)
    kyc = build(smoke(synthetic_data_dir, tmp_path / "k", "preprocess=kyc", "policy.stem_init=zero_extra"))["policy"]
    torch.manual_seed(0)
    dp = build(smoke(synthetic_data_dir, tmp_path / "d", "preprocess=none"))["policy"]
    for ek, ed in zip(kyc.model.rgb_encoder, dp.model.rgb_encoder):
        wk, wd = ek.backbone[0].weight, ed.backbone[0].weight
        assert wk.shape[1] == 9 and wd.shape[1] == 3
        torch.testing.assert_close(wk[:, :3], wd, rtol=0, atol=0)
        assert float(wk.detach()[:, 3:].abs().max()) == 0.0
        x = torch.rand(2, 9, 32, 32)
        torch.testing.assert_close(ek.backbone(x), ed.backbone(x[:, :3]), rtol=1e-5, atol=1e-6)
        ek.backbone(x).sum().backward()
        assert float(wk.grad[:, 3:].abs().sum()) > 0
    with pytest.raises(ValueError, match="stem_init must be"):
        build(smoke(synthetic_data_dir, tmp_path / "x", "preprocess=kyc", "policy.stem_init=copy"))


@pytest.mark.parametrize("mode", ["sample", "resized"])
def test_per_sample_training_crops(synthetic_data_dir, tmp_path, mode):
    """crop_mode=sample / resized: each sample of a batch gets its own window (LeRobot's default draws one per
    batch); resized also draws its size; evaluation keeps the centre crop; no parameters join the state dict."""
    pol = build(smoke(synthetic_data_dir, tmp_path, "preprocess=kyc", f"policy.crop_mode={mode}"))["policy"]
    base = build(smoke(synthetic_data_dir, tmp_path / "b", "preprocess=kyc"))["policy"]
    assert set(pol.state_dict()) == set(base.state_dict())
    enc = pol.model.rgb_encoder[0]
    x = torch.rand(1, 9, 32, 32).expand(8, -1, -1, -1)
    torch.manual_seed(0)
    y = enc.maybe_random_crop(x)
    assert y.shape == enc.center_crop(x).shape and not all(torch.equal(y[0], y[i]) for i in range(1, 8))
    enc.eval()
    torch.testing.assert_close(enc.center_crop(x), base.model.rgb_encoder[0].center_crop(x))
    with pytest.raises(ValueError, match="crop_mode must be"):
        build(smoke(synthetic_data_dir, tmp_path / "x", "policy.crop_mode=window"))


def test_canonical_view_crop_comes_from_the_experiment(synthetic_data_dir, tmp_path):
    """dataset.canonical.crop_ratio is the head's random crop of the canonical view when policy.crop_ratio is null:
    Meta-World's recipe drops it (1.0), the tabletop's keeps 0.9; raw cameras keep 0.9 either way; an explicit
    policy.crop_ratio wins; a ratio outside (0, 1] is refused by name."""
    assert compose_train(["experiment=cpu_metaworld", "preprocess=argus"]).preprocess.crop_ratio == 1.0
    assert compose_train(["experiment=cpu", "preprocess=argus"]).preprocess.crop_ratio == 0.9
    cases = ((["preprocess=argus", "++dataset.canonical.crop_ratio=1.0"], 1.0), (["preprocess=argus"], 0.9),
             (["preprocess=none", "++dataset.canonical.crop_ratio=1.0"], 0.9),
             (["preprocess=argus", "++dataset.canonical.crop_ratio=1.0", "policy.crop_ratio=0.8"], 0.8))
    for i, (extra, want) in enumerate(cases):
        extra = ["policy.crop_ratio=null", *extra]  # the recipe's: the preprocessing decides
        assert build(smoke(synthetic_data_dir, tmp_path / str(i), *extra))["policy"].config.crop_ratio == want, extra
    with pytest.raises(ValueError, match=r"crop_ratio must be in \(0, 1\]"):
        build(smoke(synthetic_data_dir, tmp_path / "bad", "preprocess=argus", "++dataset.canonical.crop_ratio=1.5"))


def test_kyc_actions_are_relative_in_training_and_absolute_out(synthetic_data_dir, tmp_path):
    """KYC trains on action - state (xyz); select_action adds the current state back (world frame)."""
    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=kyc"))
    policy, ds = b["policy"].eval(), b["dataset"]
    assert policy.config.action_mode == "relative"
    # the normaliser holds the range of action - state over every training chunk
    for i in (0, 17, 45):
        item = ds[i]
        rel = item["action"][:, :3] - item["observation.state"][-1, :3]
        assert bool((rel >= policy.action_norm.vmin[:3] - 1e-6).all() and (rel <= policy.action_norm.vmax[:3] + 1e-6).all())
    # whatever (normalised, relative) chunk the sampler returns, the env gets it plus the current state
    H, A = policy.config.horizon, 4
    policy.model.conditional_sample = lambda B, global_cond=None, generator=None, noise=None: torch.zeros(B, H, A)
    item = ds[30]
    policy.reset()
    a = policy.select_action(env_obs(item))[0]
    mid = policy.action_norm.unnormalize(torch.zeros(A))
    state = item["observation.state"][-1]
    torch.testing.assert_close(a[:3], mid[:3] + state[:3])
    torch.testing.assert_close(a[3:], mid[3:])  # gripper stays absolute
    # the training target is relative: the loss sees action - state (normalised)
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor)}
    seen = {}
    policy.model.compute_loss = lambda inputs: seen.setdefault("a", inputs["action"]).sum() * 0
    policy(batch)
    want = policy.action_norm.normalize(batch["action"] - torch.cat([state[:3], torch.zeros(1)]))
    torch.testing.assert_close(seen["a"], want)


def test_vista_depth_rerenders_views_in_training_only(synthetic_data_dir, tmp_path):
    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=vista_depth", "preprocess.p=1.0"))
    pre = b["preprocess"]
    batch = {k: v[None] for k, v in b["dataset"][8].items() if isinstance(v, torch.Tensor)}
    raw = torch.stack([batch["observation.images.cam0"], batch["observation.images.cam1"]], 2)
    pre.eval()
    torch.testing.assert_close(pre(batch)["views"], raw)
    pre.train()
    out = pre(batch)
    assert out["views"].shape == raw.shape and out["T_world_cam"].shape == (*raw.shape[:3], 4, 4)
    assert not torch.allclose(out["T_world_cam"][0, 0, 0], batch["camera.cam0.T_world_cam"][0, 0].reshape(4, 4))


def test_vista_depth_view_is_what_a_camera_at_the_new_pose_sees():
    """The augmented view of the analytic table scene equals the scene ray-cast from the pose it reports."""
    from policies.preprocess import VistaDepthPreprocess
    from argus_bench.raycast import render_plane_scene, synthetic_camera

    size, target, ee = (64, 64), torch.tensor([0.05, -0.04]), torch.tensor([-0.08, 0.06])
    K, T = synthetic_camera(20.0, 50.0, image_size=size)
    img, depth = render_plane_scene(K, T, size, target, ee)
    batch = {"observation.images.cam0": img[None, None], "observation.depth.cam0": depth[None, None],
             "camera.cam0.K": K.reshape(1, 1, 9), "camera.cam0.T_world_cam": T.reshape(1, 1, 16)}
    pre = VistaDepthPreprocess(["cam0"], p=1.0, arc_deg=25.0, elevation_deg=8.0, translate_m=0.02).train()
    for seed in range(3):
        torch.manual_seed(seed)
        out = pre(batch)
        view, T_new = out["views"][0, 0, 0], out["T_world_cam"][0, 0, 0]
        angle = torch.rad2deg(torch.arccos(((T_new[:3, :3].T @ T[:3, :3]).trace() - 1).clamp(-2, 2) / 2))
        assert 0.5 < float(angle) <= (25.0**2 + 8.0**2) ** 0.5 + 1e-3  # moved, within the configured range
        truth, _ = render_plane_scene(K, T_new, size, target, ee)
        old_view_err = (img - truth).abs().mean(0)
        covered = view.amax(0) > 0
        err = (view - truth).abs().mean(0)
        assert covered.float().mean() > 0.6
        # nearly every covered pixel matches the new camera; the unaugmented image does not
        assert float((err[covered] < 0.1).float().mean()) > 0.9, seed
        assert float(err[covered].median()) < 0.02 < float(old_view_err[covered].mean()), seed


# ------------------------------------------------------------------------------ bad input
@pytest.mark.parametrize("preprocess", ["argus", "kyc"])
def test_dataset_without_calibration_is_a_clear_error(synthetic_data_dir, tmp_path, preprocess):
    cfg = smoke(synthetic_data_dir, tmp_path, f"preprocess={preprocess}", f"dataset.root={synthetic_data_dir / 'nocalib'}",
                "dataset.repo_id=argus/nocalib")
    with pytest.raises(ValueError, match=rf"preprocess={preprocess} needs .*calibration.*camera\.cam0\.K"):
        build(cfg)


def test_none_preprocess_trains_without_calibration(synthetic_data_dir, tmp_path):
    cfg = smoke(synthetic_data_dir, tmp_path, "preprocess=none", f"dataset.root={synthetic_data_dir / 'nocalib'}",
                "dataset.repo_id=argus/nocalib", "steps=2")
    losses = train(cfg)["losses"]
    assert len(losses) == 2 and np.isfinite(losses).all() and min(losses) > 0, losses


def test_missing_dataset_and_camera_messages(synthetic_data_dir, tmp_path):
    with pytest.raises(ValueError, match=r"dataset.root must be a LeRobot dataset.*argus_bench.generate"):
        build(smoke(synthetic_data_dir, tmp_path, "dataset=tabletop"))
    with pytest.raises(ValueError, match=r"lacks \['observation.images.cam7'\].*Check dataset.cameras"):
        build(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "dataset.cameras=[cam0,cam7]"))


def test_bad_batches_and_observations(synthetic_data_dir, tmp_path):
    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=argus"))
    policy = b["policy"]
    item = b["dataset"][4]
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor)}
    with pytest.raises(ValueError, match=r"batch is missing \['camera.cam1.T_world_cam'\]"):
        policy({k: v for k, v in batch.items() if k != "camera.cam1.T_world_cam"})
    with pytest.raises(ValueError, match=r"action must be \[B, horizon=16, 4\]; got \[1, 8, 4\]"):
        policy({**batch, "action": batch["action"][:, :8]})
    with pytest.raises(ValueError, match=r"camera.cam0.K must be \[B, T, 9\]"):
        policy({**batch, "camera.cam0.K": batch["camera.cam0.K"][..., :4]})
    obs = env_obs(item)
    del obs["observation.state"]
    with pytest.raises(ValueError, match=r"select_action\(obs\): batch is missing \['observation.state'\]"):
        policy.select_action(obs)
    bad = env_obs(item)
    bad["observation.images.cam0"] = bad["observation.images.cam0"][..., :2]
    with pytest.raises(ValueError, match=r"observation.images.cam0: uint8 images must be \[..., H, W, 3\]"):
        policy.select_action(bad)


# ------------------------------------------------------------------------------ 3D Diffuser Actor
def dda(data_dir, out_dir, *overrides: str):
    return compose_train(["experiment=smoke_dda", f"paths.data_dir={data_dir}", f"output_dir={out_dir}", "progress=false", *overrides])


@pytest.mark.parametrize("preprocess", ["none", "argus"])
def test_dda_loss_falls(synthetic_data_dir, tmp_path, preprocess):
    out = train(dda(synthetic_data_dir, tmp_path, f"preprocess={preprocess}", "steps=60", "save_freq=1000"))
    first, last = np.mean(out["losses"][:10]), np.mean(out["losses"][-10:])
    assert last < 0.75 * first, (preprocess, first, last)


def test_dda_select_action_shapes_and_bad_preprocess(synthetic_data_dir, tmp_path):
    b = build(dda(synthetic_data_dir, tmp_path, "preprocess=none"))
    policy, ds = b["policy"].eval(), b["dataset"]
    item = ds[9]
    batch = {k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor)}
    chunk = policy.predict_action_chunk(batch)
    assert chunk.shape == (1, 8, 4) and set(chunk[..., 3].unique().tolist()) <= {0.0, 1.0}
    noise = torch.randn(1, *policy.noise_shape)  # what study.offline passes (DDPM steps draw their own noise too)
    chunks = [torch.manual_seed(1) and policy.predict_action_chunk(batch, noise=noise) for _ in range(2)]
    assert chunks[0].shape == (1, 8, 4)
    torch.testing.assert_close(chunks[0], chunks[1], rtol=0, atol=0)
    # another sampler for a trained head (eval.py / study offline sampler=DDPM inference_steps=N): recorded in the config
    from runner.closed_loop import override_sampler

    assert override_sampler(policy, "DDPM", 5, "ck.pt") == {"scheduler": "DDPM", "steps": 5, "clip_sample": True}
    assert override_sampler(policy, None, None, "ck.pt")["steps"] == 5  # nothing given: the one in use
    assert (policy.config.inference_scheduler, policy.config.num_inference_steps) == ("DDPM", 5)
    assert type(policy.pos_infer).__name__ == "DDPMScheduler"
    assert torch.isfinite(policy.predict_action_chunk(batch, noise=noise)).all() and len(policy.pos_infer.timesteps) == 5
    with pytest.raises(ValueError, match=r"scheduler must be 'DDPM' or 'DDIM'; got 'euler'"):
        policy.set_sampler("euler", 5)
    with pytest.raises(ValueError, match=r"steps must be in \[1, num_train_timesteps=\d+\]; got 0"):
        policy.set_sampler("DDIM", 0)
    policy.reset()
    acts = [policy.select_action(env_obs(item)) for _ in range(9)]
    assert all(a.shape == (1, 4) and torch.isfinite(a).all() for a in acts)
    with pytest.raises(ValueError, match=r"policy=dda needs preprocess=none or preprocess=argus; got preprocess=kyc"):
        build(dda(synthetic_data_dir, tmp_path, "preprocess=kyc"))
    obs = env_obs(item)
    del obs["observation.depth.cam1"]
    with pytest.raises(ValueError, match=r"missing \['observation.depth.cam1'\]"):
        policy.select_action(obs)


def test_farthest_point_sampling_and_rotary_relativity():
    from policies.dda.modeling_dda import RotaryAttention, farthest_point_sample, sixd_to_yaw, yaw_to_6d

    g = torch.Generator().manual_seed(0)
    pts = torch.rand(2, 200, 3, generator=g)
    mask = torch.ones(2, 200, dtype=torch.bool)
    mask[1, 50:] = False
    idx = farthest_point_sample(pts, mask, 16)
    assert idx.shape == (2, 16) and bool(mask.gather(1, idx).all())
    assert len(set(idx[0].tolist())) == 16
    # FPS spreads out: its min pairwise distance beats a random subset's
    sel = pts[0, idx[0]]
    rnd = pts[0, torch.randperm(200, generator=g)[:16]]
    md = lambda x: torch.pdist(x).min()  # noqa: E731
    assert md(sel) > md(rnd)
    # 3D rotary attention depends on relative positions only: translating everything changes nothing
    att = RotaryAttention(24, 2)
    x, c = torch.randn(1, 5, 24, generator=g), torch.randn(1, 7, 24, generator=g)
    xp, cp = torch.randn(1, 5, 3, generator=g), torch.randn(1, 7, 3, generator=g)
    shift = torch.tensor([0.3, -0.2, 0.5])
    torch.testing.assert_close(att(x, xp, c, cp), att(x, xp + shift, c, cp + shift), atol=1e-5, rtol=1e-4)
    yaw = torch.tensor([-3.0, -1.0, 0.0, 0.5, 3.1])
    torch.testing.assert_close(sixd_to_yaw(yaw_to_6d(yaw)), yaw)


def test_precomputed_views_equal_the_online_render(synthetic_data_dir, tmp_path):
    """precompute_views=true: ARGUS's canonical views rendered once, served in place of the raw streams."""
    from policies.preprocess import PRECOMPUTED_VIEWS

    online = build(smoke(synthetic_data_dir, tmp_path, "preprocess=argus"))
    pre = build(smoke(synthetic_data_dir, tmp_path, "preprocess=argus", "precompute_views=true"))
    ds, ds0 = pre["dataset"], online["dataset"]
    assert PRECOMPUTED_VIEWS in ds.keys and not any(k.startswith(("observation.depth.", "observation.images.cam")) for k in ds.keys)
    for i in (0, 7, len(ds) - 1):
        a, b = ds[i], ds0[i]
        batch = {k: v[None] for k, v in b.items() if k.startswith(("observation.", "camera."))}
        want = online["policy"].preprocess(batch)["views"][0, :, 0]
        got = pre["policy"].preprocess({k: v[None] for k, v in a.items()})["views"][0, :, 0]
        assert got.shape == want.shape and (got - want).abs().max() <= 0.5 / 255 + 1e-6
        torch.testing.assert_close(a["observation.state"], b["observation.state"])
        torch.testing.assert_close(a["action"], b["action"])
    out = train(smoke(synthetic_data_dir, tmp_path / "run", "preprocess=argus", "precompute_views=true", "steps=3"))
    assert len(out["losses"]) == 3


def test_dp_loss_trains_the_layer_end_to_end(synthetic_data_dir, tmp_path):
    """preprocess.features + canonical.learnable: the DP loss's gradient reaches the feature encoder
    and the canonical camera through the renderer; both are saved and reloaded; precompute is skipped."""
    from runner.checkpoint import load_checkpoint
    from runner.closed_loop import load_policy
    from policies.preprocess import PRECOMPUTED_VIEWS

    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=argus", "preprocess.features=4", "canonical.learnable=true",
                    "precompute_views=true"))
    policy, pre = b["policy"], b["preprocess"]
    assert pre.trainable and PRECOMPUTED_VIEWS not in b["dataset"][0]  # renders online
    assert pre.view_specs((32, 32))["canonical"][0] == 3 + 4
    batch = torch.utils.data.default_collate([b["dataset"][i] for i in (0, 5, 21, 40)])
    policy.train()
    loss, _ = policy(batch)
    loss.backward()
    enc, cam = pre.layer.feature_encoder, pre.layer.canonical
    assert all(p.grad is not None for p in enc.parameters()) and float(enc.net[0].weight.grad.abs().sum()) > 0
    assert float(cam.delta.grad.abs().sum()) > 0 and float(cam.log_f.grad.abs().sum()) > 0
    # a few steps move both, and the checkpoint keeps what they learned
    out = train(smoke(synthetic_data_dir, tmp_path / "run", "preprocess=argus", "preprocess.features=4", "canonical.learnable=true",
                      "steps=3", "ema.enabled=false"))
    trained = out["policy"].preprocess.layer
    assert float(trained.canonical.delta.detach().abs().sum()) > 0
    ck = tmp_path / "run" / "checkpoints" / "last.pt"
    state = load_checkpoint(ck)["model"]
    assert any(k.startswith("preprocess.layer.feature_encoder.") for k in state) and "preprocess.layer.canonical.delta" in state
    back, _ = load_policy(ck, use_ema=False)
    torch.testing.assert_close(back.preprocess.layer.canonical.T_world_cam, trained.canonical.T_world_cam)
    torch.testing.assert_close(back.preprocess.layer.feature_encoder.net[0].weight, trained.feature_encoder.net[0].weight)


def test_learnable_camera_stays_within_its_limits():
    from argus import CanonicalCamera

    cam = CanonicalCamera.look_at((0.0, -1.0, 1.0), (0.0, 0.0, 0.0), fov_deg=60.0, image_size=(32, 32), learnable=True,
                                  max_rotation_deg=10.0, max_translation_m=0.05, max_focal_scale=1.2)
    T0, K0 = cam.T_world_cam.detach().clone(), cam.K.detach().clone()
    assert cam.offset() == pytest.approx({"rotation_deg": 0.0, "translation_m": 0.0, "focal_scale_x": 1.0, "focal_scale_y": 1.0},
                                         abs=1e-3)
    with torch.no_grad():
        cam.delta.fill_(100.0)
        cam.log_f.fill_(100.0)
    off = cam.offset()  # the eye moves by the translation component: |(0.05, 0.05, 0.05)|
    assert off["translation_m"] == pytest.approx(0.05 * 3**0.5, rel=1e-4)
    assert off["rotation_deg"] == pytest.approx(10.0 * 3**0.5, rel=1e-3) and off["focal_scale_x"] == pytest.approx(1.2, rel=1e-4)
    assert float((cam.T_world_cam[:3, 3] - T0[:3, 3]).norm()) == pytest.approx(off["translation_m"], rel=1e-4)
    dR = T0[:3, :3].T @ cam.T_world_cam[:3, :3]
    angle = torch.rad2deg(torch.arccos(((dR.trace() - 1) / 2).clamp(-1, 1)))
    assert float(angle) <= 10.0 * 3**0.5 + 1e-3  # each axis-angle component within 10 degrees
    assert float((cam.T_world_cam[:3, 3] - T0[:3, 3]).norm()) <= 0.05 * 3**0.5 + 0.1 * 2  # rotation also moves the eye
    assert float(cam.K[0, 0] / K0[0, 0]) <= 1.2 + 1e-5
    with pytest.raises(ValueError, match="max_focal_scale"):
        CanonicalCamera.look_at((0.0, -1.0, 1.0), (0.0, 0.0, 0.0), fov_deg=60.0, image_size=(32, 32), max_focal_scale=0.5)


def test_viewpoint_augment_warps_each_view_once_per_episode_in_training_only(synthetic_data_dir, tmp_path):
    from policies.dp.configuration_dp import DPConfig

    with pytest.raises(ValueError, match="augment_perspective"):
        DPConfig(augment_perspective=1.0)
    with pytest.raises(ValueError, match="augment_scale"):
        DPConfig(augment_scale=(1.1, 0.9))
    b = build(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "policy.augment_perspective=0.2", "policy.augment_degrees=5", "policy.augment_scale=[0.9,1.1]"))
    policy = b["policy"]
    torch.manual_seed(0)
    frame = torch.rand(3, 1, 1, 3, 24, 24).expand(3, 2, 2, 3, 24, 24)  # the same frame at T=2 steps, N=2 cameras
    out = policy._viewpoint_warp(frame.contiguous())
    assert out.shape == frame.shape
    torch.testing.assert_close(out[:, 0], out[:, 1])  # one homography per (sample, view), shared over time
    assert not torch.allclose(out[:, :, 0], out[:, :, 1])  # the two cameras move independently
    assert not torch.allclose(out[0], out[1])  # and so does each sample
    # the warps only move pixels: a constant image stays constant where the warp lands inside it
    flat = policy._viewpoint_warp(torch.full((2, 1, 1, 3, 24, 24), 0.5))
    assert flat.max() <= 0.5 + 1e-5 and (flat > 0.5 - 1e-5).float().mean() > 0.6
    # training uses it; inference never does
    batch = {k: v[None] for k, v in b["dataset"][5].items() if isinstance(v, torch.Tensor)}
    policy.train()
    loss, _ = policy(batch)
    assert torch.isfinite(loss)
    policy.eval()
    noise = torch.randn(1, *policy.noise_shape)
    torch.testing.assert_close(policy.predict_action_chunk(batch, noise=noise), policy.predict_action_chunk(batch, noise=noise))


def test_coverage_erasing_blanks_a_rectangle_per_view_in_training(synthetic_data_dir, tmp_path):
    from policies.dp.configuration_dp import DPConfig

    with pytest.raises(ValueError, match="augment_erase must be a probability"):
        DPConfig(augment_erase=1.5)
    policy = build(smoke(synthetic_data_dir, tmp_path, "preprocess=none", "policy.augment_erase=1.0"))["policy"]
    torch.manual_seed(0)
    out = policy._viewpoint_warp(torch.full((4, 2, 2, 3, 24, 24), 0.5))
    zero = (out == 0).all(dim=3)  # [B, T, N, H, W]: erased pixels, all channels at the background
    frac = zero.float().mean((-1, -2))
    assert bool(((frac > 0.01) & (frac < 0.2)).all())  # every view loses 2-12% of itself
    torch.testing.assert_close(zero[:, 0].float(), zero[:, 1].float())  # the same rectangle at every observation step
    assert bool((out[~zero.unsqueeze(3).expand_as(out)] == 0.5).all())  # the rest untouched


def test_a_head_config_round_trips_and_the_resume_check_names_the_key():
    """The checkpoint's description of a head is its config.json dict: it round-trips through the policy type; the resume
    check ignores where the head runs (device) and names the field that really differs."""
    from policies.base import config_dict, config_from_dict
    from policies.dp import DPConfig
    from runner.checkpoint import check_policy_config

    a = config_dict(DPConfig(preprocess="none", device="cpu"))
    assert a["type"] == "argus_dp" and config_dict(config_from_dict(a)) == a
    check_policy_config(a, {**a, "device": "cuda"}, "a.pt")
    with pytest.raises(ValueError, match=r"checkpoint a.pt was trained with another config .*policy.horizon: 16 vs 32"):
        check_policy_config(a, config_dict(DPConfig(preprocess="none", device="cpu", horizon=32)), "a.pt")
    with pytest.raises(ValueError, match=r"policy_config must name a registered policy type .*got type='nope'"):
        config_from_dict({**a, "type": "nope"}, "policy_config")
