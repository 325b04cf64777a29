"""The VGGT trainer: the official losses on closed-form cases, exact view resampling, a falling loss on the
tiny reference config, exact resume, the export that VGGTReconstruction loads, and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from argus.geometry import look_at
from training.vggt.data import MultiViewFrames, resample_views
from training.vggt.losses import (
    VGGTLoss, camera_loss, gradient_loss_multi_scale, normalize_ground_truth, regression_loss,
)
from argus.models.vggt.pose_encoding import extri_intri_to_pose_encoding

TINY = Path(__file__).resolve().parents[1] / "data" / "vggt" / "tiny" / "config.json"
pytestmark = pytest.mark.usefixtures("one_thread")


def _two_cameras():
    T0 = look_at(torch.tensor([0.0, -1.0, 1.0]), torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]))
    T1 = look_at(torch.tensor([1.0, -0.5, 1.0]), torch.zeros(3), torch.tensor([0.0, 0.0, 1.0]))
    return torch.stack([T0, T1])  # T_world_cam


def test_ground_truth_in_the_first_camera_frame_and_unit_mean_distance():
    Twc = _two_cameras()[None]  # [1, 2, 4, 4]
    Tcw = torch.linalg.inv(Twc)
    K = torch.tensor([[8.0, 0, 4], [0, 8.0, 4], [0, 0, 1]]).expand(1, 2, 3, 3)
    depth = torch.full((1, 2, 8, 8), 1.5)
    valid = torch.ones(1, 2, 8, 8, dtype=torch.bool)
    extr, d, pts, scale = normalize_ground_truth(Tcw, depth, K, valid)
    torch.testing.assert_close(extr[0, 0], torch.eye(4)[:3])  # the first camera is the origin
    assert float(pts.norm(dim=-1).mean()) == pytest.approx(1.0, rel=1e-3)  # mean distance 1 after scaling
    torch.testing.assert_close(d, depth / scale)
    # camera 1's centre, in camera 0's frame and scaled, is the true relative position / scale
    c1 = -(extr[0, 1, :3, :3].T @ extr[0, 1, :3, 3])
    want = (Tcw[0, 0] @ Twc[0, 1])[:3, 3] / scale[0]
    torch.testing.assert_close(c1, want, atol=1e-5, rtol=1e-5)
    # pixel (4, 4) of camera 0 (VGGT's integer centres) lies on its optical axis at depth 1.5
    torch.testing.assert_close(pts[0, 0, 4, 4], torch.tensor([0.0, 0.0, 1.5]) / scale[0], atol=1e-5, rtol=1e-5)


def test_camera_loss_is_zero_at_the_truth_and_weights_iterations():
    extr = torch.linalg.inv(_two_cameras())[None, :, :3]
    K = torch.tensor([[8.0, 0, 4], [0, 8.0, 4], [0, 0, 1]]).expand(1, 2, 3, 3)
    gt = extri_intri_to_pose_encoding(extr, K, (8, 8))
    ok = torch.ones(1, dtype=torch.bool)
    assert float(camera_loss([gt, gt, gt, gt], extr, K, (8, 8), ok)["loss_camera"]) == pytest.approx(0.0, abs=1e-6)
    off = gt.clone()
    off[..., 7:] += 0.1  # only the field of view is wrong, by 0.1 rad
    # only the last iteration wrong: weight 0.6^0 / 4 iterations x FoV weight 0.5 x 0.1
    out = camera_loss([gt, gt, gt, off], extr, K, (8, 8), ok)
    assert float(out["loss_camera"]) == pytest.approx(0.5 * 0.1 / 4, rel=1e-4)
    out = camera_loss([off, gt, gt, gt], extr, K, (8, 8), ok)  # the first: weight 0.6^3
    assert float(out["loss_camera"]) == pytest.approx(0.6**3 * 0.5 * 0.1 / 4, rel=1e-4)
    assert float(camera_loss([off] * 4, extr, K, (8, 8), ~ok)["loss_camera"]) == 0.0  # no valid sample


def test_depth_terms_closed_form():
    gt = torch.rand(2, 3, 16, 16, 1) + 0.5
    valid = torch.ones(2, 3, 16, 16, dtype=torch.bool)
    one = torch.ones(2, 3, 16, 16)
    conf, reg = regression_loss(gt + 0.1, gt, valid, one, valid_range=0)
    assert float(conf) == pytest.approx(0.1, rel=1e-4) and float(reg) == pytest.approx(0.1, rel=1e-4)
    conf, _ = regression_loss(gt, gt, valid, one * math.e, valid_range=0)  # -0.2 log e
    assert float(conf) == pytest.approx(-0.2, rel=1e-4)
    few = torch.zeros_like(valid)
    few[0, 0, 0, :50] = True  # fewer than 100 valid pixels: no loss
    assert float(regression_loss(gt + 1.0, gt, few, one)[0]) == 0.0
    # the gradient term sees only the residual's variation: a constant shift costs nothing, noise does
    assert float(gradient_loss_multi_scale(gt + 0.3, gt, valid)) == pytest.approx(0.0, abs=1e-6)
    assert float(gradient_loss_multi_scale(gt + 0.1 * torch.randn_like(gt), gt, valid)) > 0.01
    # the 0.98 quantile cut drops an outlier that would dominate the mean
    bad = gt + 0.1 * torch.rand_like(gt)  # residuals in [0, 0.1] (distinct: the cut is at a quantile value)
    bad[0, 1, 0, :10] += 1000.0  # 10 outliers among the 1536 valid pixels
    conf_cut, _ = regression_loss(bad, gt, valid, one)
    conf_all, _ = regression_loss(bad, gt, valid, one, valid_range=0)
    assert float(conf_cut) < 0.2 < 5 < float(conf_all)


def test_depth_loss_in_the_points_unit_weighs_samples_alike():
    """depth_loss_unit="points" on a baseline-unit model is the points-unit loss of the same prediction brought to that
    unit (x b / s_points per sample): one sample's cameras 4x closer, the same scene, costs what it costs far apart."""
    Tcw = torch.linalg.inv(_two_cameras())[None].repeat(2, 1, 1, 1)
    near = torch.linalg.inv(Tcw[1].clone())  # sample 1: the same cameras ...
    near[1, :3, 3] = near[0, :3, 3] + 0.25 * (near[1, :3, 3] - near[0, :3, 3])  # ... with camera 1 four times closer
    Tcw[1] = torch.linalg.inv(near)
    K = torch.tensor([[8.0, 0, 4], [0, 8.0, 4], [0, 0, 1]]).expand(2, 2, 3, 3)
    depth = 1.2 + 0.3 * torch.rand(2, 2, 12, 12, generator=torch.Generator().manual_seed(0))
    valid = torch.ones(2, 2, 12, 12, dtype=torch.bool)
    batch = {"images": torch.zeros(2, 2, 3, 12, 12), "T_cam_world": Tcw, "K": K, "depth": depth, "valid": valid}
    b = normalize_ground_truth(Tcw, depth, K, valid, scale_by="baseline")[3]
    s_pts = normalize_ground_truth(Tcw, depth, K, valid, scale_by="points")[3]
    assert float(b[0] / b[1]) == pytest.approx(4.0, rel=1e-4)
    noise = 1.0 + 0.05 * torch.randn(2, 2, 12, 12, 1, generator=torch.Generator().manual_seed(1))
    pred = depth[..., None] / b[:, None, None, None, None] * noise  # a baseline-unit model 5% off, alike in both
    conf = torch.ones(2, 2, 12, 12)
    kw = {"camera_weight": 0.0, "valid_range": 0.0, "min_valid_pixels": 10}
    got = VGGTLoss(scale_by="baseline", depth_loss_unit="points", **kw)({"depth": pred, "depth_conf": conf}, batch)[1]
    pts_pred = pred * (b / s_pts)[:, None, None, None, None]
    want = VGGTLoss(scale_by="points", **kw)({"depth": pts_pred, "depth_conf": conf}, batch)[1]
    assert got["loss"] == pytest.approx(want["loss"], rel=1e-5)
    given = VGGTLoss(scale_by="baseline", **kw)({"depth": pred, "depth_conf": conf}, batch)[1]
    assert given["loss_reg_depth"] > 1.5 * got["loss_reg_depth"]  # in baseline units the close pair dominates
    with pytest.raises(ValueError, match="depth_loss_unit must be 'given' or 'points'; got 'metres'"):
        VGGTLoss(depth_loss_unit="metres")


def test_resampled_views_keep_the_geometry():
    """A pixel's depth unprojected with the new intrinsics is the same 3D point as in the original view."""
    H, W = 32, 40
    K = torch.tensor([[30.0, 0, 20], [0, 30.0, 16], [0, 0, 1]]).expand(2, 3, 3)
    yy, xx = torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
    plane = lambda u, v, k: 2.0 / (1 + 0.3 * (u - k[0, 2]) / k[0, 0])  # noqa: E731 - a tilted plane's z-depth
    depth = torch.stack([plane(xx, yy, K[0])] * 2)
    img = torch.rand(2, 3, H, W)
    out_img, out_d, K2 = resample_views(img, depth, K, (28, 28), zoom=torch.tensor([1.0, 1.2]), shift=torch.tensor([[0.0, 0.0], [0.5, -1.0]]))
    assert out_img.shape == (2, 3, 28, 28) and out_d.shape == (2, 28, 28)
    v, u = torch.meshgrid(torch.arange(28) + 0.5, torch.arange(28) + 0.5, indexing="ij")
    for s in range(2):
        x = (u - K2[s, 0, 2]) / K2[s, 0, 0]  # normalised image coordinate: the ray's x / z
        want = 2.0 / (1 + 0.3 * x)
        inner = slice(2, -2)  # nearest-neighbour depth: compare away from the border
        torch.testing.assert_close(out_d[s, inner, inner], want[inner, inner], atol=0.05, rtol=0.03)


def _cfg(root: Path, out: Path, **kw) -> dict:
    cfg = {"output_dir": str(out), "seed": 0, "device": "cpu", "steps": 12, "batch_size": 4, "log_freq": 100, "save_freq": 4,
           "resume": False, "evaluate": True, "export": True,
           "model": {"config": str(TINY), "weights": None, "freeze": []},
           "data": {"roots": [str(root)], "image_size": [28, 28], "min_views": 2, "max_views": 2, "frame_stride": 5,
                    "holdout_every": 3, "augment": False, "max_zoom": 1.25, "color_jitter": 0.5},
           "loss": {"camera_weight": 5.0, "depth_weight": 1.0}, "ema": {"enabled": False, "decay": 0.99},
           "optim": {"lr": 1e-3, "lr_floor": 1e-6, "weight_decay": 0.0, "warmup_fraction": 0.1, "grad_clip": 1.0}}
    for k, v in kw.items():
        d = cfg
        *path, last = k.split(".")
        for p in path:
            d = d[p]
        d[last] = v
    return cfg


def test_finetune_loss_falls_resumes_exactly_and_exports(synthetic_data_dir, tmp_path):
    from training.vggt.train import finetune
    from argus.reconstruction import VGGTReconstruction

    root = synthetic_data_dir / "synthetic_fixed"
    ema = {"ema.enabled": True, "ema.decay": 0.9}  # training.engine.EMA: its state resumes too; the export is the average
    full = finetune(_cfg(root, tmp_path / "full", **ema))
    L = full["losses"]
    assert len(L) == 12 and sum(L[-3:]) / 3 < 0.8 * sum(L[:3]) / 3, L
    ev = json.loads((tmp_path / "full" / "eval.json").read_text())
    assert ev["samples"] > 0 and 0 <= ev["depth_delta1"] <= 1 and ev["depth_abs_rel"] > 0
    # killed after step 6, resumed: the same curve
    finetune(_cfg(root, tmp_path / "cut", stop_after=6, **ema))
    res = finetune(_cfg(root, tmp_path / "cut", resume=True, **ema))
    steps = [json.loads(ln)["loss"] for ln in (tmp_path / "cut" / "metrics.jsonl").read_text().splitlines()]
    assert steps == pytest.approx(L, rel=1e-5, abs=1e-6) and res["steps"] == 12
    ck = torch.load(tmp_path / "cut" / "checkpoints" / "last.pt", weights_only=False)
    assert ck["ema"]["optimization_step"] == 12 and {"torch", "numpy", "python"} <= set(ck["rng"])
    for (k, a), b in zip(full["model"].state_dict().items(), res["model"].state_dict().values()):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=k)  # the resumed run's average is the full run's
    final = res["model"].state_dict()  # the averages, not the trained weights the checkpoint holds
    assert any(not torch.equal(ck["model"][k], v) for k, v in final.items())
    trained = [p for p in res["model"].parameters() if p.requires_grad]
    assert all(torch.equal(p.detach(), s) for p, s in zip(trained, ck["ema"]["shadow_params"]))
    # the export loads strictly into the reconstruction backend and reproduces the trained model
    rec = VGGTReconstruction(tmp_path / "full" / "export")
    assert rec.image_width == 28
    x = torch.rand(1, 2, 3, 28, 28)
    K = torch.tensor([[25.0, 0, 14], [0, 25.0, 14], [0, 0, 1]]).expand(1, 2, 3, 3)
    got = rec(x, K, torch.eye(4).expand(1, 2, 4, 4), None)
    want = full["model"].eval()(x, heads=("camera", "depth"), frames_chunk_size=None)
    torch.testing.assert_close(got.depth, want["depth"][..., 0], rtol=1e-4, atol=1e-5)


def test_finetune_bad_input(synthetic_data_dir, tmp_path):
    from training.vggt.train import finetune, freeze_modules, build_model
    from argus_bench.raycast import make_synthetic_dataset

    root = synthetic_data_dir / "synthetic_fixed"
    nodepth = tmp_path / "nodepth"
    make_synthetic_dataset(nodepth, episodes=1, steps=4, image_size=(32, 32), depth=False, repo_id="argus/nodepth")
    with pytest.raises(ValueError, match=r"lacks \['observation.depth.cam0'"):
        finetune(_cfg(nodepth, tmp_path / "a"))
    with pytest.raises(ValueError, match=r"lacks .*camera.cam0.K"):
        finetune(_cfg(synthetic_data_dir / "nocalib", tmp_path / "b"))
    with pytest.raises(ValueError, match="2 <= min_views"):
        MultiViewFrames([root], min_views=1)
    with pytest.raises(ValueError, match="multiples of 14"):
        MultiViewFrames([root], image_size=(30, 30))
    with pytest.raises(ValueError, match="matches no module"):
        freeze_modules(build_model(TINY), ["*agregator*"])
    assert freeze_modules(build_model(TINY), ["*aggregator*"]) == ["aggregator"]
    # a checkpoint of another architecture is refused, naming what differs
    finetune(_cfg(root, tmp_path / "c", steps=2, evaluate=False, export=False))
    other = json.loads(TINY.read_text()) | {"mlp_ratio": 2.0}
    (tmp_path / "other.json").write_text(json.dumps(other))
    with pytest.raises(ValueError, match="another configuration"):
        finetune(_cfg(root, tmp_path / "c", steps=4, resume=True, batch_size=2))
    with pytest.raises(ValueError, match=r"another VGGT config \(differs in \[.mlp_ratio."):
        finetune(_cfg(root, tmp_path / "c", steps=2, resume=True, evaluate=False, export=False, **{"model.config": str(tmp_path / "other.json")}))


def test_calibration_conditioned_training_learns_depth_in_baseline_units(synthetic_data_dir, tmp_path):
    """model.calibration_adapter=true: the trainer gives the model its cameras (baseline units) and the loss the
    ground truth in the same units; the loss falls, the export records it, and the backend reloads it strictly.
    model.freeze_base trains the adapter alone."""
    from argus.reconstruction import VGGTReconstruction
    from training.vggt.train import build_model, calibration_kwargs, finetune

    root = synthetic_data_dir / "synthetic_fixed"
    res = finetune(_cfg(root, tmp_path / "calib", **{"model.calibration_adapter": True}))
    L = res["losses"]
    assert len(L) == 12 and sum(L[-3:]) / 3 < 0.8 * sum(L[:3]) / 3, L
    assert json.loads((tmp_path / "calib" / "export" / "argus_vggt.json").read_text())["calibration_conditioned"] is True
    assert VGGTReconstruction(tmp_path / "calib" / "export").calibrated
    # the calibration the trainer gives: T_cam_first with the largest baseline 1
    b = {"T_cam_world": torch.linalg.inv(_two_cameras())[None], "K": torch.eye(3).expand(1, 2, 3, 3),
         "depth": torch.ones(1, 2, 4, 4), "valid": torch.ones(1, 2, 4, 4, dtype=torch.bool)}
    kw = calibration_kwargs(res["model"], b)
    c1 = -(kw["extrinsics"][0, 1, :3, :3].T @ kw["extrinsics"][0, 1, :3, 3])
    assert float(c1.norm()) == pytest.approx(1.0, rel=1e-5) and calibration_kwargs(build_model(TINY), b) == {}
    # the base frozen: only the adapter moves
    base = finetune(_cfg(root, tmp_path / "base", steps=2, evaluate=False, export=False,
                         **{"model.calibration_adapter": True, "model.freeze_base": True}))
    trainable = {n for n, p in base["model"].named_parameters() if p.requires_grad}
    assert trainable and all(n.startswith("aggregator.calibration.") for n in trainable)
    with pytest.raises(ValueError, match="freeze_base needs a calibration adapter"):
        finetune(_cfg(root, tmp_path / "plain", steps=2, **{"model.freeze_base": True}))
