"""The calibration-conditioned VGGT: a zero-initialised adapter (the plain model's outputs at init), the
known poses fixing the scale in the backend, export and strict reload, and bad input."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import torch

from argus.geometry import invert_rigid
from argus.models.vggt import VGGT, ConfigKeyError, VGGTConfig, preprocess_images
from argus.reconstruction.vggt import VGGTReconstruction

TINY = Path(__file__).resolve().parents[1] / "data" / "vggt" / "tiny"
pytestmark = [pytest.mark.usefixtures("one_thread")]


@pytest.fixture(scope="module")
def configs() -> tuple[VGGTConfig, VGGTConfig]:
    plain = VGGTConfig.from_json(TINY / "config.json")
    return plain, dataclasses.replace(plain, calibration_adapter=True)


@pytest.fixture(scope="module")
def views():
    from argus.synthetic import TabletopScene, intrinsics_from_fov, orbit_camera

    H, W = 60, 80
    K = intrinsics_from_fov(55.0, (H, W)).expand(1, 2, 3, 3).contiguous()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1)])[None]
    rgb, _ = TabletopScene().render(K[0], T[0], (H, W))
    return rgb[None].clamp(0, 1), K, T


def _calibration(T: torch.Tensor, K: torch.Tensor, image_hw: tuple[int, int]):
    """The known cameras in VGGT's convention for preprocessed images: T_cam_first [B, S, 3, 4] and K."""
    from argus.models.vggt import argus_to_vggt_intrinsics

    T_first = invert_rigid(T[:, :1]) @ T
    return invert_rigid(T_first)[..., :3, :4], argus_to_vggt_intrinsics(K)


def test_adapter_at_initialisation_gives_the_plain_models_outputs(configs, views):
    plain_cfg, calib_cfg = configs
    plain = VGGT.from_pretrained(TINY / "weights.safetensors", plain_cfg)
    calib = VGGT.from_pretrained(TINY / "weights.safetensors", calib_cfg)  # a plain checkpoint: the adapter starts at zero
    assert calib.load_report.initialised and all(k.startswith("aggregator.calibration.") for k in calib.load_report.initialised)
    rgb, K, T = views
    pre = preprocess_images(rgb, K, target_size=56)
    extr, Kv = _calibration(T, pre.intrinsics, pre.images.shape[-2:])
    with torch.no_grad():
        a = plain(pre.images)
        b = calib(pre.images, extrinsics=extr, intrinsics=Kv)
    for key in ("depth", "depth_conf", "world_points", "pose_enc"):
        torch.testing.assert_close(b[key], a[key], rtol=0, atol=0)
    # wired: a non-zero adapter changes the outputs, and the adapter gets gradients from the heads
    calib.requires_grad_(True)
    out = calib(pre.images, extrinsics=extr, intrinsics=Kv)
    out["depth"].sum().backward()
    assert float(calib.aggregator.calibration.rays[2].weight.grad.abs().sum()) > 0
    assert float(calib.aggregator.calibration.camera[2].weight.grad.abs().sum()) > 0
    with torch.no_grad():
        calib.aggregator.calibration.rays[2].weight.normal_(0, 0.05)  # (a bias equal in every channel: LayerNorm removes it)
        c = calib(pre.images, extrinsics=extr, intrinsics=Kv)
    assert not torch.allclose(c["depth"], a["depth"])


def test_known_poses_fix_the_scale(configs, views):
    """Same images, cameras twice as far apart: the model sees the same (baseline-normalised) calibration, so the
    backend's depth doubles exactly, and its model frame is the first camera's in metres (equation 1: s = 1)."""
    from argus.align import align_to_world

    _, calib_cfg = configs
    torch.manual_seed(0)
    model = VGGT.from_pretrained(TINY / "weights.safetensors", calib_cfg)
    with torch.no_grad():  # a trained adapter is not zero
        for p in model.aggregator.calibration.parameters():
            p.normal_(0, 0.02)
    rec = VGGTReconstruction(model=model, image_width=56)
    assert rec.calibrated
    rgb, K, T = views
    T2 = T.clone()
    T2[..., :3, 3] *= 2
    o1, o2 = rec(rgb, K, T), rec(rgb, K, T2)
    torch.testing.assert_close(o2.depth, 2 * o1.depth, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(o1.T_model_cam, invert_rigid(T[:, :1]) @ T, rtol=1e-5, atol=1e-6)
    cloud = align_to_world(o1, T, mode="pair")
    torch.testing.assert_close(cloud.scale, torch.ones(1), rtol=1e-5, atol=0)
    # each point sits at its depth in its known camera
    cam = (invert_rigid(o1.T_model_cam)[:, :, None, None, :3, :3] @ o1.points[..., None])[..., 0] \
        + invert_rigid(o1.T_model_cam)[:, :, None, None, :3, 3]
    torch.testing.assert_close(cam[..., 2], o1.depth, rtol=1e-4, atol=1e-5)


def test_baseline_units_closed_form():
    """Three cameras on a line, 0.3 m and 0.5 m from the first: the unit is the 0.8 m pair; camera 2's centre sits
    at 0.5 / 0.8 of it in the first camera's frame, rotations unchanged, whatever world frame the poses are in."""
    from argus.geometry import make_pose
    from argus.models.vggt.calibration import known_cameras_in_baseline_units

    yaw = torch.tensor(0.4)
    R = torch.tensor([[torch.cos(yaw), -torch.sin(yaw), 0.0], [torch.sin(yaw), torch.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    centres = torch.tensor([[0.0, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.5, 0.0, 0.0]])
    T_world_cam = make_pose(R.expand(3, 3, 3), centres)[None]  # [1, 3, 4, 4], all three cameras share R
    shift = make_pose(torch.eye(3), torch.tensor([2.0, -1.0, 0.5]))  # another world frame: the same answer
    for T in (T_world_cam, shift @ T_world_cam):
        extr, b = known_cameras_in_baseline_units(invert_rigid(T))
        torch.testing.assert_close(b, torch.tensor([0.8]))
        torch.testing.assert_close(extr[0, :, :3, :3], torch.eye(3).expand(3, 3, 3), atol=1e-6, rtol=0)
        centre_2 = -(extr[0, 2, :3, :3].T @ extr[0, 2, :3, 3])  # in the first camera's frame, baseline units
        torch.testing.assert_close(centre_2, R.T @ torch.tensor([0.5, 0.0, 0.0]) / 0.8, atol=1e-6, rtol=0)


def test_export_records_it_and_reloads_strictly(tmp_path, configs, views):
    from training.vggt.train import export_model

    plain_cfg, calib_cfg = configs
    model = VGGT.from_pretrained(TINY / "weights.safetensors", calib_cfg)
    with torch.no_grad():
        model.aggregator.calibration.camera[2].weight.normal_(0, 0.05)
    out = export_model(model, tmp_path / "calib", (56, 56))
    meta = json.loads((out / "argus_vggt.json").read_text())
    assert meta["calibration_conditioned"] is True and json.loads((out / "config.json").read_text())["calibration_adapter"] is True
    back = VGGTReconstruction(str(out))
    assert back.calibrated and back.model.load_report.initialised == []
    rgb, K, T = views
    torch.testing.assert_close(back(rgb, K, T).depth, VGGTReconstruction(model=model, image_width=56)(rgb, K, T).depth)
    # the adapter's weights into a model without one: refused, naming the option
    (tmp_path / "plain").mkdir()
    (tmp_path / "plain" / "config.json").write_text(json.dumps(plain_cfg.to_dict()))
    (tmp_path / "plain" / "model.safetensors").write_bytes((out / "model.safetensors").read_bytes())
    with pytest.raises(ConfigKeyError, match="calibration_adapter=true"):
        VGGTReconstruction(str(tmp_path / "plain"), image_width=56)


def test_bad_calibration_is_a_value_error(configs, views):
    plain_cfg, calib_cfg = configs
    plain = VGGT.from_pretrained(TINY / "weights.safetensors", plain_cfg)
    calib = VGGT.from_pretrained(TINY / "weights.safetensors", calib_cfg)
    rgb, K, T = views
    pre = preprocess_images(rgb, K, target_size=56)
    extr, Kv = _calibration(T, pre.intrinsics, pre.images.shape[-2:])
    with pytest.raises(ValueError, match="calibration-conditioned .* needs the known cameras"):
        calib(pre.images)
    with pytest.raises(ValueError, match="has no calibration adapter"):
        plain(pre.images, extrinsics=extr, intrinsics=Kv)
    with pytest.raises(ValueError, match="must be given together"):
        calib(pre.images, extrinsics=extr)
    with pytest.raises(ValueError, match="extrinsics must be"):
        calib(pre.images, extrinsics=extr[:, :1], intrinsics=Kv)
    rec = VGGTReconstruction(model=calib, image_width=56)
    with pytest.raises(ValueError, match="extrinsics: a calibration-conditioned VGGT needs"):
        rec.reconstruct(rgb, K, None, None)
    with pytest.raises(ValueError, match="extrinsics"):
        rec(rgb, K, T[:, :1])
    same = T.clone()
    same[:, 1] = same[:, 0]
    with pytest.raises(ValueError, match="cameras coincide"):
        rec(rgb, K, same)
    # a checkpoint with part of an adapter is not a plain checkpoint
    from safetensors.torch import load_file

    from argus.models.vggt import load_vggt_state_dict

    sd = {**load_file(TINY / "weights.safetensors"),
          "aggregator.calibration.camera.0.weight": torch.zeros_like(calib.aggregator.calibration.camera[0].weight)}
    with pytest.raises(ConfigKeyError, match="missing from the checkpoint: aggregator.calibration"):
        load_vggt_state_dict(VGGT(calib_cfg), sd)
