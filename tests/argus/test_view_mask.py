"""The layer's per-view valid mask: a lost camera (black image, zero depth) renders as if it were not there."""

import pytest
import torch

import argus
from argus.align import FALLBACK_SCALE, align_to_world
from argus.geometry import largest_baseline_pair
from argus.layer import missing_views, validate_views
from argus.reconstruction import DepthReconstruction
from argus.synthetic import TabletopScene, intrinsics_from_fov, orbit_camera

H, W = 48, 64
CANON = (32, 32)


@pytest.fixture(scope="module")
def views():
    scene = TabletopScene()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1), orbit_camera(-90, 60, 0.9)])[None]
    K = intrinsics_from_fov(55.0, (H, W)).expand(1, 3, 3, 3).contiguous()
    rgb, depth = scene.render(K[0], T[0], (H, W))
    cam = argus.CanonicalCamera.look_at((0.0, -0.9, 0.8), (0.0, 0.0, 0.05), fov_deg=50.0, image_size=CANON)
    return dict(rgb=rgb[None], depth=depth[None], K=K, T=T, cam=cam)


def _lose(views, v):
    """The views with camera v lost: black image, zero depth (its calibration still known)."""
    rgb, depth = views["rgb"].clone(), views["depth"].clone()
    rgb[:, v] = 0
    depth[:, v] = 0
    return rgb, depth


def test_missing_views_and_validate_views_accept_a_black_view():
    rgb, depth = torch.rand(2, 3, 3, 8, 8), torch.rand(2, 3, 8, 8) + 0.5
    rgb[1, 2], depth[1, 2] = 0, 0
    want = torch.tensor([[False, False, False], [False, False, True]])
    assert torch.equal(missing_views(rgb, depth), want) and torch.equal(missing_views(rgb), want)
    depth[1, 2, 0, 0] = float("nan")  # non-finite is no measurement too
    assert torch.equal(missing_views(rgb, depth), want)
    depth[1, 2, 0, 0] = 0.7  # a black image with a measurement is a dark scene, not a lost camera
    assert not bool(missing_views(rgb, depth).any())
    u8 = torch.zeros(1, 2, 8, 8, 3, dtype=torch.uint8)
    images, *_ = validate_views(u8, torch.eye(3).expand(1, 2, 3, 3) * 8 + torch.tensor([[0, 0, 4.0], [0, 0, 4.0], [0, 0, -7.0]]),
                                torch.eye(4).expand(1, 2, 4, 4), torch.zeros(1, 2, 8, 8))
    assert images.shape == (1, 2, 3, 8, 8) and not bool(images.any())


def test_a_lost_camera_renders_as_the_remaining_cameras_alone(views):
    layer = argus.ARGUS(DepthReconstruction(), views["cam"])
    keep = [0, 2]
    alone = layer(views["rgb"][:, keep], views["K"][:, keep], views["T"][:, keep], depth=views["depth"][:, keep])
    both = layer(views["rgb"], views["K"], views["T"], depth=views["depth"])
    rgb, depth = _lose(views, 1)
    valid = torch.tensor([[True, False, True]])
    # given the mask, or without it (the depth backend drops zero depth anyway): the two cameras' render exactly
    for out in (layer(rgb, views["K"], views["T"], depth=depth, valid=valid), layer(rgb, views["K"], views["T"], depth=depth)):
        assert all(bool(torch.isfinite(x).all()) for x in (out.image, out.mask, out.depth))
        torch.testing.assert_close(out.mask, alone.mask)
        torch.testing.assert_close(out.image, alone.image)
    # the mask alone removes a view's points even when its data is still there
    out = layer(views["rgb"], views["K"], views["T"], depth=views["depth"], valid=valid)
    torch.testing.assert_close(out.mask, alone.mask)
    assert float(both.mask.sum()) > float(alone.mask.sum())  # the lost camera did cover something
    # every camera lost: an empty, finite render
    none = layer(views["rgb"] * 0, views["K"], views["T"], depth=views["depth"] * 0, valid=torch.zeros(1, 3, dtype=torch.bool))
    assert float(none.mask.max()) == 0 and bool(torch.isfinite(none.image).all())
    with pytest.raises(ValueError, match=r"valid must be a bool tensor \[B, V\] = \[1, 3\]"):
        layer(views["rgb"], views["K"], views["T"], depth=views["depth"], valid=torch.ones(1, 2, dtype=torch.bool))


def test_the_scale_pair_is_chosen_among_the_valid_views(views):
    T = views["T"]
    pair, d = largest_baseline_pair(T)
    gone = int(pair[0, 0])  # lose one camera of the largest baseline: the pair moves to the other two
    valid = torch.ones(1, 3, dtype=torch.bool)
    valid[0, gone] = False
    p2, d2 = largest_baseline_pair(T, valid)
    assert gone not in p2[0].tolist() and p2[0, 0] != p2[0, 1] and float(d2) < float(d)
    one = torch.tensor([[False, True, False]])
    assert largest_baseline_pair(T, one)[0].tolist() == [[1, 1]] and float(largest_baseline_pair(T, one)[1]) == 0
    # an emulated learned model (unknown scale 3.7): the scale from the valid pair is still exact
    rgb, depth = _lose(views, gone)
    for mode in ("pair", "known_poses", "depth_consistency"):
        rec = DepthReconstruction(emulate_model_frame=True, scale=3.7)(rgb, views["K"], T, depth)
        cloud = align_to_world(rec, T, mode, view_valid=valid)
        assert cloud.pair[0].tolist() == p2[0].tolist()
        torch.testing.assert_close(cloud.scale, torch.tensor([1 / 3.7]), rtol=2e-3 if mode == "depth_consistency" else 1e-5, atol=0)
        # one valid view: no baseline, the fallback scale, finite
        c1 = align_to_world(rec, T, mode, view_valid=one)
        assert float(c1.scale) == FALLBACK_SCALE and bool(torch.isfinite(c1.points[c1.mask]).all())
        assert c1.mask.view(3, -1)[[0, 2]].sum() == 0 and c1.mask.view(3, -1)[1].sum() > 0
    with pytest.raises(ValueError, match="takes no missing views"):
        align_to_world(rec, T, "umeyama", view_valid=valid)


def test_vggt_backend_stays_finite_with_fewer_than_two_valid_views(views):
    from pathlib import Path

    from argus.reconstruction.vggt import VGGTReconstruction

    tiny = Path(__file__).resolve().parents[1] / "data" / "vggt" / "tiny"  # the reference tiny VGGT (random init)
    rec = VGGTReconstruction(tiny / "weights.safetensors", tiny / "config.json", image_width=56)
    layer = argus.ARGUS(rec, views["cam"])
    rgb, _ = _lose(views, 1)
    for valid in (torch.tensor([[True, False, True]]), torch.tensor([[False, False, True]]), torch.zeros(1, 3, dtype=torch.bool)):
        out = layer(rgb, views["K"], views["T"], valid=valid)
        assert all(bool(torch.isfinite(x).all()) for x in (out.image, out.mask, out.depth, out.cloud.scale))
        pts = out.cloud.points[out.cloud.mask]
        assert bool(torch.isfinite(pts).all())
        per_view = out.cloud.mask.view(3, -1).sum(-1)
        assert bool((per_view[~valid[0]] == 0).all())
        if int(valid.sum()) < 2:
            assert float(out.cloud.scale) == FALLBACK_SCALE
        else:
            assert sorted(out.cloud.pair[0].tolist()) == [0, 2]
