"""ARGUS end to end on the analytic tabletop, whose canonical view is known exactly."""

import pytest
import torch
from torch import nn

import argus
from argus.reconstruction import DepthReconstruction
from argus.synthetic import TabletopScene, canonical_ground_truth, intrinsics_from_fov, orbit_camera, psnr_coverage

H, W = 120, 160
CANON = (64, 64)


@pytest.fixture(scope="module")
def views():
    scene = TabletopScene()
    K = intrinsics_from_fov(55.0, (H, W)).expand(1, 2, 3, 3).contiguous()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1)])[None]
    rgb, depth = scene.render(K[0], T[0], (H, W))  # [V, 3, H, W], [V, H, W]
    cam = argus.CanonicalCamera.look_at((0.0, -0.9, 0.8), (0.0, 0.0, 0.05), fov_deg=50.0, image_size=CANON)
    # Ground truth: 4x4 ray-cast samples per pixel, box-filtered (the splat's footprint averages
    # too), and the pixels whose surface some input view observes (the floor under the table is not).
    gt_rgb, observable = canonical_ground_truth(scene, cam.K, cam.T_world_cam, CANON, K[0], T[0], depth)
    return dict(rgb=rgb, depth=depth, K=K, T=T, cam=cam, gt_rgb=gt_rgb, observable=observable)


def psnr_and_coverage(out, views):
    return psnr_coverage(out.image[0], out.mask[0], views["gt_rgb"], views["observable"])


@pytest.mark.parametrize(
    "rec, mode",
    [
        (DepthReconstruction(), "pair"),
        (DepthReconstruction(emulate_model_frame=True, scale=0.37), "pair"),
        (DepthReconstruction(emulate_model_frame=True, scale=3.1), "known_poses"),
    ],
)
def test_canonical_render_matches_the_analytic_view(views, rec, mode):
    layer = argus.ARGUS(reconstruction=rec, canonical=views["cam"], align_mode=mode)
    out = layer(views["rgb"][None], views["K"], views["T"], depth=views["depth"][None])
    assert out.image.shape == (1, 3, *CANON) and out.mask.shape == out.depth.shape == (1, 1, *CANON)
    N = 2 * H * W
    assert out.points.shape == (1, N, 3) and out.point_mask.shape == (1, N)
    psnr, coverage = psnr_and_coverage(out, views)
    assert coverage > 0.97, coverage
    assert psnr > 21.5, psnr
    # The aligned cloud lies on the floor, the table or the objects.
    p = out.points[out.point_mask]
    on_floor = (p[:, 2] + 0.75).abs() < 1e-4
    assert bool((on_floor | ((p[:, 2] > -1e-4) & (p[:, 2] < 0.17))).all())
    torch.testing.assert_close(out.cloud.scale, torch.tensor([1.0 / rec.scale]), rtol=1e-5, atol=0)


def test_fill_gaps_closes_the_holes_of_coarse_input_views():
    # Input views coarser than the canonical view (48 x 36 -> 64 x 64): the surfaces are magnified and the
    # default footprint leaves holes; fill_gaps' footprints cover every observable pixel, and the image over
    # all of them (holes count as background) is closer to the analytic view.
    scene, h, w = TabletopScene(), 36, 48
    K = intrinsics_from_fov(55.0, (h, w)).expand(1, 2, 3, 3).contiguous()
    T = torch.stack([orbit_camera(-150, 45, 1.0), orbit_camera(-30, 40, 1.1)])[None]
    rgb, depth = scene.render(K[0], T[0], (h, w))
    cam = argus.CanonicalCamera.look_at((0.0, -0.9, 0.8), (0.0, 0.0, 0.05), fov_deg=50.0, image_size=CANON)
    gt_rgb, observable = canonical_ground_truth(scene, cam.K, cam.T_world_cam, CANON, K[0], T[0], depth)
    res = {}
    for fill in (False, True):
        out = argus.ARGUS(DepthReconstruction(), cam, fill_gaps=fill, max_radius=2.0)(rgb[None], K, T, depth=depth[None])
        err = (out.image[0] - gt_rgb).square().mean(0)[observable].mean()
        res[fill] = (psnr_coverage(out.image[0], out.mask[0], gt_rgb, observable)[1], float(-10 * torch.log10(err)))
    assert res[False][0] < 0.98 and res[True][0] > 0.995, res
    assert res[True][1] > res[False][1] + 0.25, res  # 17.0 -> 17.3 dB: holes filled, a little more blur


def test_emulated_and_metric_paths_agree(views):
    args = (views["rgb"][None], views["K"], views["T"])
    ref = argus.ARGUS(DepthReconstruction(), views["cam"])(*args, depth=views["depth"][None])
    emu = argus.ARGUS(DepthReconstruction(emulate_model_frame=True, scale=0.37), views["cam"])(*args, depth=views["depth"][None])
    m = ref.point_mask
    assert bool((m == emu.point_mask).all())
    torch.testing.assert_close(emu.points[m], ref.points[m], atol=1e-5, rtol=0)
    torch.testing.assert_close(emu.image, ref.image, atol=1e-3, rtol=0)


def test_pose_noise_degrades_pair_mode_more_than_known_poses(views):
    args = (views["rgb"][None], views["K"], views["T"])
    noisy = DepthReconstruction(emulate_model_frame=True, scale=0.37, pose_noise_deg=2.0, pose_noise_m=0.01, seed=0)
    pair = argus.ARGUS(noisy, views["cam"], align_mode="pair")(*args, depth=views["depth"][None])
    known = argus.ARGUS(noisy, views["cam"], align_mode="known_poses")(*args, depth=views["depth"][None])
    assert psnr_and_coverage(known, views)[0] > psnr_and_coverage(pair, views)[0] + 1.0


def test_uint8_images_are_accepted(views):
    layer = argus.ARGUS(DepthReconstruction(), views["cam"])
    u8 = (views["rgb"][None].permute(0, 1, 3, 4, 2) * 255).round().to(torch.uint8)
    out = layer(u8, views["K"], views["T"], depth=views["depth"][None])
    assert psnr_and_coverage(out, views)[0] > 21.5


def test_feature_encoder_trains_end_to_end_through_the_renderer(views):
    # Target: a fixed colour transform of the canonical view; the encoder (from the input views)
    # can only reach it through the renderer, so a falling loss shows gradients flow end to end.
    torch.manual_seed(0)
    enc = nn.Sequential(nn.Conv2d(3, 16, 1), nn.ReLU(), nn.Conv2d(16, 4, 1))
    mix = torch.randn(4, 3)
    cam = argus.CanonicalCamera.look_at((0.0, -0.9, 0.8), (0.0, 0.0, 0.05), fov_deg=50.0, image_size=(32, 32), learnable=True)
    layer = argus.ARGUS(DepthReconstruction(stride=2), cam, feature_encoder=enc)
    args = (views["rgb"][None], views["K"], views["T"])
    out = layer(*args, depth=views["depth"][None])
    assert out.features.shape == (1, 4, 32, 32) and out.image.shape == (1, 3, 32, 32)
    target = torch.einsum("cd,bdhw->bchw", mix, out.image.detach())
    opt = torch.optim.Adam(enc.parameters(), lr=3e-2)
    losses = []
    for _ in range(40):
        out = layer(*args, depth=views["depth"][None])
        loss = (out.features - target).square().mul(out.mask.detach()).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.1 * losses[0], losses
    # the loss reaches the learnable camera too (a finite, non-zero gradient), never the frozen reconstruction
    g = cam.delta.grad
    assert g is not None and bool(torch.isfinite(g).all()) and float(g.abs().sum()) > 0, g
    assert all(p.grad is None for p in layer.reconstruction.parameters())
    assert not layer.reconstruction.training
    layer.train()
    assert not layer.reconstruction.training  # stays frozen


def test_features_are_sampled_at_the_reconstruction_pixels(views):
    # An identity encoder splats RGB as features; on a strided grid they must equal the points'
    # own colours, i.e. be sampled at exactly the strided pixel centres.
    layer = argus.ARGUS(DepthReconstruction(stride=3), views["cam"], feature_encoder=nn.Identity())
    out = layer(views["rgb"][None], views["K"], views["T"], depth=views["depth"][None])
    torch.testing.assert_close(out.point_features, out.colors, atol=1e-5, rtol=0)


def test_mixed_dtypes_and_fresh_pose_noise(views):
    layer = argus.ARGUS(DepthReconstruction(emulate_model_frame=True, pose_noise_deg=1.0), views["cam"])
    a = layer(views["rgb"][None], views["K"], views["T"], depth=views["depth"][None].double())
    b = layer(views["rgb"][None].double(), views["K"], views["T"], depth=views["depth"][None])
    assert a.image.dtype == torch.float32 and b.image.dtype == torch.float64
    # seed=None (default): every call draws new pose noise, as a learned model's jitter would.
    assert not torch.allclose(a.points[a.point_mask], b.points[b.point_mask].float())


def test_all_points_filtered_renders_background(views):
    layer = argus.ARGUS(DepthReconstruction(), views["cam"], workspace=[[5, 5, 5], [6, 6, 6]], background=(0.1, 0.2, 0.3))
    out = layer(views["rgb"][None], views["K"], views["T"], depth=views["depth"][None])
    assert not bool(out.point_mask.any())
    assert float(out.mask.max()) == 0.0 and float(out.depth.max()) == 0.0
    torch.testing.assert_close(out.image[0, :, 0, 0], torch.tensor([0.1, 0.2, 0.3]))


def _args(views):
    return dict(images=views["rgb"][None].clone(), intrinsics=views["K"].clone(), extrinsics=views["T"].clone(), depth=views["depth"][None].clone())


def _bad_cases():
    def rank(a):
        a["images"] = a["images"][0]

    def views3(a):
        a["extrinsics"] = torch.cat([a["extrinsics"], a["extrinsics"][:, :1]], 1)

    def nan(a):
        a["images"][0, 0, 0, 0, 0] = float("nan")

    def range_(a):
        a["images"] = a["images"] * 2

    def not_rigid(a):
        a["extrinsics"][0, 1, :3, :3] *= 1.1

    def singular(a):
        a["intrinsics"][0, 0] = 0

    def same_centre(a):
        a["extrinsics"][0, 1, :3, 3] = a["extrinsics"][0, 0, :3, 3]

    def depth_shape(a):
        a["depth"] = a["depth"][..., :-1]

    def no_depth(a):
        a["depth"] = None

    def device(a):
        a["intrinsics"] = a["intrinsics"].to("meta")

    def nonfinite_K(a):
        a["intrinsics"][0, 0, 0, 2] = float("inf")

    return [
        (rank, "images must be \\[B, V, 3, H, W\\]"), (views3, "extrinsics must be \\[B, V, 4, 4\\]"),
        (nan, "images must be finite"), (range_, "images must be in \\[0, 1\\]"),
        (not_rigid, "extrinsics must be rigid"), (singular, "intrinsics"), (same_centre, "camera centres coincide"),
        (depth_shape, "depth must be"), (no_depth, "depth must be given"), (device, "same device"),
        (nonfinite_K, "intrinsics must be finite"),
    ]


@pytest.mark.parametrize("mutate, match", _bad_cases(), ids=lambda x: getattr(x, "__name__", ""))
def test_bad_input(views, mutate, match):
    layer = argus.ARGUS(DepthReconstruction(emulate_model_frame=True, scale=0.5), views["cam"])
    a = _args(views)
    mutate(a)
    with pytest.raises(ValueError, match=match):
        layer(**a)


def test_zero_predicted_baseline_is_rejected(views):
    class Collapsed(DepthReconstruction):
        def reconstruct(self, *a):
            out = super().reconstruct(*a)
            out.T_model_cam[:, :, :3, 3] = 0  # every predicted camera at the origin
            return out

    layer = argus.ARGUS(Collapsed(emulate_model_frame=True), views["cam"])
    with pytest.raises(ValueError, match="predicted baseline"):
        layer(**_args(views))


def test_bad_constructor_arguments(views):
    with pytest.raises(ValueError, match="reconstruction"):
        argus.ARGUS(reconstruction=nn.Identity(), canonical=views["cam"])
    with pytest.raises(ValueError, match="canonical"):
        argus.ARGUS(reconstruction=DepthReconstruction(), canonical=None)
    with pytest.raises(ValueError, match="align_mode"):
        argus.ARGUS(DepthReconstruction(), views["cam"], align_mode="icp")
    with pytest.raises(ValueError, match="workspace"):
        argus.ARGUS(DepthReconstruction(), views["cam"], workspace=[[1, 1, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match="scale"):
        DepthReconstruction(scale=0.0)


def test_value_checks_switch_off_and_back():
    """Value checks (range, finiteness, rigidity) can be switched off for training loops; shape checks stay."""
    from argus.checks import value_checks, value_checks_enabled
    from argus.layer import validate_views

    imgs, K, T = torch.rand(1, 2, 3, 8, 8) * 2, torch.eye(3).expand(1, 2, 3, 3), torch.eye(4).expand(1, 2, 4, 4)
    with pytest.raises(ValueError, match=r"images must be in \[0, 1\]"):
        validate_views(imgs, K, T)
    with value_checks(False):
        assert not value_checks_enabled()
        validate_views(imgs, K, T * 2)  # neither the range nor the rigidity is read back
        with pytest.raises(ValueError, match=r"intrinsics must be \[B, V, 3, 3\]"):
            validate_views(imgs, K[:, :1], T)
    assert value_checks_enabled()
    with pytest.raises(ValueError, match=r"extrinsics must be rigid|extrinsics must have last row"):
        validate_views(imgs.clamp(0, 1), K, T * 2)
