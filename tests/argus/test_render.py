"""The splatting renderer against ground truth, occlusion cases and gradcheck."""

import math

import pytest
import torch

from argus.camera import CanonicalCamera
from argus.geometry import look_at, make_pose, unproject_depth, transform_points
from argus.render import grid_footprint, hard_zbuffer, splat

K = torch.tensor([[40.0, 0, 16], [0, 40.0, 12], [0, 0, 1]])
EYE = torch.eye(4)


def plane_cloud(depth: float, h: int = 96, w: int = 128, color=(1.0, 0.0, 0.0)):
    """A dense fronto-parallel plane: one point per pixel of a camera with 4x the resolution
    (randomly jittered inside its pixel) so footprints overlap as in a real reconstruction."""
    Kd = torch.tensor([[160.0, 0, 64], [0, 160.0, 48], [0, 0, 1]])
    d = torch.full((h, w), depth)
    pts = unproject_depth(d, Kd).reshape(1, -1, 3)
    pts[..., :2] += (torch.rand_like(pts[..., :2]) - 0.5) * depth / 160.0
    feat = torch.tensor(color).expand(1, pts.shape[1], 3)
    return pts, feat


def test_fronto_parallel_plane_renders_at_the_right_depth_everywhere():
    torch.manual_seed(0)
    pts, feat = plane_cloud(2.0)
    img, alpha, depth = splat(pts, feat, K[None], EYE[None], (24, 32))
    torch.testing.assert_close(depth, torch.full_like(depth, 2.0), atol=1e-5, rtol=0)
    assert float(alpha.min()) > 0.95  # no holes
    torch.testing.assert_close(img[:, 0], torch.ones(1, 24, 32), atol=0.02, rtol=0)


def test_one_point_per_pixel_at_any_offset_leaves_no_holes():
    # The default footprint must cover a sparse-but-dense cloud: exactly one point per pixel.
    torch.manual_seed(1)
    d = torch.full((24, 32), 1.5)
    pts = unproject_depth(d, K).reshape(1, -1, 3)
    pts[..., :2] += (torch.rand_like(pts[..., :2]) - 0.5) * 1.5 / 40.0
    _, alpha, depth = splat(pts, torch.ones(1, pts.shape[1], 3), K[None], EYE[None], (24, 32))
    assert bool((depth > 0).all())
    assert float(alpha.min()) > 0.5


def test_near_object_occludes_far_one():
    torch.manual_seed(0)
    far, far_f = plane_cloud(3.0, color=(0.0, 0.0, 1.0))
    near, near_f = plane_cloud(1.0, color=(1.0, 0.0, 0.0))
    keep = near[0, :, 0] < 0  # the near plane covers only the left half of the image
    near, near_f = near[:, keep], near_f[:, keep]
    pts, feat = torch.cat([far, near], 1), torch.cat([far_f, near_f], 1)
    img, alpha, depth = splat(pts, feat, K[None], EYE[None], (24, 32))
    left, right = slice(0, 14), slice(18, 32)
    # Coverage holds across the occlusion edge: the far surface shows where the near one ends.
    assert float(alpha.min()) > 0.9
    assert float(img.sum(1).min()) > 0.9  # no dark rim of background at the edge columns
    torch.testing.assert_close(depth[..., left], torch.full_like(depth[..., left], 1.0), atol=1e-4, rtol=0)
    torch.testing.assert_close(depth[..., right], torch.full_like(depth[..., right], 3.0), atol=1e-4, rtol=0)
    assert float(img[0, 0, :, left].min()) > 0.97 and float(img[0, 2, :, left].max()) < 1e-3
    assert float(img[0, 2, :, right].min()) > 0.97 and float(img[0, 0, :, right].max()) < 1e-3
    # Same order whichever comes first in memory.
    img2, _, _ = splat(pts.flip(1), feat.flip(1), K[None], EYE[None], (24, 32))
    torch.testing.assert_close(img, img2, atol=1e-5, rtol=0)


def test_empty_and_fully_masked_input_gives_background():
    bg = torch.tensor([0.2, 0.3, 0.4])
    for pts, valid in [(torch.zeros(2, 0, 3), None), (torch.rand(2, 50, 3) + 1, torch.zeros(2, 50, dtype=torch.bool))]:
        img, alpha, depth = splat(pts, torch.rand(2, pts.shape[1], 3), K.expand(2, 3, 3), EYE.expand(2, 4, 4), (24, 32), valid=valid, background=bg)
        assert img.shape == (2, 3, 24, 32) and alpha.shape == depth.shape == (2, 1, 24, 32)
        assert float(alpha.abs().max()) == 0.0 and float(depth.abs().max()) == 0.0
        torch.testing.assert_close(img, bg[None, :, None, None].expand_as(img))


def test_points_behind_the_camera_and_non_finite_points_are_ignored():
    pts = torch.tensor([[[0.0, 0.0, -1.0], [float("nan"), 0.0, 1.0], [0.0, 0.0, 1.0]]])
    img, alpha, depth = splat(pts, torch.ones(1, 3, 3), K[None], EYE[None], (24, 32))
    assert int((depth > 0).sum()) >= 1 and float(depth.max()) == pytest.approx(1.0)


def test_float_validity_weights_scale_coverage():
    torch.manual_seed(0)
    pts, feat = plane_cloud(2.0)  # covers the whole image
    N = pts.shape[1]
    full = splat(pts, feat, K[None], EYE[None], (24, 32), valid=torch.ones(1, N))
    ref = splat(pts, feat, K[None], EYE[None], (24, 32))
    for a, b in zip(full, ref):
        torch.testing.assert_close(a, b)
    # Half weight on every point halves sum(w): alpha = s/(s+beta) drops, colour and depth stay.
    half = splat(pts, feat, K[None], EYE[None], (24, 32), valid=torch.full((1, N), 0.5))
    assert bool((half[1] < ref[1]).all()) and float(half[1].min()) > 0.9
    torch.testing.assert_close(half[2], ref[2])
    # Weight 0 is the same as masked out.
    zero = splat(pts, feat, K[None], EYE[None], (24, 32), valid=torch.zeros(1, N))
    assert float(zero[1].max()) == 0.0
    with pytest.raises(ValueError, match="valid weights must be in"):
        splat(pts, feat, K[None], EYE[None], (24, 32), valid=torch.full((1, N), 2.0))


def test_batch_elements_are_independent():
    torch.manual_seed(0)
    a, fa = plane_cloud(2.0, 24, 32)
    b, fb = plane_cloud(1.0, 24, 32, color=(0.0, 1.0, 0.0))
    both = splat(torch.cat([a, b]), torch.cat([fa, fb]), K.expand(2, 3, 3), EYE.expand(2, 4, 4), (24, 32))
    one = splat(b, fb, K[None], EYE[None], (24, 32))
    for x, y in zip(both, one):
        torch.testing.assert_close(x[1:], y)


def test_hard_zbuffer_agrees_with_soft_depth_on_a_plane():
    torch.manual_seed(0)
    pts, _ = plane_cloud(2.0)
    hard = hard_zbuffer(pts, K[None], EYE[None], (24, 32))
    torch.testing.assert_close(hard, torch.full_like(hard, 2.0))


def test_orthographic_splat_top_down():
    cam = CanonicalCamera.orthographic_look_at((0, 0, 2.0), (0, 0, 0), up=(0, 1, 0), extent=1.0, image_size=(20, 20))
    xy = torch.stack(torch.meshgrid(torch.linspace(-0.2, 0.2, 41), torch.linspace(-0.2, 0.2, 41), indexing="ij"), -1).reshape(1, -1, 2)
    pts = torch.cat([xy, torch.full_like(xy[..., :1], 0.5)], -1)
    K_, T_ = cam.batch(1)
    _, alpha, depth = splat(pts, torch.ones(1, pts.shape[1], 1), K_, T_, (20, 20), orthographic=True)
    covered = depth[0, 0] > 0
    # 0.4 m square at 20 px/m is 8x8 px in the centre, at depth 2 - 0.5 = 1.5 m.
    assert 60 <= int(covered.sum()) <= 110
    torch.testing.assert_close(depth[0, 0][covered], torch.full((int(covered.sum()),), 1.5))


def _small_scene(dtype=torch.float64):
    g = torch.Generator().manual_seed(0)
    pts = torch.rand(1, 12, 3, generator=g, dtype=dtype) * torch.tensor([0.6, 0.6, 0.2], dtype=dtype) + torch.tensor([-0.3, -0.3, 1.0], dtype=dtype)
    feat = torch.rand(1, 12, 2, generator=g, dtype=dtype)
    Kd = torch.tensor([[8.0, 0, 4], [0, 8.0, 4], [0, 0, 1]], dtype=dtype)[None]
    return pts, feat, Kd


def test_gradcheck_features_and_positions():
    pts, feat, Kd = _small_scene()
    T = torch.eye(4, dtype=torch.float64)[None]

    def f(p, x):
        return splat(p, x, Kd, T, (8, 8), radius=1.5, temperature=0.05)

    assert torch.autograd.gradcheck(f, (pts.requires_grad_(), feat.requires_grad_()), eps=1e-6, atol=1e-5)


def test_gradcheck_positions_with_a_metric_footprint():
    # radius_world: the footprint in pixels follows each point's depth, and so does its gradient.
    pts, feat, Kd = _small_scene()
    T = torch.eye(4, dtype=torch.float64)[None]

    def f(p):
        return splat(p, feat, Kd, T, (8, 8), radius_world=0.15, temperature=0.05)

    assert torch.autograd.gradcheck(f, (pts.requires_grad_(),), eps=1e-6, atol=1e-5)


def test_metric_footprint_on_an_empty_cloud():
    img, alpha, _ = splat(torch.zeros(1, 0, 3), torch.zeros(1, 0, 3), K[None], EYE[None], (24, 32), radius_world=0.01)
    assert float(alpha.max()) == 0.0


def _sparse_plane(spacing_px: float = 3.0, n: int = 8, depth: float = 1.0):
    """An n x n grid of points on a fronto-parallel plane, ``spacing_px`` pixels of K apart: a surface a
    source camera sampled more coarsely than the target camera sees it (magnified)."""
    ys, xs = torch.meshgrid(torch.arange(n, dtype=torch.float64), torch.arange(n, dtype=torch.float64), indexing="ij")
    step = spacing_px * depth / 40.0
    pts = torch.stack([(xs - (n - 1) / 2) * step, (ys - (n - 1) / 2) * step, torch.full_like(xs, depth)], -1)
    return pts.reshape(1, -1, 3)


def test_grid_footprint_closes_the_holes_of_a_magnified_surface():
    # Samples 3 px apart: the 0.75 px default leaves a lattice of holes; grid footprints meet (radius 0.6 x 3).
    pts = _sparse_plane()
    feat = torch.ones(1, pts.shape[1], 3, dtype=pts.dtype)
    inner = (slice(None), 0, slice(4, 20), slice(8, 24))  # the plane spans 24 x 24 px about the principal point
    _, alpha, _ = splat(pts, feat, K[None].double(), EYE[None].double(), (24, 32))
    assert float(alpha[inner].min()) == 0.0
    _, alpha, depth = splat(pts, feat, K[None].double(), EYE[None].double(), (24, 32), grid=(1, 8, 8))
    assert float(alpha[inner].min()) > 0.9
    torch.testing.assert_close(depth[inner], torch.ones_like(depth[inner]), atol=1e-9, rtol=0)
    uv = pts[..., :2] / pts[..., 2:] * 40.0
    r = grid_footprint(uv, pts, torch.ones(1, 64, dtype=torch.bool), (1, 8, 8))
    torch.testing.assert_close(r, torch.full_like(r, 1.8))


def test_grid_footprint_covers_the_cell_centres_of_a_rotated_lattice():
    # The samples' lattice turned 45 degrees in the target: the widest gap is each cell's centre, reached
    # through the diagonal neighbours (axis neighbours alone leave a hole there).
    pts = _sparse_plane(3.0, n=8)
    c, s_ = math.cos(math.pi / 4), math.sin(math.pi / 4)
    pts[..., :2] = pts[..., :2] @ torch.tensor([[c, s_], [-s_, c]], dtype=pts.dtype)
    _, alpha, _ = splat(pts, torch.ones(1, 64, 3, dtype=pts.dtype), K[None].double(), EYE[None].double(), (24, 32), grid=(1, 8, 8))
    assert float(alpha[0, 0, 6:18, 10:22].min()) > 0.5


def test_grid_footprint_does_not_grow_across_a_depth_edge():
    # The right half of the grid 0.5 m behind: the front edge column keeps its own surface's spacing,
    # it does not reach over the jump to the back surface.
    pts = _sparse_plane().reshape(1, 8, 8, 3)
    pts[:, :, 4:, 2] = 1.5
    pts = pts.reshape(1, -1, 3)
    uv = pts[..., :2] / pts[..., 2:] * 40.0
    valid = torch.ones(1, 64, dtype=torch.bool)
    r = grid_footprint(uv, pts, valid, (1, 8, 8)).reshape(8, 8)
    torch.testing.assert_close(r[:, 3], torch.full_like(r[:, 3], 1.8))  # front edge: 3 px spacing
    torch.testing.assert_close(r[:, 4], torch.full_like(r[:, 4], 1.2))  # back edge: 2 px spacing at 1.5 m
    # Invalid points neither get nor lend a footprint; an isolated point gets 0 (splat keeps its base radius).
    valid = valid.reshape(8, 8).clone()
    valid[0, 1] = valid[1, 0] = valid[1, 1] = False  # the corner's three neighbours
    r = grid_footprint(uv, pts, valid.reshape(1, -1), (1, 8, 8)).reshape(8, 8)
    assert float(r[0, 0]) == 0.0 and float(r[0, 1]) == 0.0
    with pytest.raises(ValueError, match="grid"):
        grid_footprint(uv, pts, valid.reshape(1, -1), (1, 8, 7))


def test_gradcheck_positions_with_grid_footprints():
    pts = (_sparse_plane(2.0, n=3) + torch.randn(1, 9, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0)) * 0.005)
    feat = torch.rand(1, 9, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    Kd = torch.tensor([[40.0, 0, 4], [0, 40.0, 4], [0, 0, 1]], dtype=torch.float64)[None]

    def f(p):
        return splat(p, feat, Kd, EYE[None].double(), (8, 8), grid=(1, 3, 3), temperature=0.05)

    assert torch.autograd.gradcheck(f, (pts.requires_grad_(),), eps=1e-6, atol=1e-5)


def test_gradcheck_camera():
    pts, feat, Kd = _small_scene()

    def f(delta, log_f):
        T = make_pose(torch.eye(3, dtype=torch.float64), torch.zeros(3, dtype=torch.float64))
        from argus.geometry import pose_from_axis_angle

        T = T @ pose_from_axis_angle(delta[:3], delta[3:])
        Kc = Kd @ torch.diag(torch.cat([log_f.exp(), log_f.new_ones(1)]))
        return splat(pts, feat, Kc, T[None], (8, 8), radius=1.5, temperature=0.05)

    delta = (torch.randn(6, dtype=torch.float64) * 0.01).requires_grad_()
    log_f = torch.zeros(2, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(f, (delta, log_f), eps=1e-6, atol=1e-5)


def test_gradients_reach_a_learnable_canonical_camera():
    torch.manual_seed(0)
    pts, feat = plane_cloud(2.0, 24, 32)
    cam = CanonicalCamera.look_at((0, 0, 0), (0, 0, 1), up=(0, -1, 0), fov_deg=60, image_size=(24, 32), learnable=True)
    Kc, Tc = cam.batch(1)
    img, alpha, _ = splat(pts, feat, Kc, Tc, (24, 32))
    (img.sum() + alpha.sum()).backward()
    assert cam.delta.grad.abs().sum() > 0 and cam.log_f.grad.abs().sum() > 0


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(points=torch.zeros(1, 5)), "points"),
        (dict(features=torch.zeros(1, 4, 3)), "features"),
        (dict(K=torch.zeros(1, 3, 3)), "K"),
        (dict(T_world_cam=2 * torch.eye(4)[None]), "T_world_cam.*rigid"),
        (dict(valid=torch.ones(1, 4, dtype=torch.bool)), "valid"),
        (dict(features=torch.full((1, 5, 3), float("inf"))), "features.*finite"),
        (dict(image_size=(0, 3)), "image_size"),
        (dict(radius=0.0), "radius"),
        (dict(temperature=0.0), "temperature"),
        (dict(background_weight=0.0), "background_weight"),
        (dict(K=torch.tensor([[[40.0, 0, 16], [0, 40.0, 12], [0, 1, 1]]])), "K must have last row"),
    ],
)
def test_bad_input(change, match):
    args = dict(points=torch.rand(1, 5, 3) + 1, features=torch.rand(1, 5, 3), K=K[None], T_world_cam=EYE[None], image_size=(24, 32))
    args.update(change)
    with pytest.raises(ValueError, match=match):
        splat(**args)


def test_mismatched_devices_are_rejected():
    # The meta device stands in for a second device on CPU-only machines: the check fires first.
    with pytest.raises(ValueError, match="features must be on the same device"):
        splat(torch.rand(1, 5, 3), torch.rand(1, 5, 3, device="meta"), K[None], EYE[None], (24, 32))


@pytest.mark.gpu
def test_cuda_matches_cpu_forward_and_backward():
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    torch.manual_seed(0)
    pts, feat = plane_cloud(2.0, 48, 64)
    outs = {}
    for dev in ("cpu", "cuda"):
        p = pts.to(dev).requires_grad_()
        f = feat.to(dev).contiguous().requires_grad_()
        img, alpha, depth = splat(p, f, K[None].to(dev), EYE[None].to(dev), (24, 32))
        (img.square().sum() + alpha.sum()).backward()
        outs[dev] = [x.detach().cpu() for x in (img, alpha, depth, p.grad, f.grad)]
    for a, b in zip(outs["cpu"], outs["cuda"]):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)
