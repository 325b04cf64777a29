"""VGGT: parity with the official model (tiny reference), checkpoint compatibility, loading, bad input,
pose encoding, preprocessing, and the ``VGGTReconstruction`` backend inside ARGUS."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from argus.geometry import invert_rigid, transform_points, unproject_depth
from argus.models.vggt import (
    VGGT,
    ConfigKeyError,
    VGGTConfig,
    extri_intri_to_pose_encoding,
    extrinsics_to_T_model_cam,
    load_vggt_state_dict,
    matrix_to_quat_xyzw,
    pose_encoding_to_extri_intri,
    preprocess_images,
    quat_xyzw_to_matrix,
    resolve_weights,
    unproject_depth_map_to_point_map,
    vggt_to_argus_intrinsics,
)
from argus.reconstruction import DepthReconstruction, ReconstructionOutput
from argus.reconstruction.vggt import VGGTReconstruction

# The official reference (tiny VGGT weights, official outputs, the 1B key list), copied from
# ../shared/reference/vggt so that the parity tests run on any clone; nothing here skips.
REF = Path(__file__).resolve().parents[1] / "data" / "vggt"
TINY = REF / "tiny"
# One intra-op thread: on 2 shared cores it is 10-50x faster than two contended ones for this tiny model.
pytestmark = [pytest.mark.usefixtures("one_thread")]




@pytest.fixture(scope="module")
def tiny_config() -> VGGTConfig:
    return VGGTConfig.from_dict(json.loads((TINY / "config.json").read_text()))


@pytest.fixture(scope="module")
def tiny_sd() -> dict:
    return load_file(TINY / "weights.safetensors")


@pytest.fixture(scope="module")
def tiny(tiny_config, tiny_sd) -> VGGT:
    model = VGGT(tiny_config).eval()
    report = load_vggt_state_dict(model, tiny_sd, source="tiny")
    assert report.dropped == []
    return model


def rel_err(a: torch.Tensor, b: torch.Tensor) -> float:
    """Max abs error relative to the reference's max magnitude."""
    return float((a.double() - b.double()).abs().max() / b.double().abs().max().clamp(min=1e-12))


# ----------------------------------------------------------------------------- parity


@pytest.mark.parametrize("case", ["case0", "case1"])
def test_parity_with_official_outputs(tiny, case):
    ref = load_file(TINY / f"{case}.safetensors")
    cases = json.loads((TINY / "cases.json").read_text())[case]
    assert list(ref["images"].shape) == [cases["B"], cases["S"], 3, cases["H"], cases["W"]]
    with torch.no_grad():
        out = tiny(ref["images"], return_tokens=True)
    H, W = ref["images"].shape[-2:]
    extrinsic, intrinsic = pose_encoding_to_extri_intri(out["pose_enc"], (H, W))
    got = {
        "aggregator_first_tokens": out["aggregated_tokens_list"][0],
        "aggregator_last_tokens": out["aggregated_tokens_list"][-1],
        **{f"pose_enc_iter{i}": p for i, p in enumerate(out["pose_enc_list"])},
        "pose_enc": out["pose_enc"],
        "depth": out["depth"],
        "depth_conf": out["depth_conf"],
        "world_points": out["world_points"],
        "world_points_conf": out["world_points_conf"],
        "extrinsic": extrinsic,
        "intrinsic": intrinsic,
    }
    assert set(got) == set(ref) - {"images"}
    errors = {}
    for k, v in got.items():
        assert v.shape == ref[k].shape, (k, v.shape, ref[k].shape)
        errors[k] = rel_err(v, ref[k])
    print(f"\n{case} max relative error:", {k: f"{e:.1e}" for k, e in errors.items()})
    bad = {k: e for k, e in errors.items() if not e <= 1e-4}
    assert not bad, bad
    # The conversion alone, from the official pose encoding.
    e2, i2 = pose_encoding_to_extri_intri(ref["pose_enc"], (H, W))
    assert rel_err(e2, ref["extrinsic"]) <= 1e-5 and rel_err(i2, ref["intrinsic"]) <= 1e-6


def test_dpt_frame_chunks_and_head_selection_do_not_change_outputs(tiny):
    images = load_file(TINY / "case1.safetensors")["images"]  # S = 3
    with torch.no_grad():
        full = tiny(images, frames_chunk_size=None)
        chunked = tiny(images, frames_chunk_size=1)
        depth_only = tiny(images, heads=("camera", "depth"))
    for k in ("depth", "depth_conf", "world_points", "world_points_conf"):
        torch.testing.assert_close(chunked[k], full[k], rtol=1e-5, atol=1e-6)
    assert "world_points" not in depth_only
    torch.testing.assert_close(depth_only["depth"], full["depth"], rtol=0, atol=0)
    torch.testing.assert_close(depth_only["pose_enc"], full["pose_enc"], rtol=0, atol=0)


# ----------------------------------------------------------------------------- checkpoint


def _reference_keys() -> dict[str, list[int]]:
    out = {}
    for line in (REF / "vggt_1b_state_dict.tsv").read_text().splitlines():
        k, shape = line.split("\t")
        out[k] = json.loads(shape)
    return out


@pytest.mark.parametrize("track", [True, False])
def test_1b_on_meta_has_the_official_keys_and_shapes(track):
    ref = _reference_keys()
    assert len(ref) == 1797
    with torch.device("meta"):
        model = VGGT(VGGTConfig(), enable_track=track)
    got = {k: list(v.shape) for k, v in model.state_dict().items()}
    want = ref if track else {k: v for k, v in ref.items() if not k.startswith("track_head.")}
    assert len(want) == (1797 if track else 1797 - 394)
    assert got == want
    # independent of the key list: the parameters (buffers excluded) make the published "1B" model
    n = sum(p.numel() for p in model.parameters())
    assert 1.0e9 < n < 1.3e9 and (n > 1.2e9) == track


def test_strict_loading_rules(tiny_config, tiny_sd):
    model = VGGT(tiny_config)
    # track_head.* is the one thing dropped, and it is reported.
    extra = dict(tiny_sd, **{"track_head.tracker.query_ref_token": torch.zeros(1, 2, 388)})
    report = load_vggt_state_dict(model, extra, source="with-track")
    assert report.dropped == ["track_head.tracker.query_ref_token"]
    assert "dropped 1 keys" in str(report) and "track_head.*" in str(report)
    # Anything else missing / extra / mis-shaped is an error naming the key.
    missing = {k: v for k, v in tiny_sd.items() if k != "camera_head.embed_pose.weight"}
    with pytest.raises(ConfigKeyError, match=r"missing from the checkpoint: camera_head\.embed_pose\.weight"):
        load_vggt_state_dict(model, missing)
    with pytest.raises(ValueError, match=r"unexpected in the checkpoint: aggregator\.foo"):
        load_vggt_state_dict(model, dict(tiny_sd, **{"aggregator.foo": torch.zeros(1)}))
    bad = dict(tiny_sd, **{"depth_head.norm.weight": torch.zeros(3)})
    with pytest.raises(KeyError, match=r"shape mismatch: depth_head\.norm\.weight \(checkpoint \[3\], model \[128\]\)"):
        load_vggt_state_dict(model, bad)
    # A model *with* a track head needs the track keys.
    with pytest.raises(ConfigKeyError, match=r"missing from the checkpoint: track_head\."):
        load_vggt_state_dict(VGGT(tiny_config, enable_track=True), tiny_sd)


def test_from_pretrained_local_files(tmp_path, tiny, tiny_sd):
    images = load_file(TINY / "case0.safetensors")["images"]
    with torch.no_grad():
        want = tiny(images)
    pt = tmp_path / "model.pt"
    torch.save(tiny_sd, pt)
    for path in (TINY / "weights.safetensors", pt):
        model = VGGT.from_pretrained(path, TINY / "config.json", heads=("camera", "depth"))
        assert model.heads == ("camera", "depth") and not model.training
        assert not any(p.requires_grad for p in model.parameters())
        assert model.load_report is not None and model.load_report.num_loaded == len(tiny_sd)
        with torch.no_grad():
            out = model(images)
        torch.testing.assert_close(out["depth"], want["depth"], rtol=0, atol=0)
        torch.testing.assert_close(out["pose_enc"], want["pose_enc"], rtol=0, atol=0)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        VGGT.from_pretrained(tmp_path / "nope.safetensors", TINY / "config.json")


def test_hub_id_offline_error_and_cached_file(tmp_path):
    with pytest.raises(FileNotFoundError) as e:
        resolve_weights("facebook/VGGT-1B", cache_dir=tmp_path, local_files_only=True)
    msg = str(e.value)
    assert "facebook/VGGT-1B/model.safetensors" in msg and "hf download facebook/VGGT-1B model.safetensors" in msg
    # Once in the Hugging Face cache, it resolves without network.
    repo = tmp_path / "models--someone--vggt-tiny"
    (repo / "refs").mkdir(parents=True)
    (repo / "refs" / "main").write_text("0" * 40)
    snap = repo / "snapshots" / ("0" * 40)
    snap.mkdir(parents=True)
    (snap / "model.safetensors").write_bytes((TINY / "weights.safetensors").read_bytes())
    path = resolve_weights("someone/vggt-tiny", cache_dir=tmp_path, local_files_only=True)
    assert path.name == "model.safetensors" and path.is_file()
    model = VGGT.from_pretrained("someone/vggt-tiny", TINY / "config.json", cache_dir=tmp_path, local_files_only=True)
    assert model.heads == ("camera", "depth", "point")


# ----------------------------------------------------------------------------- config / bad input


def test_config_schema(tiny_config):
    assert VGGTConfig() == VGGTConfig.from_dict({})
    assert tiny_config.embed_dim == 64 and tiny_config.dpt_head.out_channels == (16, 32, 64, 64)
    assert VGGTConfig.from_dict(tiny_config.to_dict()) == tiny_config
    with pytest.raises(ConfigKeyError, match=r"unknown VGGT config key\(s\) \['embed_dims'\]"):
        VGGTConfig.from_dict({"embed_dims": 64})
    with pytest.raises(KeyError, match=r"camera_head\.depth"):
        VGGTConfig.from_dict({"camera_head": {"depth": 2}})
    with pytest.raises(ValueError, match="patch_embed.kind must be 'dinov2'"):
        VGGTConfig.from_dict({"patch_embed": {"kind": "conv"}})
    with pytest.raises(ValueError, match=r"intermediate_layer_idx must lie in \[0, depth=4\)"):
        VGGTConfig.from_dict({**tiny_config.to_dict(), "dpt_head": {"intermediate_layer_idx": [0, 1, 2, 9]}})


def test_bad_input_is_a_clear_value_error(tiny):
    ok = torch.linspace(0, 1, 2 * 3 * 28 * 42).reshape(1, 2, 3, 28, 42)
    with pytest.raises(ValueError, match=r"images must be in \[0, 1\]; got values in \[-0\.5"):
        tiny(ok - 0.5)
    with pytest.raises(ValueError, match=r"images must be in \[0, 1\]"):
        tiny(ok * float("nan"))
    with pytest.raises(ValueError, match=r"images must be \[B, S, 3, H, W\] \(or \[S, 3, H, W\]\); got \[2, 3, 42\]"):
        tiny(ok[0, :, :, 0])
    with pytest.raises(ValueError, match=r"divisible by the patch size 14; got 30x42"):
        tiny(torch.rand(1, 2, 3, 30, 42))
    with pytest.raises(ValueError, match=r"heads \['track'\] were not built"):
        tiny(ok, heads=("track",))
    with pytest.raises(ValueError, match=r"images must be \[B, V, 3, H, W\]"):
        preprocess_images(torch.rand(2, 3, 28, 28))
    with pytest.raises(ValueError, match=r"target_size must be a positive multiple of the patch size 14; got 500"):
        preprocess_images(torch.rand(1, 1, 3, 28, 28), target_size=500)
    with pytest.raises(ValueError, match=r"smaller than the patch size"):
        preprocess_images(torch.rand(1, 1, 3, 4, 400), target_size=56)
    with pytest.raises(ValueError, match=r"intrinsics must be \[B, V, 3, 3\]"):
        preprocess_images(torch.rand(1, 2, 3, 28, 28), torch.eye(3).expand(1, 1, 3, 3))


# ----------------------------------------------------------------------------- cameras


def _random_rotations(n: int, g: torch.Generator) -> torch.Tensor:
    q = torch.nn.functional.normalize(torch.randn(n, 4, generator=g, dtype=torch.float64), dim=-1)
    return quat_xyzw_to_matrix(q)


def test_quaternions_are_scalar_last():
    a = 0.3
    q = torch.tensor([0.0, 0.0, math.sin(a / 2), math.cos(a / 2)], dtype=torch.float64)  # (x, y, z, w): about +z
    R = quat_xyzw_to_matrix(q)
    want = torch.tensor([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]], dtype=torch.float64)
    torch.testing.assert_close(R, want)
    torch.testing.assert_close(matrix_to_quat_xyzw(R), q)
    torch.testing.assert_close(quat_xyzw_to_matrix(3.0 * q), want)  # unnormalised input, as VGGT predicts


def test_pose_encoding_round_trip():
    g = torch.Generator().manual_seed(0)
    B, S, H, W = 2, 3, 392, 518
    R = _random_rotations(B * S, g).reshape(B, S, 3, 3).float()
    t = torch.randn(B, S, 3, 1, generator=g)
    extr = torch.cat([R, t], dim=-1)
    f = 300 + 100 * torch.rand(B, S, 2, generator=g)
    K = torch.zeros(B, S, 3, 3)
    K[..., 0, 0], K[..., 1, 1], K[..., 0, 2], K[..., 1, 2], K[..., 2, 2] = f[..., 0], f[..., 1], W / 2, H / 2, 1
    enc = extri_intri_to_pose_encoding(extr, K, (H, W))
    assert enc.shape == (B, S, 9) and bool((enc[..., 6] >= 0).all())
    extr2, K2 = pose_encoding_to_extri_intri(enc, (H, W))
    torch.testing.assert_close(extr2, extr, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(K2, K, rtol=1e-5, atol=1e-4)
    T = extrinsics_to_T_model_cam(extr)
    torch.testing.assert_close(
        T, invert_rigid(torch.cat([extr, torch.tensor([0, 0, 0, 1.0]).expand(B, S, 1, 4)], -2)), rtol=1e-5, atol=1e-5
    )


def test_unprojection_matches_the_official_formula_and_argus_geometry():
    g = torch.Generator().manual_seed(1)
    B, S, H, W = 1, 2, 6, 8
    depth = 1 + torch.rand(B, S, H, W, generator=g, dtype=torch.float64)
    R = _random_rotations(B * S, g).reshape(B, S, 3, 3)
    extr = torch.cat([R, torch.randn(B, S, 3, 1, generator=g, dtype=torch.float64)], dim=-1)
    K = torch.tensor([[5.0, 0, 4.0], [0, 6.0, 3.0], [0, 0, 1]], dtype=torch.float64).expand(B, S, 3, 3)
    pts = unproject_depth_map_to_point_map(depth[..., None], extr, K)
    # Official: u = column index, x = (u - cx) z / fx, then world = R^T (cam - t).
    v, u = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij")
    for s in range(S):
        z = depth[0, s]
        cam = torch.stack([(u - 4.0) * z / 5.0, (v - 3.0) * z / 6.0, z], -1)
        want = (cam - extr[0, s, :, 3]) @ extr[0, s, :, :3]
        torch.testing.assert_close(pts[0, s], want)
    # Same points through ARGUS geometry (pixel centres at +0.5) with the converted intrinsics.
    cam = unproject_depth(depth, vggt_to_argus_intrinsics(K))
    world = transform_points(extrinsics_to_T_model_cam(extr), cam.reshape(B, S, H * W, 3)).reshape(B, S, H, W, 3)
    torch.testing.assert_close(world, pts)


# ----------------------------------------------------------------------------- preprocessing


def _dot_image(H: int, W: int, u: float, v: float) -> torch.Tensor:
    """A Gaussian blob centred at continuous pixel coordinates (u, v) (ARGUS convention)."""
    ys = torch.arange(H, dtype=torch.float32)[:, None] + 0.5
    xs = torch.arange(W, dtype=torch.float32)[None, :] + 0.5
    blob = torch.exp(-((xs - u) ** 2 + (ys - v) ** 2) / (2 * 6.0**2))
    return blob.expand(3, H, W)[None, None].contiguous()


def _centroid(img: torch.Tensor) -> tuple[float, float]:
    w = img[0, 0, 0]
    ys = torch.arange(w.shape[0], dtype=torch.float32)[:, None] + 0.5
    xs = torch.arange(w.shape[1], dtype=torch.float32)[None, :] + 0.5
    return float((w * xs).sum() / w.sum()), float((w * ys).sum() / w.sum())


@pytest.mark.parametrize(
    "mode, H, W, out_hw, offset",
    [
        ("crop", 480, 640, (392, 518), (0, 0)),
        ("crop", 640, 480, (518, 518), (0, -84)),  # 686 rows resized, centre crop
        ("pad", 640, 480, (518, 518), (63, 0)),  # 392 columns resized, white padding
        ("pad", 480, 640, (518, 518), (0, 63)),
    ],
)
def test_preprocessing_keeps_the_calibration_valid(mode, H, W, out_hw, offset):
    K = torch.tensor([[400.0, 0, 300.0], [0, 410.0, 250.0], [0, 0, 1]]).expand(1, 1, 3, 3)
    p_cam = torch.tensor([[0.1, -0.05, 1.0]])
    uv = (p_cam[0, :2] / p_cam[0, 2]) * torch.tensor([400.0, 410.0]) + torch.tensor([300.0, 250.0])
    pre = preprocess_images(_dot_image(H, W, float(uv[0]), float(uv[1])), K, mode=mode)
    assert tuple(pre.images.shape[-2:]) == out_hw and pre.offset == offset
    # Projecting with the updated K lands where the image content went.
    K2 = pre.intrinsics[0, 0]
    uv2 = (p_cam[0, :2] / p_cam[0, 2]) * torch.stack([K2[0, 0], K2[1, 1]]) + K2[:2, 2]
    cu, cv = _centroid(pre.images * pre.mask[:, :, None])
    assert abs(cu - float(uv2[0])) < 0.2 and abs(cv - float(uv2[1])) < 0.2, (cu, cv, uv2)
    if mode == "pad":
        assert not bool(pre.mask.all()) and bool((pre.images[..., ~pre.mask[0, 0]] == 1).all())


# ----------------------------------------------------------------------------- backend / ARGUS


@pytest.fixture(scope="module")
def scene_views():
    from argus.synthetic import TabletopScene, intrinsics_from_fov, orbit_camera

    H, W = 120, 160
    scene = TabletopScene()
    K = intrinsics_from_fov(55.0, (H, W)).expand(1, 2, 3, 3).contiguous()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1)])[None]
    rgb, depth = scene.render(K[0], T[0], (H, W))
    return dict(scene=scene, rgb=rgb[None].clamp(0, 1), depth=depth[None], K=K, T=T)


@pytest.mark.parametrize("points_from", ["depth", "point_head"])
def test_backend_output(tiny, scene_views, points_from):
    rec = VGGTReconstruction(
        model=VGGT.from_pretrained(TINY / "weights.safetensors", TINY / "config.json"),
        points_from=points_from,
        image_width=168,
    )
    assert rec.model.heads == ("camera", "depth" if points_from == "depth" else "point")
    rec.train()
    assert not rec.training and not rec.model.training
    out = rec(scene_views["rgb"], scene_views["K"], scene_views["T"])
    assert isinstance(out, ReconstructionOutput) and not out.metric_world
    B, V, h, w = 1, 2, 126, 168
    assert out.points.shape == (B, V, h, w, 3) and out.colors.shape == (B, V, h, w, 3)
    assert out.confidence.shape == out.valid.shape == out.depth.shape == (B, V, h, w)
    assert out.T_model_cam.shape == (B, V, 4, 4) and out.valid.dtype == torch.bool
    assert not out.points.requires_grad and bool((out.confidence >= 1).all())
    torch.testing.assert_close(out.intrinsics, torch.diag(torch.tensor([1.05, 1.05, 1.0])) @ scene_views["K"])
    assert float(out.pred_intrinsics[0, 0, 0, 2]) == w / 2 + 0.5
    # Points, depth and predicted cameras agree: each point has its depth in its own predicted camera.
    cam = transform_points(invert_rigid(out.T_model_cam), out.points.reshape(B, V, h * w, 3)).reshape(B, V, h, w, 3)
    torch.testing.assert_close(cam[..., 2], out.depth, rtol=1e-4, atol=1e-5)
    # VGGT's tiny weights through the model directly give the same depth.
    with torch.no_grad():
        direct = tiny(preprocess_images(scene_views["rgb"], target_size=168).images)
    if points_from == "depth":
        torch.testing.assert_close(out.depth, direct["depth"][..., 0], rtol=0, atol=0)


class OracleVGGT(VGGT):
    """A VGGT whose predictions are the truth (poses relative to view 0, scaled): isolates the conventions."""

    def __init__(self, config, scene, K_pre, T_world_cam, scale):
        super().__init__(config, enable_point=False)
        self.scene, self.K_pre, self.T, self.scale = scene, K_pre, T_world_cam, scale

    def forward(self, images, query_points=None, **kwargs):
        B, S, _, h, w = images.shape
        T_cam_model = invert_rigid(self.T) @ self.T[:, :1]  # model frame = camera 0
        T_cam_model[..., :3, 3] *= self.scale
        pose_enc = extri_intri_to_pose_encoding(T_cam_model[..., :3, :], self.K_pre, (h, w))
        # The depth VGGT would see along its own rays (its principal point sits at the image centre).
        K_pred = vggt_to_argus_intrinsics(pose_encoding_to_extri_intri(pose_enc, (h, w))[1])
        _, depth = self.scene.render(K_pred[0], self.T[0], (h, w))
        d = depth[None] * self.scale
        return {
            "pose_enc": pose_enc,
            "pose_enc_list": [pose_enc],
            "depth": d[..., None],
            "depth_conf": 2 + 0 * d,
            "images": images,
        }


def test_argus_end_to_end_real_and_emulated_vggt_share_the_alignment(monkeypatch, tiny_config, scene_views):
    import argus.layer

    calls = []
    real_align = argus.layer.align_to_world

    def spy(rec, *a, **k):
        calls.append(rec)
        return real_align(rec, *a, **k)

    monkeypatch.setattr(argus.layer, "align_to_world", spy)
    canon = argus.CanonicalCamera.look_at(
        (0.0, -0.9, 0.8), (0.0, 0.0, 0.05), up=(0, 0, 1), fov_deg=50.0, image_size=(48, 64)
    )
    v = scene_views
    K_pre = preprocess_images(v["rgb"], v["K"], target_size=168).intrinsics
    scale = 0.37
    backends = {
        "vggt-tiny": VGGTReconstruction(TINY / "weights.safetensors", TINY / "config.json", image_width=168),
        "vggt-oracle": VGGTReconstruction(
            model=OracleVGGT(tiny_config, v["scene"], K_pre, v["T"], scale), image_width=168
        ),
        "emulated": DepthReconstruction(emulate_model_frame=True, scale=scale),
    }
    outs = {}
    for name, rec in backends.items():
        layer = argus.ARGUS(reconstruction=rec, canonical=canon, align_mode="pair")
        outs[name] = layer(v["rgb"], v["K"], v["T"], depth=v["depth"])
        assert outs[name].image.shape == (1, 3, 48, 64) and bool(torch.isfinite(outs[name].image).all())
    assert len(calls) == 3 and all(isinstance(r, ReconstructionOutput) and not r.metric_world for r in calls)
    # With true predictions, the VGGT path recovers the metric scene like the emulated one.
    oracle, emulated = outs["vggt-oracle"], outs["emulated"]
    torch.testing.assert_close(oracle.cloud.scale, emulated.cloud.scale, rtol=1e-4, atol=0)
    p = oracle.points[oracle.point_mask]
    frac = lambda o: float(o.point_mask.float().mean())  # noqa: E731 - the scene covers about a third of the views
    assert abs(frac(oracle) - frac(emulated)) < 0.02 and frac(oracle) > 0.25
    z_floor = v["scene"].floor_z if getattr(v["scene"], "floor_z", None) is not None else 0.0
    assert float(p[:, 2].min()) > z_floor - 3e-3 and float(p[:, 2].max()) < 0.175  # on the scene's surfaces
    both = (oracle.mask > 0.5) & (emulated.mask > 0.5)
    either = (oracle.mask > 0.5) | (emulated.mask > 0.5)
    assert float(both.float().sum() / either.float().sum()) > 0.93  # 0.96 measured (different grids)
    assert float((oracle.image - emulated.image).abs().mean(1, keepdim=True)[both].mean()) < 0.06  # 0.039
    assert float((oracle.depth - emulated.depth).abs()[both].mean()) < 5e-3


# ----------------------------------------------------------------------------- compile / track


def test_aggregator_compiles_without_graph_breaks(tiny):
    images = load_file(TINY / "case0.safetensors")["images"]
    torch._dynamo.reset()
    agg = torch.compile(tiny.aggregator, fullgraph=True, backend="eager")
    with torch.no_grad():
        got, _ = agg(images)
        want, _ = tiny.aggregator(images)
    torch.testing.assert_close(got[-1], want[-1], rtol=0, atol=0)
    torch._dynamo.reset()


@pytest.mark.slow
def test_full_model_compiles_with_inductor(tiny):
    images = load_file(TINY / "case1.safetensors")["images"]
    torch._dynamo.reset()
    model = torch.compile(tiny, fullgraph=True)
    with torch.no_grad():
        got = model(images, check_inputs=False)
        want = tiny(images)
    for k in ("pose_enc", "depth", "world_points"):
        torch.testing.assert_close(got[k], want[k], rtol=1e-4, atol=1e-4)
    torch._dynamo.reset()


def test_track_head_builds_loads_and_runs(tiny_config, tiny_sd):
    torch.manual_seed(0)
    model = VGGT(tiny_config, enable_track=True).eval()
    track_sd = {k: v for k, v in model.state_dict().items() if k.startswith("track_head.")}
    report = load_vggt_state_dict(model, {**tiny_sd, **track_sd})
    assert report.dropped == []
    # 7 correlation levels at 1/2 resolution need sides of at least 2 * 2**6 = 128 pixels (as upstream).
    images = torch.rand(1, 2, 3, 140, 196, generator=torch.Generator().manual_seed(0))
    q = torch.tensor([[10.0, 20.0], [40.0, 30.0], [170.0, 100.0]])
    with torch.no_grad():
        out = model(images, query_points=q)
    assert out["track"].shape == (1, 2, 3, 2) and out["vis"].shape == out["conf"].shape == (1, 2, 3)
    torch.testing.assert_close(out["track"][:, 0], q[None])  # the query frame keeps its points
    assert bool(((out["vis"] > 0) & (out["vis"] < 1)).all())


def test_hydra_config_instantiates_the_backend():
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(Path(__file__).resolve().parents[2] / "configs" / "reconstruction" / "vggt.yaml")
    assert cfg._target_ == "argus.reconstruction.VGGTReconstruction" and cfg.weights == "facebook/VGGT-1B"
    cfg.weights, cfg.config, cfg.image_width = str(TINY / "weights.safetensors"), str(TINY / "config.json"), 56
    rec = instantiate(cfg)
    assert isinstance(rec, VGGTReconstruction) and rec.heads == ("camera", "depth") and rec.image_width == 56
    with pytest.raises(ValueError, match="image_width must be a positive multiple of the patch size 14; got 50"):
        VGGTReconstruction(model=rec.model, image_width=50)


COMMITTED_VGGT = sorted(p.name for p in (Path(__file__).resolve().parents[2] / "checkpoints").glob("vggt_bench*"))


@pytest.mark.parametrize("name", COMMITTED_VGGT)
def test_committed_benchmark_vggt_loads_and_reconstructs(name):
    """Each committed benchmark VGGT (checkpoints/vggt_bench*, make vggt-tabletop*) loads strictly on a fresh clone, at
    its stored input width, and reconstructs (a calibration-conditioned one from the known cameras it is given)."""
    from argus.reconstruction import VGGTReconstruction

    assert {"vggt_bench", "vggt_bench_calib", "vggt_bench_calib_mixed"} <= set(COMMITTED_VGGT)
    d = Path(__file__).resolve().parents[2] / "checkpoints" / name
    rec = VGGTReconstruction(str(d))
    assert rec.image_width == 70 and rec.calibrated == (name != "vggt_bench")
    K = torch.tensor([[77.0, 0, 32], [0, 77.0, 32], [0, 0, 1]]).expand(1, 2, 3, 3)
    T = torch.eye(4).expand(1, 2, 4, 4).clone()
    T[0, 1, 0, 3] = 0.2
    out = rec(torch.rand(1, 2, 3, 64, 64, generator=torch.Generator().manual_seed(0)), K, T, None)
    assert out.depth.shape == (1, 2, 70, 70) and bool(torch.isfinite(out.depth).all()) and bool((out.depth > 0).all())
