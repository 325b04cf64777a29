"""The depth-matched control rows: dp_rgbd (plain DP, sensor depth as a 4th channel) and dp3 (DP3's point encoder on
the sensor-depth cloud in the DP head); farthest point sampling, the workspace crop, bad configs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from conftest import compose_train, env_obs

from runner.build import build
from policies.dp.point_encoder import DP3Encoder
from policies.pointcloud import crop_to_box, farthest_point_sample, lift_depth
from policies.preprocess import PointCloudPreprocess, RGBDPreprocess
from runner.train_loop import train

pytestmark = pytest.mark.usefixtures("one_thread")


def smoke(data_dir, out_dir, *overrides: str):
    return compose_train(["experiment=smoke", f"paths.data_dir={data_dir}", f"output_dir={out_dir}", "progress=false", *overrides])


def one_batch(b, i: int = 5) -> dict:
    return {k: v[None] for k, v in b["dataset"][i].items() if isinstance(v, torch.Tensor)}


# ------------------------------------------------------------------------------------------------ dp_rgbd
def test_rgbd_stem_takes_four_channels_with_plain_dps_rgb_filters(synthetic_data_dir, tmp_path):
    """Same seed: every parameter of dp_rgbd equals plain DP's but the stem, whose RGB slice is plain DP's stem and
    whose depth slice is its mean over RGB (stem_init=mean_extra)."""
    torch.manual_seed(0)
    rgbd = build(smoke(synthetic_data_dir, tmp_path / "r", "row=dp_rgbd"))["policy"]
    torch.manual_seed(0)
    dp = build(smoke(synthetic_data_dir, tmp_path / "d", "row=dp_none"))["policy"]
    assert rgbd.config.stem_init == "mean_extra" and isinstance(rgbd.preprocess, RGBDPreprocess)
    encs = rgbd.model.rgb_encoder
    assert len(encs) == 2 and all(e.backbone[0].in_channels == 4 for e in encs)  # one encoder per camera, as plain DP
    sd_r, sd_d = rgbd.state_dict(), dp.state_dict()
    assert set(sd_r) == set(sd_d)
    for k in sd_r:
        if k.endswith("backbone.0.weight"):
            assert sd_r[k].shape[1] == 4 and sd_d[k].shape[1] == 3
            torch.testing.assert_close(sd_r[k][:, :3], sd_d[k], rtol=0, atol=0)
            torch.testing.assert_close(sd_r[k][:, 3:], sd_d[k].mean(1, keepdim=True), rtol=0, atol=0)
        else:
            torch.testing.assert_close(sd_r[k], sd_d[k], rtol=0, atol=0, msg=k)


def test_rgbd_views_are_image_plus_depth_over_the_fixed_range(synthetic_data_dir, tmp_path):
    b = build(smoke(synthetic_data_dir, tmp_path, "row=dp_rgbd"))
    batch = one_batch(b)
    views = b["preprocess"](batch)["views"]
    assert views.shape == (1, 2, 2, 4, 32, 32)  # [B, T, V, 3 + 1, H, W]
    torch.testing.assert_close(views[:, :, 0, :3], batch["observation.images.cam0"])
    d = batch["observation.depth.cam1"].reshape(1, 2, 32, 32)
    assert float(d.min()) > 0
    torch.testing.assert_close(views[:, :, 1, 3], d / 2.0)  # depth_range [0, 2] m
    # closed form on hand-made depths: invalid (0, inf, nan) -> 0; [lo, hi] -> [0, 1], clamped outside
    pre = RGBDPreprocess(["cam0"], depth_range=(0.5, 1.5))
    got = pre.normalize_depth(torch.tensor([0.0, float("inf"), float("nan"), 0.25, 0.5, 1.0, 1.5, 3.0]))
    torch.testing.assert_close(got, torch.tensor([0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 1.0, 1.0]))
    for bad in ([1.0, 0.5], [-0.1, 1.0], [0.0], "far"):
        with pytest.raises(ValueError, match="depth_range must be"):
            RGBDPreprocess(["cam0"], depth_range=bad)


def test_rgbd_depth_reaches_the_encoder_and_is_cropped_with_rgb(synthetic_data_dir, tmp_path):
    b = build(smoke(synthetic_data_dir, tmp_path, "row=dp_rgbd"))
    policy = b["policy"].train()
    batch = one_batch(b)
    # depth = 2 x red: its channel (over [0, 2] m) equals the red channel wherever the crop window falls
    for c in ("cam0", "cam1"):
        red = batch[f"observation.images.{c}"][:, :, 0]
        batch[f"observation.depth.{c}"] = (2.0 * red).requires_grad_(True)
    seen = []
    hooks = [e.backbone.register_forward_pre_hook(lambda m, a: seen.append(a[0].detach())) for e in policy.model.rgb_encoder]
    loss, _ = policy(batch)
    for h in hooks:
        h.remove()
    assert len(seen) == 2 and all(x.shape[1:] == (4, 28, 28) for x in seen)  # the 0.9 random crop of 32 px views
    for x in seen:
        torch.testing.assert_close(x[:, 3], x[:, 0])  # one window for RGB and depth
    loss.backward()
    for c in ("cam0", "cam1"):
        g = batch[f"observation.depth.{c}"].grad
        assert g is not None and torch.isfinite(g).all() and float(g.abs().sum()) > 0


# ------------------------------------------------------------------------------------------------ geometry
def _fps_reference(points: np.ndarray, valid: np.ndarray, m: int) -> list[int]:
    """Greedy farthest point sampling, one point at a time in Python (the definition, O(m N))."""
    cand = [i for i in range(len(points)) if valid[i]]
    if not cand:
        return [0] * m
    chosen = [cand[0]]
    while len(chosen) < m:
        best, best_d = None, -1.0
        for i in cand:  # the lowest index wins ties, as in the batched version
            d = min(float(((points[i] - points[j]) ** 2).sum()) for j in chosen)
            if d > best_d:
                best, best_d = i, d
        chosen.append(best)
    return chosen


def _max_min_distance(points: np.ndarray, valid: np.ndarray, idx) -> float:
    """Covering radius: the largest distance from a valid point to the nearest selected one."""
    sel = points[list(idx)]
    d = np.sqrt(((points[valid][:, None] - sel[None]) ** 2).sum(-1)).min(1)
    return float(d.max())


def test_farthest_point_sampling_matches_the_brute_force_greedy():
    g = torch.Generator().manual_seed(0)
    pts = torch.rand(3, 40, 3, generator=g)
    valid = torch.rand(3, 40, generator=g) < 0.7
    valid[0] = True
    idx = farthest_point_sample(pts, valid, 8)
    assert idx.shape == (3, 8) and idx.dtype == torch.long
    for b in range(3):
        p, v = pts[b].double().numpy(), valid[b].numpy()
        ref = _fps_reference(p, v, 8)
        assert idx[b].tolist() == ref, b
        assert _max_min_distance(p, v, idx[b].tolist()) == pytest.approx(_max_min_distance(p, v, ref), abs=1e-12)
    # closed form: the corners of a unit square and its centre; starting at the centre, FPS takes the 4 corners
    sq = torch.tensor([[[0.5, 0.5, 0.0], [0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]])
    assert sorted(farthest_point_sample(sq, torch.ones(1, 5, dtype=torch.bool), 5)[0, 1:].tolist()) == [1, 2, 3, 4]


def test_farthest_point_sampling_never_takes_a_padded_point_unless_none_is_valid():
    g = torch.Generator().manual_seed(1)
    pts = torch.rand(4, 30, 3, generator=g)
    valid = torch.rand(4, 30, generator=g) < 0.5
    valid[1] = False
    valid[1, [7, 21]] = True  # fewer valid points than asked for: they repeat
    valid[2] = False  # an empty cloud
    pts[~valid] = float("nan")  # padding may hold anything
    pts[3, ~valid[3]] = float("inf")
    idx = farthest_point_sample(pts, valid, 12)
    taken = valid.gather(1, idx)
    assert taken[[0, 1, 3]].all()
    assert set(idx[1].tolist()) == {7, 21}
    assert idx[2].tolist() == [0] * 12 and not taken[2].any()
    for b in (0, 3):  # as many distinct points as there are valid ones (up to m)
        assert len(set(idx[b].tolist())) == min(12, int(valid[b].sum()))
    with pytest.raises(ValueError, match="m must be >= 1"):
        farthest_point_sample(pts, valid, 0)
    with pytest.raises(ValueError, match="mask must be bool"):
        farthest_point_sample(pts, valid.float(), 4)


def test_workspace_crop_keeps_exactly_the_points_inside():
    g = torch.arange(-2, 3, dtype=torch.float32) / 2  # -1, -0.5, 0, 0.5, 1 on each axis: points on the faces too
    pts = torch.cartesian_prod(g, g, g)[None]  # [1, 125, 3]
    box = torch.tensor([[-0.5, -1.0, 0.0], [0.5, 0.5, 1.0]])
    valid = torch.ones(1, 125, dtype=torch.bool)
    valid[0, 0] = False
    keep = crop_to_box(pts, valid, box)
    want = [bool(valid[0, i]) and all(box[0, a] <= pts[0, i, a] <= box[1, a] for a in range(3)) for i in range(125)]
    assert keep[0].tolist() == want and sum(want) == 3 * 4 * 3


def test_the_cloud_is_the_table_in_the_robot_base_frame_cropped_and_sampled(synthetic_data_dir, tmp_path):
    """The synthetic scene is the plane z = 0 (world = robot base frame): lifted through the calibration, every
    valid point has z = 0; the cloud keeps only points inside the box; an empty box gives an all-False mask."""
    b = build(smoke(synthetic_data_dir, tmp_path, "row=dp3", "++dataset.workspace=[[-0.3,-0.3,-0.01],[0.3,0.3,0.01]]"))
    pre = b["preprocess"]
    assert isinstance(pre, PointCloudPreprocess) and pre.num_points == 512 and pre.workspace is not None
    batch = one_batch(b)
    out = pre(batch)
    pts, mask = out["points"], out["mask"]
    assert pts.shape == (1, 2, 512, 3) and mask.shape == (1, 2, 512) and mask.all()
    assert float(pts[..., 2].abs().max()) < 1e-4
    assert bool((pts[..., :2].abs() <= 0.3 + 1e-6).all())
    depth = torch.stack([batch[f"observation.depth.{c}"][:, -1] for c in ("cam0", "cam1")], 1)
    K = torch.stack([batch[f"camera.{c}.K"][:, -1].reshape(1, 3, 3) for c in ("cam0", "cam1")], 1)
    T = torch.stack([batch[f"camera.{c}.T_world_cam"][:, -1].reshape(1, 4, 4) for c in ("cam0", "cam1")], 1)
    allpts, valid = lift_depth(depth, K, T, 1)
    inside = crop_to_box(allpts, valid, pre.workspace)
    assert 512 < int(inside.sum()) < int(valid.sum())  # the box cuts the table, and leaves more than 512 points
    far = PointCloudPreprocess(["cam0", "cam1"], num_points=16, workspace=[[5, 5, 5], [6, 6, 6]])
    p, m = far.cloud(depth, K, T)
    assert not m.any() and float(p.abs().max()) == 0.0


# ------------------------------------------------------------------------------------------------ DP3 encoder
def test_dp3_encoder_shape_gradient_and_pooling():
    torch.manual_seed(0)
    box = torch.tensor([[-1.0, -1.0, 0.0], [1.0, 1.0, 0.5]])
    enc = DP3Encoder(box=box)
    assert sum(p.numel() for p in enc.parameters()) == (3 * 64 + 64 + 128 + 64 * 128 + 128 + 256 + 128 * 256 + 256 + 512
                                                         + 256 * 64 + 64 + 128)
    pts = torch.rand(2, 3, 50, 3, requires_grad=True)  # [B, T, N, 3]
    mask = torch.rand(2, 3, 50) < 0.8
    mask[1, 2] = False  # an empty cloud
    f = enc(pts, mask)
    assert f.shape == (2, 3, 64) and torch.isfinite(f).all()
    f.square().sum().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() and float(p.grad.abs().sum()) > 0 for p in enc.parameters())
    assert torch.isfinite(pts.grad).all() and float(pts.grad[~mask].abs().sum()) == 0.0  # padded slots get no gradient
    with torch.no_grad():
        # padding content and repeated points do not change the feature (max-pool over the valid points)
        other = pts.detach().clone()
        other[~mask] = float("nan")
        torch.testing.assert_close(enc(other, mask), f.detach())
        perm = torch.randperm(50)
        rep = torch.cat([pts.detach(), pts.detach()[..., perm, :]], -2)
        torch.testing.assert_close(enc(rep, torch.cat([mask, mask[..., perm]], -1)), f.detach())
    with pytest.raises(ValueError, match="points must be"):
        enc(pts[..., :2], mask)


# ------------------------------------------------------------------------------------------------ both heads
@pytest.mark.parametrize("row", ["dp_rgbd", "dp3"])
def test_one_training_step_and_select_action(synthetic_data_dir, tmp_path, row):
    out = train(smoke(synthetic_data_dir, tmp_path / "run", f"row={row}", "steps=2", "save_freq=1000"))
    assert len(out["losses"]) == 2 and np.isfinite(out["losses"]).all()
    b = build(smoke(synthetic_data_dir, tmp_path / "b", f"row={row}"))
    policy, cfg = b["policy"].eval(), b["policy_config"]
    item = b["dataset"][5]
    assert policy.predict_action_chunk({k: v[None] for k, v in item.items() if isinstance(v, torch.Tensor)}).shape == (
        1, cfg.n_action_steps, 4)
    policy.reset()
    acts = [policy.select_action(env_obs(item)) for _ in range(cfg.n_action_steps + 1)]  # crosses a chunk boundary
    assert all(a.shape == (1, 4) and torch.isfinite(a).all() for a in acts)


def test_dp3_on_an_empty_cloud_has_a_finite_loss_and_gradients(synthetic_data_dir, tmp_path):
    b = build(smoke(synthetic_data_dir, tmp_path, "row=dp3", "++dataset.workspace=[[5,5,5],[6,6,6]]"))
    policy = b["policy"].train()
    batch = one_batch(b)
    assert not policy.preprocess(batch)["mask"].any()
    loss, _ = policy(batch)
    loss.backward()
    assert torch.isfinite(loss) and all(torch.isfinite(p.grad).all() for p in policy.parameters() if p.grad is not None)


def test_dp3_precomputed_clouds_equal_the_online_ones(synthetic_data_dir, tmp_path):
    online = build(smoke(synthetic_data_dir, tmp_path / "o", "row=dp3"))
    pre = build(smoke(synthetic_data_dir, tmp_path / "p", "row=dp3", "precompute_views=true"))
    assert not any(k.startswith(("observation.images.", "observation.depth.")) for k in pre["dataset"][0])
    for i in (0, 7, 19):
        a, c = online["preprocess"](one_batch(online, i)), pre["preprocess"](one_batch(pre, i))
        torch.testing.assert_close(c["points"], a["points"], rtol=0, atol=0)
        assert torch.equal(c["mask"], a["mask"])
    out = train(smoke(synthetic_data_dir, tmp_path / "run", "row=dp3", "precompute_views=true", "steps=2", "save_freq=1000"))
    assert np.isfinite(out["losses"]).all()


def test_bad_control_configs_name_the_key(synthetic_data_dir, tmp_path):
    for override, key in (("preprocess.num_points=0", "num_points"), ("preprocess.depth_stride=0", "depth_stride"),
                          ("++dataset.workspace=[[0,0,0],[1,1]]", "workspace"), ("++dataset.workspace=[[1,0,0],[0,1,1]]", "workspace")):
        with pytest.raises(ValueError, match=key):
            build(smoke(synthetic_data_dir, tmp_path / key, "row=dp3", override))
    with pytest.raises(ValueError, match=r"policy.augment_\*"):
        build(smoke(synthetic_data_dir, tmp_path / "aug", "row=dp3", "policy.augment_degrees=5"))
    with pytest.raises(ValueError, match="depth_range"):
        build(smoke(synthetic_data_dir, tmp_path / "dr", "row=dp_rgbd", "preprocess.depth_range=[1.0,0.5]"))
    with pytest.raises(ValueError, match="stem_init must be"):
        build(smoke(synthetic_data_dir, tmp_path / "st", "row=dp_rgbd", "policy.stem_init=mean"))
