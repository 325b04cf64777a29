"""dp_argus_robust: the faults as training augmentation, in training mode only; eval is dp_argus's exactly."""

from __future__ import annotations

import pytest
import torch
from conftest import compose_train

from runner.build import build
from policies.preprocess import PRECOMPUTED_VIEWS, ArgusPreprocess
from policies.robust import FaultAugment, RobustArgusPreprocess

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def robust(synthetic_data_dir, tmp_path_factory):
    cfg = compose_train(["experiment=smoke", "row=dp_argus_robust", f"paths.data_dir={synthetic_data_dir}",
                         f"output_dir={tmp_path_factory.mktemp('robust')}", "progress=false"])
    b = build(cfg)
    item = b["dataset"][5]
    batch = {k: v[None].expand(3, *v.shape).clone() for k, v in item.items() if isinstance(v, torch.Tensor)}
    return cfg, b["policy"], batch


def test_augmentation_is_active_in_training_only_and_eval_is_plain_argus(robust):
    cfg, policy, batch = robust
    pre = policy.preprocess
    assert isinstance(pre, RobustArgusPreprocess) and cfg.precompute_views is False and pre.augment.active
    pre.eval()
    plain = ArgusPreprocess.forward(pre, batch)["views"]
    torch.testing.assert_close(pre(batch)["views"], plain, rtol=0, atol=0)  # eval: dp_argus's view, exactly
    pre.train()
    torch.manual_seed(0)
    a = pre(batch)["views"]
    b = pre(batch)["views"]
    assert a.shape == plain.shape and bool(torch.isfinite(a).all())
    assert not torch.equal(a, plain) and not torch.equal(a, b)  # a fresh draw every step
    # with every probability 0 it is ArgusPreprocess in training too
    off = FaultAugment()
    pre.augment, keep = off, pre.augment
    try:
        torch.testing.assert_close(pre(batch)["views"], plain, rtol=0, atol=0)
    finally:
        pre.augment = keep
    # a training step of the policy: finite loss; precomputed views cannot be augmented
    policy.train()
    loss, _ = policy(batch)
    assert torch.isfinite(loss)
    with pytest.raises(ValueError, match="precompute_views must be false"):
        pre({**batch, PRECOMPUTED_VIEWS: torch.zeros(3, 1, 3, 8, 8)})
    policy.eval()


def test_augmentation_sizes_match_the_fault_functions(robust):
    _, policy, batch = robust
    cams = policy.preprocess.cameras
    aug = FaultAugment(p_extrinsic=1.0, extrinsic=[{"translation_cm": 2.0, "rotation_deg": 3.0}],
                       p_depth=1.0, depth=[{"noise": 4, "holes": 0.05}])
    torch.manual_seed(1)
    out = aug(batch, cams)
    for c in cams:
        T0 = batch[f"camera.{c}.T_world_cam"].reshape(*batch[f"camera.{c}.T_world_cam"].shape[:2], 4, 4).double()
        T1 = out[f"camera.{c}.T_world_cam"].reshape(T0.shape).double()
        rel = T1[..., :3, :3] @ T0[..., :3, :3].transpose(-1, -2)
        angle = torch.rad2deg(torch.arccos(((rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)))
        torch.testing.assert_close(angle, torch.full_like(angle, 3.0), atol=2e-3, rtol=0)  # float32 poses
        move = (T1[..., :3, 3] - T0[..., :3, 3]).norm(dim=-1)
        torch.testing.assert_close(move, torch.full_like(move, 0.02), atol=1e-6, rtol=0)
        assert not torch.allclose(T1[0], T1[1])  # each sample its own bump
        d0, d1 = batch[f"observation.depth.{c}"], out[f"observation.depth.{c}"]
        assert d1.shape == d0.shape and bool(torch.isfinite(d1).all())
        kept = d1 > 0
        assert float((d1 == 0).float().mean()) >= 0.05  # at least the holes
        mm = d1[kept] * 1000
        assert float((mm - mm.round()).abs().max()) < 2e-3  # 1 mm quantisation (float32)
        err = (d1[kept] - d0[kept]) / aug.sensor_model.rms(d0[kept])  # in units of the datasheet's curve
        assert float(err.std()) == pytest.approx(4.0, rel=0.05) and float(err.abs().max()) < 4 * 6
    assert torch.equal(out[f"camera.{cams[0]}.K"], batch[f"camera.{cams[0]}.K"])  # K untouched
    for bad, msg in (({"p_depth": 1.5}, "p_depth must be a probability"), ({"p_extrinsic": 0.5}, "extrinsic must list"),
                     ({"depth": [{"noise": 1}]}, r"depth\[0\] must map exactly")):
        with pytest.raises(ValueError, match=msg):
            FaultAugment(**bad)
    with pytest.raises(ValueError, match="preprocess.augment has unknown keys"):
        RobustArgusPreprocess(policy.preprocess.layer, cams, augment={"p_fog": 1.0})
