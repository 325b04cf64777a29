"""preprocess.frame (the protocol's framed64): raw views cropped to the canonical box's projection with the canonical
margin and resampled; closed-form windows, the footprint after resampling, per-sample cameras, nearest depth, bad
configs, and a training run + closed-loop episode through the framed views."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from conftest import compose_train

from argus.geometry import look_at, plucker_rays
from policies.framing import make_frame
from policies.preprocess import KYCPreprocess, NonePreprocess, RGBDPreprocess

pytestmark = pytest.mark.usefixtures("one_thread")

F_PX, C_PX, HW = 100.0, 64.0, (128, 128)
K0 = torch.tensor([[F_PX, 0.0, C_PX], [0.0, F_PX, C_PX], [0.0, 0.0, 1.0]])
FLAT = [[-0.1, -0.1, 0.0], [0.1, 0.1, 0.0]]  # a 20 cm square on the table


def down(height: float = 1.0, x: float = 0.0) -> torch.Tensor:
    """A camera at (x, 0, height) looking straight down (image x = world -y, image y = world -x)."""
    return look_at(torch.tensor([x, 0.0, height]), torch.tensor([x, 0.0, 0.0]), torch.tensor([1.0, 0.0, 0.0])).float()


def frame(box=FLAT, margin=0.1, size=(64, 64)):
    return make_frame({"box": box, "margin": margin, "size": list(size)})


def batch_of(images, K, T, depth=None, cams=("cam0",)):
    """``images [B, T, V, 3, H, W]``, ``K [B, T, V, 3, 3]``, ``T [B, T, V, 4, 4]`` -> a preprocessing batch."""
    b = {}
    for i, c in enumerate(cams):
        b[f"observation.images.{c}"] = images[:, :, i]
        b[f"camera.{c}.K"] = K[:, :, i].flatten(-2)
        b[f"camera.{c}.T_world_cam"] = T[:, :, i].flatten(-2)
        if depth is not None:
            b[f"observation.depth.{c}"] = depth[:, :, i]
    return b


def test_the_window_is_the_projected_box_grown_by_the_margin_closed_form():
    f = frame()
    # 1 m above the flat square: it spans 64 +- 100 * 0.1 / 1 = [54, 74]; 20 px / (1 - 2 * 0.1) = 25 px square
    torch.testing.assert_close(f.windows(K0, down(), HW), torch.tensor([51.5, 51.5, 76.5, 76.5]))
    # a 12 cm-high box: its top face (0.88 m away) binds: 64 +- 10 / 0.88; the side 20 / 0.88 / 0.8
    tall = frame(box=[[-0.1, -0.1, 0.0], [0.1, 0.1, 0.12]])
    half = 10 / 0.88 / 0.8
    torch.testing.assert_close(tall.windows(K0, down(), HW), torch.tensor([64 - half, 64 - half, 64 + half, 64 + half]))
    # a 20 x 10 cm box: the longer side (world x -> image y) binds and the window stays square about the centre
    wide = frame(box=[[-0.1, -0.05, 0.0], [0.1, 0.05, 0.0]])
    torch.testing.assert_close(wide.windows(K0, down(), HW), torch.tensor([51.5, 51.5, 76.5, 76.5]))
    # a non-square output keeps its aspect ratio: 32 x 64 -> the window is 25 px high, 50 px wide
    torch.testing.assert_close(frame(size=(32, 64)).windows(K0, down(), HW), torch.tensor([39.0, 51.5, 89.0, 76.5]))
    # the framed view's intrinsics: f' = 100 * 64 / 25, c' = (64 - 51.5) * 64 / 25
    win = f.windows(K0, down(), HW)
    torch.testing.assert_close(f.intrinsics(K0, win), torch.tensor([[256.0, 0.0, 32.0], [0.0, 256.0, 32.0], [0.0, 0.0, 1.0]]))


def test_the_painted_box_fills_the_framed_view_up_to_the_margin():
    img = torch.zeros(1, 1, 1, 3, *HW)
    img[..., 54:74, 54:74] = 1.0  # the square's footprint at 1 m (pixels 54..73)
    out = NonePreprocess(["cam0"], {"box": FLAT, "margin": 0.1, "size": [64, 64]})(
        batch_of(img, K0[None, None, None], down()[None, None, None]))["views"]
    assert out.shape == (1, 1, 1, 3, 64, 64)
    v = out[0, 0, 0, 0]
    # its edges (source 54 and 74) land at 0.1 * 64 = 6.4 and 57.6; bilinear blurs one source pixel (2.56 output px)
    assert bool((v[8:56, 8:56] > 1 - 1e-6).all()) and float(v[:5].abs().max()) == 0 and float(v[:, 59:].abs().max()) == 0
    np.testing.assert_allclose(v.sum(1)[32].item(), 0.8 * 64, atol=0.3)  # the footprint's width: (1 - 2 m) of the view


def test_each_sample_and_camera_gets_its_own_window():
    f = frame()
    K = K0.expand(2, 1, 2, 3, 3)
    T = torch.stack([torch.stack([down(1.0), down(2.0)]), torch.stack([down(1.0, x=0.05), down(0.5)])])[:, None]
    win = f.windows(K, T, HW)  # [2, 1, 2, 4]
    # 2 m: 64 +- 5 -> side 12.5; 0.5 m: 64 +- 20 -> side 50; shifted 5 cm: the centre moves 100 * 0.05 = 5 px down
    want = torch.tensor([[[51.5, 51.5, 76.5, 76.5], [57.75, 57.75, 70.25, 70.25]],
                         [[51.5, 56.5, 76.5, 81.5], [39.0, 39.0, 89.0, 89.0]]])
    torch.testing.assert_close(win[:, 0], want)
    # each view painted with its own footprint: framed, all four show the box alike (filling 1 - 2 m)
    img = torch.zeros(2, 1, 2, 3, *HW)
    for (b, v), (lo, hi, r0) in {(0, 0): (54, 74, 0), (0, 1): (59, 69, 0), (1, 0): (54, 74, 5), (1, 1): (44, 84, 0)}.items():
        img[b, 0, v, :, lo + r0:hi + r0, lo:hi] = 1.0
    out = NonePreprocess(["cam0", "cam1"], {"box": FLAT, "margin": 0.1, "size": [64, 64]})(
        batch_of(img, K, T, cams=("cam0", "cam1")))["views"]
    widths = out[:, 0, :, 0, 32].sum(-1)  # [2, 2]: the box's width along the middle row, output pixels
    torch.testing.assert_close(widths, torch.full((2, 2), 0.8 * 64), atol=0.3, rtol=0)


def test_a_window_past_the_image_reads_zeros_and_a_box_behind_the_camera_keeps_the_whole_view():
    f = frame()
    K = K0.clone()
    K[:2, 2] = 0.0  # the square's centre projects onto the image corner: 3/4 of the window is outside
    win = f.windows(K, down(), HW)
    torch.testing.assert_close(win, torch.tensor([-12.5, -12.5, 12.5, 12.5]))
    out = f.resample(torch.ones(1, 3, *HW), win[None])
    assert float(out[0, :, :31, :].abs().max()) == 0 and float(out[0, :, :, :31].abs().max()) == 0  # padded, not stretched
    assert bool((out[0, :, 33:, 33:] > 1 - 1e-6).all())
    up = look_at(torch.tensor([0.0, 0.0, 1.0]), torch.tensor([0.0, 0.0, 2.0]), torch.tensor([1.0, 0.0, 0.0])).float()
    torch.testing.assert_close(f.windows(K0, up, HW), torch.tensor([0.0, 0.0, 128.0, 128.0]))


def test_depth_is_framed_nearest_with_the_image_window():
    g = torch.Generator().manual_seed(0)
    depth = 0.5 + torch.rand(2, 1, 1, *HW, generator=g)
    depth[..., :, :64] = 0.0  # no measurement on the left half
    depth[1, ..., 60:70, 70:80] = float("nan")
    img = torch.rand(2, 1, 1, 3, *HW, generator=g)
    K = K0.expand(2, 1, 1, 3, 3)
    T = torch.stack([down(1.0), down(0.7, x=0.02)])[:, None, None]
    pre = RGBDPreprocess(["cam0"], (0.0, 2.0), {"box": FLAT, "margin": 0.1, "size": [64, 64]})
    got = pre(batch_of(img, K, T, depth))["views"]
    assert got.shape == (2, 1, 1, 4, 64, 64)
    _, d, win = pre.frame(img, K, T, depth)
    for b in range(2):  # every framed depth is one source value (0 or nan where the source has none)
        src = depth[b].flatten()
        vals = d[b].flatten()
        assert bool(torch.isin(vals[torch.isfinite(vals)], src[torch.isfinite(src)]).all())
        # the output pixels whose nearest source column is < 64 are exactly 0, the others measured or nan
        x0, _, x1, _ = win[b, 0, 0].tolist()
        col = torch.floor(x0 + (torch.arange(64) + 0.5) * (x1 - x0) / 64)
        left = col < 64
        assert bool((d[b, 0, 0][:, left] == 0).all()) and not bool((d[b, 0, 0][:, ~left] == 0).any())
    torch.testing.assert_close(got[:, :, :, 3], pre.normalize_depth(d))
    # the RGB channels are the bilinear framing of the image (the same window)
    torch.testing.assert_close(got[:, :, :, :3], pre.frame(img, K, T)[0])


def test_kyc_rays_follow_the_crop():
    pre = KYCPreprocess(["cam0"], frame={"box": FLAT, "margin": 0.1, "size": [32, 32]})
    img = torch.rand(1, 1, 1, 3, *HW)
    T = down()[None, None, None]
    views = pre(batch_of(img, K0[None, None, None], T))["views"]
    assert views.shape == (1, 1, 1, 9, 32, 32) and pre.view_specs(HW) == {"cam0": (9, 32, 32)}
    K1 = torch.tensor([[128.0, 0.0, 16.0], [0.0, 128.0, 16.0], [0.0, 0.0, 1.0]])  # 32 / 25 px per source px
    torch.testing.assert_close(views[0, 0, 0, 3:], plucker_rays(K1, down(), (32, 32)))
    # the corner pixel's ray hits the table 0.1 m / 0.8 * (15.5 / 16) from the centre in both axes
    d = views[0, 0, 0, 3:6, 0, 0]
    hit = torch.tensor([0.0, 0.0, 1.0]) + d * (1.0 / -d[2])
    torch.testing.assert_close(hit[:2].abs(), torch.full((2,), 0.125 * 15.5 / 16))


@pytest.mark.parametrize("key, value, match", [
    ("size", [4, 64], r"preprocess\.frame\.size must be \[h, w\].*>= 8; got \[4, 64\]"),
    ("size", "64", r"preprocess\.frame\.size"),
    ("margin", -0.1, r"preprocess\.frame\.margin must be a number in \[0, 0\.45\].*got -0\.1"),
    ("margin", 0.5, r"preprocess\.frame\.margin"),
    ("box", [[0, 0], [1, 1]], r"preprocess\.frame\.box must be \[\[x0, y0, z0\], \[x1, y1, z1\]\]"),
    ("box", [[0, 0, 0], [1, 1, 1], [2, 2, 2]], r"preprocess\.frame\.box"),
    ("box", [[1, 0, 0], [0, 1, 1]], r"preprocess\.frame\.box .*low <= high"),
])
def test_bad_frames_name_the_key(key, value, match):
    good = {"box": FLAT, "margin": 0.1, "size": [64, 64]}
    with pytest.raises(ValueError, match=match):
        NonePreprocess(["cam0"], {**good, key: value})
    with pytest.raises(ValueError, match=r"preprocess\.frame must have exactly the keys \['box', 'margin', 'size'\]"):
        NonePreprocess(["cam0"], {"box": FLAT, "margin": 0.1})


def test_a_bad_frame_in_the_config_names_the_key(bench_dataset_root, tmp_path):
    from runner.build import build

    cfg = compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", "row=dp_none",
                         "preprocess=none_framed", "preprocess.frame.size=[4,4]", "progress=false", f"output_dir={tmp_path}"])
    with pytest.raises(ValueError, match=r"preprocess\.frame\.size"):
        build(cfg)


@pytest.mark.parametrize("row, preset", [("dp_none", "none_framed"), ("dp_rgbd", "rgbd_framed")])
def test_a_framed_row_trains_and_runs_a_closed_loop_episode(bench_dataset_root, tmp_path, row, preset):
    """2 training steps on the framed views (the fixture records 32 px; framed to 24 px), the head sized to the frame;
    then the checkpoint runs one closed-loop episode through the same preprocessing (dp_none), actions finite."""
    from argus_bench.evaluate import evaluate_policy
    from runner.closed_loop import load_policy, trained_dims
    from runner.train_loop import train

    out = train(compose_train(["experiment=smoke", "dataset=tabletop", f"dataset.root={bench_dataset_root}", f"row={row}",
                               f"preprocess={preset}", "preprocess.frame.size=[24,24]", "steps=2", "save_freq=1000",
                               "progress=false", f"output_dir={tmp_path}"]))
    assert len(out["losses"]) == 2 and np.isfinite(out["losses"]).all()
    policy, ckpt = load_policy(out["checkpoint"])
    assert policy.preprocess.frame is not None and policy.preprocess.frame.size == (24, 24)
    assert policy.preprocess.view_specs((32, 32))["cam0"][1:] == (24, 24)
    feats = policy.model.config.image_features  # the head's encoders are sized to the framed view, cropped at 0.9
    assert {tuple(f.shape[1:]) for f in feats.values()} == {(24, 24)} and tuple(policy.model.config.crop_shape) == (21, 21)
    assert trained_dims(policy)[2] == (32, 32)  # the env records what the dataset recorded; the head frames it
    if row != "dp_none":
        return

    class Recorder:  # the evaluation's calls to the policy, passed through
        def __init__(self, p):
            self.p, self.actions = p, []

        def __getattr__(self, k):
            return getattr(self.p, k)

        def select_action(self, obs, *a, **kw):
            act = self.p.select_action(obs, *a, **kw)
            self.actions.append(act)
            return act

    rec = Recorder(policy)
    res = evaluate_policy(rec, "pick_place", regions=("a",), episodes_per_region=1, seed=0, image_size=32, max_steps=4,
                          progress=False, out_dir=tmp_path / "eval")
    assert len(res.episodes) == 1 and len(rec.actions) >= 1
    acts = torch.cat([a.reshape(-1, 5) for a in rec.actions])
    assert bool(torch.isfinite(acts).all())
    assert json.loads((tmp_path / "eval" / "results.json").read_text())["episodes_per_region"] == 1
    assert math.isfinite(float(res.episodes[0]["steps"]))
